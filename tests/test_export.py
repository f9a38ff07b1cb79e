"""robodyn.export: consistent standard parameters from a RigidBody model, and its URDF.

Units: SI and radians. Torque errors are relative 2-norms over random states; the base
residual is the relative RMS torque mismatch over the export's own seeded states.

The data are noise-free in the model's own discrete terms ("paper": τ(k) is the inverse
dynamics at q(k), the backward velocity and the second difference), so the identified base
parameters are the true ones to rounding and are consistent: the exported URDF must then
reproduce the identified torques to rounding.
"""

from __future__ import annotations

import copy

import numpy as np
import pytest
from conftest import PLANAR_PARAMS

import robodyn as rd
from robodyn import cli
from robodyn.errors import RobotError, SettingsError
from robodyn.export import export_urdf, physical_parameters
from robodyn.export.physical import _regressor, _states
from robodyn.identification import parameter_vector
from robodyn.identification.consistent import nearest_consistent
from robodyn.identification.pseudo_inertia import from_pseudo_inertia, pseudo_inertia
from robodyn.models.registry import MODEL_KINDS
from robodyn.models.rigid_body import RigidBody

TP = 0.01


def exact_data(robot, omega, T=10.0, seed=0) -> rd.Dataset:
    """Two cosines per joint (rad/s ``omega`` scaled per joint), τ(k) = inverse dynamics at
    q(k), (q(k) − q(k−1))/Tp and γ(k)."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(T / TP)) * TP
    w = np.array(omega)[:, None] * (1.0 + 0.37 * np.arange(robot.n))  # (2, n)
    phase = rng.uniform(0, 2 * np.pi, (2, robot.n))
    q = (rng.uniform(-0.3, 0.3, robot.n) + 0.9 * np.cos(w[0] * t[:, None] + phase[0])
         + 0.4 * np.cos(w[1] * t[:, None] + phase[1]))
    v, g = (q[1:-1] - q[:-2]) / TP, (q[2:] - 2 * q[1:-1] + q[:-2]) / TP**2
    tau = np.zeros_like(q)
    tau[1:-1] = robot.inverse_dynamics(q[1:-1], v, g)
    return rd.Dataset(t, q, tau)


def states(n, count=60, seed=3):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-2, 2, (count, n)), rng.uniform(-2, 2, (count, n)), rng.uniform(-8, 8, (count, n)))


def model_torque(model, q, qd, qdd):
    return np.einsum("kij,kj->ki", model.inertia(q), qdd) + model.bias(q, qd)


def relative(a, b) -> float:
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def body_eigenvalues(robot) -> np.ndarray:
    """Smallest pseudo-inertia eigenvalue of each body of a Pinocchio-backed robot."""
    J = pseudo_inertia([robot.model.inertias[i].toDynamicParameters() for i in range(1, robot.model.njoints)])
    return np.linalg.eigvalsh(J)[:, 0]


# -- the pieces ---------------------------------------------------------------------------------
def test_pseudo_inertia_is_the_consistency_test_of_textbook_bodies():
    # a solid box a × b × c m of 2 kg, centre at (0.1, −0.2, 0.3) m: I_c = m/12 diag(b²+c², ...)
    m, (a, b, c), com = 2.0, (0.3, 0.2, 0.1), np.array([0.1, -0.2, 0.3])
    I_c = m / 12 * np.diag([b**2 + c**2, a**2 + c**2, a**2 + b**2])
    I_o = I_c + m * (com @ com * np.eye(3) - np.outer(com, com))  # parallel axes
    pi = np.array([m, *(m * com), I_o[0, 0], I_o[0, 1], I_o[1, 1], I_o[0, 2], I_o[1, 2], I_o[2, 2]])
    J = pseudo_inertia(pi)
    # its second moments about the COM are m a²/12, ...: J = [[Σ_c + m c cᵀ, m c], [m cᵀ, m]]
    Sigma = m / 12 * np.diag([a**2, b**2, c**2]) + m * np.outer(com, com)
    np.testing.assert_allclose(J[:3, :3], Sigma, atol=1e-15)
    assert np.linalg.eigvalsh(J).min() > 0
    np.testing.assert_allclose(from_pseudo_inertia(J), pi, atol=1e-15)
    # the PUMA 560's link 3 breaks the triangle inequality (I_xx + I_zz < I_yy): J is indefinite
    link3 = rd.robots.puma560().model.inertias[3].toDynamicParameters()
    assert np.linalg.eigvalsh(pseudo_inertia(link3)).min() < 0


def test_the_solver_finds_the_projection_when_it_is_inside():
    # one body near a solid sphere; the equality fixes m and the three first moments: the
    # nearest point is the Euclidean projection of the prior onto the affine set (interior)
    z0 = from_pseudo_inertia(np.diag([0.2, 0.2, 0.2, 1.0]))
    M = np.eye(10)[:4]
    t = np.array([1.5, 0.1, 0.0, -0.1])
    z, met, _ = nearest_consistent(M, t, z0, 1, np.zeros(10, bool))
    assert met and np.linalg.norm(M @ z - t) < 1e-12
    expected = z0.copy()
    expected[:4] = t
    np.testing.assert_allclose(z, expected, atol=1e-8)
    # an impossible equality (negative mass): the least-mismatch consistent point, mass ~ 0
    far, met, _ = nearest_consistent(M, np.array([-1.0, 0, 0, 0]), z0, 1, np.zeros(10, bool))
    assert not met and np.linalg.norm(M @ far - [-1.0, 0, 0, 0]) == pytest.approx(1.0, abs=1e-3)
    assert np.linalg.eigvalsh(pseudo_inertia(far)).min() > 0


#: Small, quick fits of each kind ("paper", so that q̇(k) is the backward difference for all)
QUICK = {"NIIM": dict(hidden=(3,), epochs=3), "IIM": dict(hidden=(3,), epochs=3),
         "RigidBody": dict(robot="planar2"),
         "PDNIIM": dict(hidden=(4,), hidden_bias=(4,), epochs=3, stride=3),
         "PDIIM": dict(hidden=(4,), hidden_bias=(4,), epochs=3, stride=3),
         "Lagrangian": dict(hidden=(4,), hidden_potential=(4,), friction_law="viscous+coulomb", epochs=3,
                            stride=3),
         # the hybrid takes its discretisation from its rigid-body part
         "Hybrid": dict(hidden=(3,), epochs=3)}


def quick_model(kind: str):
    """A small estimator of ``kind`` on the "paper" discretisation."""
    if kind == "Hybrid":
        return MODEL_KINDS[kind](rigid_body=RigidBody(robot="planar2", discretisation="paper"), progress=False,
                                 **QUICK[kind])
    return MODEL_KINDS[kind](discretisation="paper", progress=False, **QUICK[kind])


def test_every_kind_has_a_quick_fit_here():
    assert set(QUICK) == set(MODEL_KINDS)  # a new kind must be added to the test below


@pytest.mark.parametrize("kind", sorted(MODEL_KINDS))
def test_every_model_kind_gives_a_controller_M_and_H(kind):
    """The continuous interface a controller uses, M(q) (N, n, n) and H(q, q̇) (N, n), is the
    model's own: at the data's samples it gives back the torque the model identified
    (``predict_torque``) and its one-step prediction (eq. 7: q(k+1) = Tp² M⁻¹(τ(k) − H) +
    2q(k) − q(k−1)). An inertia from another scaling, an IIM returning M̄ instead of its
    inverse, a bias without its friction or at another velocity fail it."""
    robot = rd.robots.planar2(**PLANAR_PARAMS, viscous=(0.3, 0.2), coulomb=(0.2, 0.1))
    train, test = exact_data(robot, (1.3, 2.9), T=3.0), exact_data(robot, (1.1, 2.3), T=2.0, seed=1)
    model = quick_model(kind).fit(train)
    q_k, q_prev, Tp = test.q[1:-1], test.q[:-2], test.Tp
    M, H = model.inertia(q_k), model.bias(q_k, (q_k - q_prev) / Tp)
    assert M.shape == (test.N - 2, 2, 2) and H.shape == (test.N - 2, 2)
    tau = np.einsum("kij,kj->ki", M, test.gamma()) + H
    # rounding: M and H are formed from the networks' own factors (IIM: by an inverse), each
    # within cond(M)·ε of them; 1e3 ε for the sums and scalings, relative to the torque
    bound = 1e3 * np.finfo(float).eps * np.linalg.cond(M).max()
    assert relative(tau, model.predict_torque(test)) < bound
    q_next = Tp**2 * np.linalg.solve(M, (test.tau[1:-1] - H)[..., None])[..., 0] + 2 * q_k - q_prev
    assert np.linalg.norm(q_next - model.predict(test)) < bound * Tp**2 * np.linalg.norm(test.gamma())
    # and both checks see the velocity: H at q̇ = 0 is another torque
    assert relative(model.bias(q_k, np.zeros_like(q_k)), H) > 1e3 * bound
    if kind not in ("NIIM", "IIM"):  # the paper's networks are unstructured; these are SPD by design
        np.testing.assert_allclose(M, M.transpose(0, 2, 1), rtol=0, atol=1e3 * np.finfo(float).eps * np.abs(M).max())
        assert np.linalg.eigvalsh(M).min() > 0


# -- built-in robots: exact reproduction -------------------------------------------------------
@pytest.fixture(scope="module")
def planar_model():
    robot = rd.robots.planar2(**PLANAR_PARAMS, viscous=(0.3, 0.2), coulomb=(0.2, 0.1))
    return robot, RigidBody(robot=robot, discretisation="paper").fit(exact_data(robot, (1.3, 2.9)))


@pytest.mark.parametrize("which", ["planar2", "puma560"])
def test_the_exported_urdf_reproduces_the_identified_torques(which, planar_model, tmp_path):
    if which == "planar2":
        robot, model = planar_model
    else:
        robot = rd.robots.puma560()
        model = RigidBody(robot=robot, discretisation="paper", viscous=False, coulomb=False).fit(
            exact_data(robot, (0.9, 2.1)))
    report = export_urdf(model, None, tmp_path / "out.urdf")
    assert report.identified_consistent and report.base_residual < 1e-12
    assert report.source == f"robodyn.robots.to_urdf({which})" and report.parameters.prior == "neutral"
    exported = report.load()
    q, qd, qdd = states(robot.n)
    ours = exported.inverse_dynamics(q, qd, qdd)
    assert relative(ours, model_torque(model, q, qd, qdd)) < 1e-12  # measured 6e-16 (both)
    assert relative(ours, robot.inverse_dynamics(q, qd, qdd)) < 1e-9  # and so the true robot's
    assert np.all(body_eigenvalues(exported) > 0) and np.all(report.parameters.min_eigenvalues() > 0)
    assert np.all(report.armature >= 0)
    # the summary prints the armature and a call that loads the robot with it, which works as printed
    call = report.summary().split("load with ", 1)[1]
    import robodyn

    printed = eval(call, {"robodyn": robodyn})
    assert relative(printed.inverse_dynamics(q, qd, qdd), ours) < 1e-5  # the armature printed to 6 digits
    text = (tmp_path / "out.urdf").read_text()
    assert text.count("robodyn export: armature") == robot.n and "were physically consistent" in text


def test_a_perturbed_base_set_gets_the_nearest_consistent_one(planar_model):
    robot, model = planar_model
    k = model.base_names_.index("joint2.armature")  # its own base parameter, ≥ 0 physically
    bad = copy.deepcopy(model)
    a = 1e-3
    bad.base_parameters_ = model.base_parameters_.copy()
    bad.base_parameters_[k] = -a  # kg·m²: no consistent set has it
    params = physical_parameters(bad, prior="robot")
    assert not params.identified_consistent and np.all(params.min_eigenvalues() > 0)
    assert params.drive["armature"][1] >= 0 and params.base_error[k] >= a * 0.99
    # the oracle: with only "armature₂ ≥ 0" binding, min ‖W e‖ over e_k ≥ a is a / √[(WᵀW)⁻¹]_kk
    # with ‖W e‖ = ‖Y_b e‖ / ‖Y_b π_b‖ at the export's own states
    names_p = len(params.names)
    Yb = _regressor(bad, robot.pinocchio_model(), _states(2, names_p))[..., list(bad.base_.independent)]
    Yb = Yb.reshape(-1, bad.base_.rank)
    G = Yb.T @ Yb / np.linalg.norm(Yb @ bad.base_parameters_) ** 2
    assert params.base_residual == pytest.approx(a / np.sqrt(np.linalg.inv(G)[k, k]), rel=1e-4)
    # and it beats just clipping the armature to zero
    clipped = model.base_parameters_ - bad.base_parameters_
    assert params.base_residual < np.linalg.norm(Yb @ clipped) / np.linalg.norm(Yb @ bad.base_parameters_)


# -- a URDF robot: fixed links, a continuous joint, its own parameters as the prior -------------
ARM = """<?xml version="1.0"?>
<robot name="arm">
  <!-- a comment of the author's -->
  <link name="base"/>
  <link name="upper"><inertial><origin xyz="0.4 0 0.01"/><mass value="1.3"/>
    <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.05"/></inertial></link>
  <link name="fore"><inertial><origin xyz="0.35 0 0"/><mass value="0.7"/>
    <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.02"/></inertial></link>
  <link name="tool"><inertial><origin xyz="0.05 0 0"/><mass value="0.2"/>
    <inertia ixx="1e-4" ixy="0" ixz="0" iyy="2e-4" iyz="0" izz="2e-4"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 -1 0"/><limit lower="-3" upper="3" effort="50" velocity="5"/>
    <dynamics damping="0.3" friction="0.2"/></joint>
  <joint name="elbow" type="continuous"><parent link="upper"/><child link="fore"/>
    <origin xyz="0.9 0 0"/><axis xyz="0 -1 0"/><dynamics damping="0.2" friction="0.1"/></joint>
  <joint name="flange" type="fixed"><parent link="fore"/><child link="tool"/><origin xyz="0.8 0 0"/></joint>
</robot>
"""


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    folder = tmp_path_factory.mktemp("export_arm")
    (folder / "arm.urdf").write_text(ARM)
    robot = rd.robots.from_urdf(folder / "arm.urdf", friction=True)
    model = RigidBody(robot=robot, discretisation="paper", armature=False).fit(exact_data(robot, (1.3, 2.9)))
    model.save(folder / "model.npz")
    return folder, robot, model


def test_a_urdf_robot_gets_its_own_parameters_back_and_the_input_is_untouched(arm, tmp_path):
    folder, robot, model = arm
    before = (folder / "arm.urdf").read_bytes()
    report = export_urdf(model, None, tmp_path / "identified.urdf")
    assert (folder / "arm.urdf").read_bytes() == before and report.source == str(folder / "arm.urdf")
    # identified consistently (the default for a URDF robot): the export is the model's own set
    assert report.parameters.prior == "fit" and report.identified_consistent
    np.testing.assert_allclose(report.parameters.vector, model.full_parameters_, rtol=0, atol=0)
    nearest = physical_parameters(model, prior="robot")  # the nearest to the URDF's: the same here
    assert nearest.prior == "robot" and nearest.identified_consistent
    assert report.links == {"shoulder": "upper", "elbow": "fore"} and report.cleared == ("tool",)
    # the URDF's own set is consistent and has the identified base parameters: it is the answer
    truth = parameter_vector(robot, armature=False)
    np.testing.assert_allclose(report.parameters.vector, truth, rtol=1e-6, atol=1e-7 * np.abs(truth).max())
    exported = report.load()
    q, qd, qdd = states(2)
    assert relative(exported.inverse_dynamics(q, qd, qdd), model_torque(model, q, qd, qdd)) < 1e-10
    text = (tmp_path / "identified.urdf").read_text()
    assert "a comment of the author's" in text and text.count("<inertial>") == 2  # the tool's is merged
    # exporting the export again replaces, not repeats, robodyn's comments
    again = export_urdf(model, tmp_path / "identified.urdf", tmp_path / "again.urdf")
    assert (tmp_path / "again.urdf").read_text().count("robodyn export") == 1
    assert again.links == report.links


def test_refusals_name_the_fix_and_write_nothing(arm, planar_model, tmp_path):
    folder, _, model = arm
    with pytest.raises(SettingsError, match="only RigidBody models can be exported"):
        physical_parameters(rd.NIIM())
    with pytest.raises(SettingsError, match="would overwrite the model.s URDF"):
        export_urdf(model, folder / "arm.urdf", folder / "arm.urdf")
    longer = ARM.replace('<origin xyz="0.9 0 0"/>', '<origin xyz="1.0 0 0"/>')
    (tmp_path / "longer.urdf").write_text(longer)
    with pytest.raises(SettingsError, match=r"joints \['shoulder', 'elbow'\] do not match .* \['shoulder', 'elbow'\]"):
        export_urdf(model, tmp_path / "longer.urdf", tmp_path / "out.urdf")
    rd.robots.to_urdf(rd.robots.puma560(), tmp_path / "puma.urdf")
    with pytest.raises(SettingsError, match=r"joint1.*joint6.*do not match.*planar2"):
        export_urdf(planar_model[1], tmp_path / "puma.urdf", tmp_path / "out.urdf")
    with pytest.raises(RobotError, match="no such file"):
        export_urdf(model, tmp_path / "missing.urdf", tmp_path / "out.urdf")
    with pytest.raises(SettingsError, match="prior"):
        physical_parameters(model, prior="flat")
    assert not (tmp_path / "out.urdf").exists()


# -- the command line -----------------------------------------------------------------------------
def test_the_export_verb(arm, tmp_path, capsys):
    folder, _, _ = arm
    out = tmp_path / "cli.urdf"
    assert cli.main(["export", "--model", str(folder / "model.npz"), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "residual" in printed and "consistent" in printed and out.is_file()
    assert rd.robots.from_urdf(out).n == 2


def test_the_export_verb_refuses_bad_input_with_status_2_and_writes_nothing(arm, tmp_path, capsys):
    folder, robot, _ = arm
    before = (folder / "arm.urdf").read_bytes()
    data = exact_data(robot, (1.3, 2.9), T=1.0)
    rd.NIIM(epochs=2, progress=False).fit(data).save(tmp_path / "niim.npz")
    (tmp_path / "longer.urdf").write_text(ARM.replace('<origin xyz="0.9 0 0"/>', '<origin xyz="1.0 0 0"/>'))
    cases = [
        (["--model", str(tmp_path / "niim.npz"), "--out", str(tmp_path / "o.urdf")], "only RigidBody"),
        (["--model", str(folder / "model.npz"), "--urdf", str(tmp_path / "longer.urdf"),
          "--out", str(tmp_path / "o.urdf")], "do not match"),
        (["--model", str(folder / "model.npz"), "--urdf", str(folder / "arm.urdf"),
          "--out", str(folder / "arm.urdf")], "overwrite the input"),
        (["--model", str(folder / "model.npz"), "--out", str(folder / "arm.urdf")], "overwrite the model's URDF"),
        (["--model", str(folder / "model.npz"), "--out", str(tmp_path / "o.xml")], ".urdf"),
    ]
    for argv, words in cases:
        assert cli.main(["export", *argv]) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("robodyn: error:") and words in err and err.count("\n") == 1, err
    assert not (tmp_path / "o.urdf").exists() and not (tmp_path / "o.xml").exists()
    assert (folder / "arm.urdf").read_bytes() == before

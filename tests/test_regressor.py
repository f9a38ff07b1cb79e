"""The joint-torque regressor and base parameters: Y @ pi against inverse dynamics, the
planar arm's closed form, and base-parameter counts derived by hand.

Units: SI and radians (rad, rad/s, rad/s², N·m).
"""

from __future__ import annotations

import types

import numpy as np
import pytest

from robodyn import robots
from robodyn.errors import RobotError, SettingsError
from robodyn.identification import (
    base_parameters,
    condition_number,
    parameter_names,
    parameter_vector,
)
from robodyn.identification.regressor import regressor

from conftest import PLANAR_PARAMS, planar_M_C_G

NO_DRIVE = dict(armature=False, viscous=False, coulomb=False)


def states(n, N=200, seed=0, scale=2.0):
    rng = np.random.default_rng(seed)
    return tuple(rng.uniform(-scale, scale, (N, n)) for _ in range(3))


def rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


def symmetric_puma():
    """The PUMA 560 with motor inertia and symmetric viscous + Coulomb friction."""
    links = robots.PUMA560_LINKS
    G = np.array([link.G for link in links])
    Jm = np.array([link.Jm for link in links])
    B = np.array([link.B for link in links])
    tc = np.abs(G) * np.array([link.Tc[0] for link in links])
    return robots.PinocchioRobot(
        robots.dh_model(links, "puma560"), name="puma_sym", armature=Jm * G**2,
        viscous=B * G**2, coulomb_pos=tc, coulomb_neg=-tc,
    )


# ---------------------------------------------------------------- Y @ pi == tau
@pytest.mark.parametrize(
    "robot, flags",
    [
        (robots.puma560(), {}),  # motor inertia on, no friction (zero friction entries)
        (robots.puma560(motor_inertia=False), NO_DRIVE),
        (symmetric_puma(), {}),
        (symmetric_puma(), dict(viscous=True, coulomb=True, armature=True)),
    ],
    ids=["puma", "puma-rigid", "puma-friction", "puma-friction-all"],
)
def test_regressor_times_parameters_is_inverse_dynamics(robot, flags) -> None:
    q, qd, qdd = states(robot.n)
    Y = regressor(robot, q, qd, qdd, **flags)
    pi = parameter_vector(robot, **flags)
    assert Y.shape == (200, 6, pi.size) == (200, 6, len(parameter_names(robot, **flags)))
    assert rel(Y @ pi, robot.inverse_dynamics(q, qd, qdd)) < 1e-12


def test_dropping_drive_columns_misses_exactly_their_torque() -> None:
    robot = symmetric_puma()
    q, qd, qdd = states(6)
    tau = robot.inverse_dynamics(q, qd, qdd)
    rigid = regressor(robot, q, qd, qdd, **NO_DRIVE) @ parameter_vector(robot, **NO_DRIVE)
    F = robot.friction(qd)  # tau = ... + F, F = viscous qd + coulomb sign qd
    assert rel(rigid + robot.armature * qdd + F, tau) < 1e-12


def test_asymmetric_coulomb_is_replaced_by_its_mean_magnitude() -> None:
    robot = robots.puma560(friction=True)  # Tc+ != -Tc-
    q, qd, qdd = states(6)
    Y, pi = regressor(robot, q, qd, qdd), parameter_vector(robot)
    pos, neg = robot._coulomb_pos, robot._coulomb_neg
    # tau - Y pi = (Tc+ + Tc-)/2 wherever the joint moves: the asymmetric part.
    expected = robot.inverse_dynamics(q, qd, qdd) - (pos + neg) / 2 * (qd != 0)
    assert rel(Y @ pi, expected) < 1e-12
    assert np.allclose(pi[-6:], (pos - neg) / 2)


def test_planar2_regressor_matches_the_closed_form() -> None:
    arm = robots.planar2(**PLANAR_PARAMS, viscous=[0.3, 0.2], coulomb=[0.5, 0.1])
    q, qd, qdd = states(2, N=50, seed=3)
    Y, pi = regressor(arm, q, qd, qdd), parameter_vector(arm)
    assert Y.shape == (50, 2, 26)
    hand = np.empty_like(q)
    for k in range(q.shape[0]):
        M, C, G = planar_M_C_G(q[k], qd[k])
        hand[k] = M @ qdd[k] + C @ qd[k] + G
    hand += np.array([0.3, 0.2]) * qd + np.array([0.5, 0.1]) * np.sign(qd)
    assert rel(Y @ pi, hand) < 1e-12
    assert rel(Y @ pi, arm.inverse_dynamics(q, qd, qdd)) < 1e-12


def test_single_state_shape_and_column_layout() -> None:
    robot = robots.puma560()
    q, qd, qdd = (np.linspace(-1, 1, 6) * s for s in (1.0, 2.0, 3.0))
    Y = regressor(robot, q, qd, qdd)
    assert Y.shape == (6, 78)
    names = parameter_names(robot)
    assert names[20:23] == ["link3.m", "link3.mx", "link3.my"] and names[29] == "link3.Izz"
    assert names[61] == "joint2.armature" and names[66] == "joint1.viscous"
    assert names[77] == "joint6.coulomb"
    # Drive columns: one joint each, qdd_j, qd_j and sign(qd_j) in row j only.
    np.testing.assert_array_equal(Y[:, 60:66], np.diag(qdd))
    np.testing.assert_array_equal(Y[:, 66:72], np.diag(qd))
    np.testing.assert_array_equal(Y[:, 72:78], np.diag(np.sign(qd)))


def test_robot_without_a_pinocchio_model_is_refused() -> None:
    toy = types.SimpleNamespace(name="toy", n=2)
    with pytest.raises(RobotError, match=r"toy.*fix: .*pinocchio_model") as err:
        regressor(toy, [0, 0], [0, 0], [0, 0])  # type: ignore[arg-type]
    assert "\n" not in str(err.value)
    with pytest.raises(RobotError, match="shape"):
        regressor(robots.puma560(), np.zeros(5), np.zeros(5), np.zeros(5))


# ---------------------------------------------------------------- base parameters
def test_base_parameters_reproduce_the_torque_for_any_parameters() -> None:
    robot = robots.puma560()
    base = base_parameters(regressor(robot, *states(6, N=400, seed=1)))
    # Structural: the relation holds on other states, for parameters that are no robot's.
    Y = regressor(robot, *states(6, N=100, seed=2))
    for pi in np.random.default_rng(4).normal(size=(5, base.p)):
        assert rel(base.select(Y) @ base.project(pi), Y @ pi) < 1e-10
    unit = np.eye(base.p)[list(base.independent)]  # pi = e_i for a base column i
    np.testing.assert_allclose(base.project(unit), np.eye(base.rank))


@pytest.mark.parametrize(
    "flags, rank", [(NO_DRIVE, 36), (dict(viscous=False, coulomb=False), 40), ({}, 52)]
)
def test_puma_base_rank(flags, rank) -> None:
    """36 rigid-body base parameters; motor inertia adds 4 (joint 1's folds into link 1's
    Izz, joint 2's absorbs link 2's Izz), friction 12. The QR diagonal shows a gap of ~14
    decades at the rank, so the count does not hang on the tolerance."""
    robot = robots.puma560()
    Y = regressor(robot, *states(6, N=200, seed=5), **flags)
    Y = Y.reshape(-1, Y.shape[-1])
    base = base_parameters(Y)
    assert base.rank == rank
    d = np.sort(base.r_diag)[::-1]
    assert d[rank - 1] / d[0] > 1e-6 and (rank == d.size or d[rank] / d[0] < 1e-12)
    Yb = base.select(Y)
    assert np.linalg.matrix_rank(Yb) == rank  # full column rank
    for j in base.dependent:  # maximal: no other column adds to it
        assert np.linalg.matrix_rank(np.column_stack([Yb, Y[:, j]])) == rank


def test_planar2_base_count_by_hand() -> None:
    """Planar 2R in closed form (Khalil & Dombre's grouping): ZZ1R, ZZ2, MX2, MZ2 (the
    second in-plane moment), MX1R, MZ1: 6; without gravity MX1R and MZ1 drop out: 4.
    Drive: joint 1's armature folds into ZZ1R, joint 2's does not (+1), friction +4."""
    arm = robots.planar2(**PLANAR_PARAMS)
    q, qd, qdd = states(2, N=300, seed=6)
    assert base_parameters(regressor(arm, q, qd, qdd, **NO_DRIVE)).rank == 6
    free = robots.planar2(**{**PLANAR_PARAMS, "gravity": 0.0})
    assert base_parameters(regressor(free, q, qd, qdd, **NO_DRIVE)).rank == 4
    assert base_parameters(regressor(arm, q, qd, qdd)).rank == 11


def test_base_parameters_settings_and_describe() -> None:
    with pytest.raises(SettingsError, match="shape"):
        base_parameters(np.zeros(5))
    with pytest.raises(SettingsError, match="NaN"):
        base_parameters(np.full((4, 2), np.nan))
    with pytest.raises(SettingsError, match="zero"):
        base_parameters(np.zeros((4, 2)))
    # Column 2 = 2 * column 0: one dependent column with beta = [2, 0].
    Y = np.column_stack([[1.0, 0, 0, 1], [0, 1.0, 1, 0], [2.0, 0, 0, 2]])
    base = base_parameters(Y)
    assert base.rank == 2 and base.dependent in ((0,), (2,))
    assert rel(base.select(Y) @ base.project([1.0, 2.0, 3.0]), Y @ [1.0, 2.0, 3.0]) < 1e-15
    assert len(base.describe(["a", "b", "c"])) == 2


def test_condition_number_closed_forms() -> None:
    assert condition_number(np.eye(3)) == pytest.approx(1.0, abs=1e-15)
    Q, _ = np.linalg.qr(np.random.default_rng(0).normal(size=(10, 3)))
    assert condition_number(Q * [1.0, 4.0, 0.5]) == pytest.approx(8.0, rel=1e-12)
    assert condition_number(np.ones((4, 2))) > 1e15 or condition_number(np.ones((4, 2))) == np.inf
    assert condition_number(np.ones((1, 2))) == np.inf  # fewer rows than columns

"""An unfitted model, of every kind, given to every function that takes a model or asked for
anything it would have learned, raises NotFittedError (a RobodynError, a ValueError and an
AttributeError, as scikit-learn's) naming the fix, never a bare AttributeError."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

import robodyn as rd
from robodyn import protocols
from robodyn.errors import NotFittedError, RobodynError, SettingsError, check_fitted
from robodyn.export import export_urdf, physical_parameters
from robodyn.models.registry import MODEL_KINDS
from robodyn.trajectories import CosineTrajectory

KINDS = {"NIIM": {}, "IIM": {}, "RigidBody": {"robot": "planar2"}, "PDNIIM": {}, "PDIIM": {}, "Lagrangian": {},
         "Hybrid": {"robot": "planar2"}}
FIX = "fix: call fit(dataset) first, or load a fitted model with rd.load_model(path)"


def _unfitted(kind: str):
    return MODEL_KINDS[kind](**KINDS[kind])


@pytest.fixture(scope="module")
def ctx():
    robot = rd.robots.planar2()
    reference = CosineTrajectory(q_min=(-0.5, 0.2), q_max=(0.7, 1.4), omega=(1.3, 2.1), phi=(0.0, 0.5))
    data = rd.simulate(robot, reference, rd.SlidingMode(robot), Tp=0.01, T=0.3, progress=False)
    rng = np.random.default_rng(0)
    arrays = {name: rng.normal(size=(5, 2)) for name in ("q", "qd", "qdd", "tau")}
    return {"robot": robot, "reference": reference, "data": data, "controller": rd.SlidingMode(robot), **arrays}


def _expect_not_fitted(call) -> None:
    with pytest.raises(NotFittedError) as caught:
        call()
    assert isinstance(caught.value, RobodynError) and isinstance(caught.value, ValueError)
    assert isinstance(caught.value, AttributeError)
    assert FIX in str(caught.value) and "\n" not in str(caught.value)


def test_the_kinds_here_are_every_registered_kind():
    assert set(KINDS) == set(MODEL_KINDS)


FUNCTIONS = {
    "evaluate": lambda m, c: rd.evaluate(m, c["data"]),
    "torque_error": lambda m, c: protocols.torque_error(m, c["data"]),
    "free_run": lambda m, c: protocols.free_run(m, c["data"]),
    "closed_loop": lambda m, c: protocols.closed_loop(m, c["data"], c["reference"], c["controller"]),
    "computed_torque_tracking": lambda m, c: protocols.computed_torque_tracking(
        c["robot"], m, c["reference"], duration=0.05, Tp=0.01),
    "inertia_errors": lambda m, c: protocols.inertia_errors(m, c["robot"], c["data"]),
    "ModelPlant": lambda m, c: protocols.ModelPlant(m),
    "ComputedTorque": lambda m, c: rd.ComputedTorque(m),
    "check_fitted": lambda m, c: check_fitted(m),
}


@pytest.mark.parametrize("function", sorted(FUNCTIONS))
@pytest.mark.parametrize("kind", sorted(KINDS))
def test_functions_taking_a_model_refuse_an_unfitted_one(ctx, kind, function):
    _expect_not_fitted(lambda: FUNCTIONS[function](_unfitted(kind), ctx))


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_save_refuses_an_unfitted_model_and_writes_nothing(kind, tmp_path):
    _expect_not_fitted(lambda: _unfitted(kind).save(tmp_path / "m.npz"))
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_export_refuses_an_unfitted_rigid_body_and_any_other_kind_as_not_exportable(kind, tmp_path):
    # the kind is refused first whether fitted or not: fitting a NIIM would not make it exportable
    for call in (lambda: physical_parameters(_unfitted(kind)),
                 lambda: export_urdf(_unfitted(kind), None, tmp_path / "out.urdf")):
        if kind == "RigidBody":
            _expect_not_fitted(call)
        else:
            with pytest.raises(SettingsError, match="only RigidBody models can be exported"):
                call()
    assert not list(tmp_path.iterdir())


#: methods that need no learned state: settings, the classmethods and staticmethods that build
#: or decode, and true_target (the training target the data give, from the settings alone)
NEEDS_NO_FIT = {"fit", "get_params", "set_params", "stored_params", "params_from_json", "from_state", "decode_filter",
                "lm_settings", "true_target", "rigid_body_estimator"}


def _methods(cls) -> list[str]:
    return sorted(name for name, value in inspect.getmembers(cls, callable)
                  if not name.startswith("_") and name not in NEEDS_NO_FIT)


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_every_method_of_an_unfitted_model_that_uses_its_learned_state_refuses(ctx, kind, tmp_path):
    model = _unfitted(kind)
    arguments = {**ctx, "dataset": ctx["data"], "path": tmp_path / "m.npz", "q_prev": ctx["q"]}
    methods = _methods(type(model))
    assert {"predict", "inertia", "bias", "inverse_inertia", "save", "check_compatible"} <= set(methods)
    for name in methods:
        signature = inspect.signature(getattr(model, name))
        required = [p for p in signature.parameters.values() if p.default is p.empty
                    and p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
        unknown = [p.name for p in required if p.name not in arguments]
        assert not unknown, f"{kind}.{name}: give the test an argument for {unknown}"
        try:
            getattr(model, name)(*(arguments[p.name] for p in required))
        except NotFittedError as exc:
            assert FIX in str(exc)
        else:
            raise AssertionError(f"{kind}.{name} ran on an unfitted model")
    assert not list(tmp_path.iterdir())


def test_learned_attributes_of_an_unfitted_model_are_not_fitted_errors_and_hasattr_still_says_no():
    model = rd.NIIM()
    _expect_not_fitted(lambda: model.n_)
    assert not hasattr(model, "weights_") and getattr(model, "Tp_", None) is None
    with pytest.raises(AttributeError) as caught:
        model.no_such_setting  # noqa: B018 (not learned state: a plain AttributeError)
    assert not isinstance(caught.value, NotFittedError)


def test_robots_are_not_estimators_and_pass_the_check(ctx):
    check_fitted(ctx["robot"])
    rd.ComputedTorque(ctx["robot"])  # a robot's dynamics need no fit

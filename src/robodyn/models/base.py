"""What every identified model shares: settings, the fitted check, the data check, files.

Units: q in rad, q̇ in rad/s, γ in rad/s², τ in N·m, Tp in s, M in kg·m².

An identified model is an estimator in the scikit-learn manner: ``__init__`` stores its
hyperparameters (keyword-only) and nothing else, ``fit`` validates, learns and returns
``self``, learned state ends in ``_``. It offers the interface a controller uses, as a
robot does, with the meanings :mod:`robodyn.dynamics` defines:

- ``inertia(q)`` (N, n, n), ``bias(q, qd)`` (N, n), ``friction(qd)`` (N, n) and
  ``inverse_dynamics(q, qd, qdd) = M(q) qdd + bias(q, qd)`` (N, n): the continuous-time
  model, ``bias`` holding everything but M q̈ (friction and offsets included);
- ``predict(dataset)``: one-step predictions q(k+1), (N−2, n).

A model kind is saved by :meth:`IdentifiedModel.save` through :mod:`robodyn.io.model_files`:
the kind gives its learned arrays and a JSON state (:meth:`to_state`), and is rebuilt from
its hyperparameters and that state (:meth:`from_state`); the file stores every
hyperparameter, so a loaded model has exactly the settings of the saved one.
"""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any, ClassVar

import numpy as np

from ..checks import finite_positive, is_int  # defined here before robodyn.checks
from ..data import Dataset
from ..errors import DataError, ModelFileError, SettingsError, check_fitted, is_fitted
from ..io.model_files import write_model_file
from ..lm import LMSettings
from ..robots.base import Robot
from .urdf_names import relative_urdf_names

__all__ = ["IdentifiedModel", "TP_RTOL", "check_dataset", "check_lm_params", "finite_positive", "is_int", "lm_settings_of"]

#: Relative tolerance when a dataset's Tp is compared with a model's.
TP_RTOL = 1e-6


def check_dataset(value: Any, what: str = "dataset") -> Dataset:
    """``value`` if it is a :class:`~robodyn.data.Dataset`; else a TypeError naming the fix."""
    if isinstance(value, Dataset):
        return value
    hint = ("load it first with rd.load_dataset(path)" if isinstance(value, (str, bytes))
            or hasattr(value, "__fspath__") else
            "build one with rd.Dataset(t, q, tau) or load a file with rd.load_dataset(path)")
    raise TypeError(f"{what} must be a robodyn Dataset, got {type(value).__name__}; {hint}")


def _encode_setting(value: Any) -> Any:
    """A hyperparameter as JSON: tuples, lists and arrays as lists, LMSettings as a dict tagged
    with its type, a Robot as its description."""
    if isinstance(value, LMSettings):
        return {"LMSettings": dataclasses.asdict(value)}
    if isinstance(value, Robot):
        return value.describe()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (tuple, list)):
        return [_encode_setting(v) for v in value]
    return value


class IdentifiedModel:
    """Base class of robodyn's identified models. Use a model kind (``NIIM``, ``IIM``, ...).

    Subclasses set :attr:`kind` (the name in model files and the registry), implement
    ``fit``, ``predict``, ``inertia``, ``bias`` (and ``friction`` where the kind has a
    friction term of its own), :meth:`to_state` and :meth:`from_state`,
    and list every hyperparameter as a keyword-only argument of ``__init__`` stored under
    its own name.
    """

    kind: ClassVar[str] = ""
    #: hyperparameters that are not stored in model files (how a fit runs, not what it is)
    runtime_params: ClassVar[tuple[str, ...]] = ("progress", "n_jobs")
    #: hyperparameters holding tuples (restored as tuples from a file's JSON lists)
    tuple_params: ClassVar[tuple[str, ...]] = ()

    # -- hyperparameters --------------------------------------------------------------------
    @classmethod
    def _param_names(cls) -> list[str]:
        signature = inspect.signature(cls.__init__)
        return [name for name, p in signature.parameters.items()
                if name != "self" and p.kind == p.KEYWORD_ONLY]

    def get_params(self, deep: bool = True) -> dict[str, Any]:
        """Every hyperparameter by name, as given to ``__init__`` (scikit-learn's convention);
        with ``deep``, also those of a nested estimator (a hybrid's ``rigid_body``) as
        ``rigid_body__<name>``."""
        params = {name: getattr(self, name) for name in self._param_names()}
        if deep:
            for name, value in list(params.items()):
                if isinstance(value, IdentifiedModel):
                    params.update({f"{name}__{key}": v for key, v in value.get_params(deep=True).items()})
        return params

    def set_params(self, **params: Any) -> "IdentifiedModel":
        """Set hyperparameters by name, ``rigid_body__<name>`` for a nested estimator's
        (scikit-learn's convention); returns ``self``. The values are checked where
        ``__init__``'s are, at ``fit``; a fitted model keeps its fit until it is fitted again.

        Raises
        ------
        SettingsError
            A name the estimator does not have (one line naming those it has).
        """
        known = self._param_names()
        direct, nested = {}, {}
        for key, value in params.items():
            name, inner, rest = key.partition("__")
            if name not in known:
                raise SettingsError(f"<settings>: {type(self).__name__} has no setting {key!r}; "
                                    f"fix: use one of {', '.join(known)}")
            if inner and not isinstance(getattr(self, name), IdentifiedModel):
                raise SettingsError(f"<settings>: {key!r} sets a setting of {name}, which is not an estimator "
                                    f"here; fix: pass {name}=<an estimator> first, or set {name} itself")
            if inner:
                nested.setdefault(name, {})[rest] = value
            else:
                direct[name] = value
        if direct:  # through __init__, so that what it derives from a setting follows it
            type(self).__init__(self, **{**self.get_params(deep=False), **direct})
        for name, inner_params in nested.items():
            getattr(self, name).set_params(**inner_params)
        return self

    def stored_params(self) -> dict[str, Any]:
        """The hyperparameters a model file keeps, as JSON values."""
        return {name: _encode_setting(value) for name, value in self.get_params(deep=False).items()
                if name not in self.runtime_params}

    @classmethod
    def params_from_json(cls, stored: dict[str, Any], source: str) -> dict[str, Any]:
        """Hyperparameters from a model file's JSON (see :meth:`stored_params`), checked.

        Raises :class:`~robodyn.errors.ModelFileError` for unknown names or settings the
        estimator refuses.
        """
        known = set(cls._param_names()) - set(cls.runtime_params)
        unknown = sorted(set(stored) - known)
        if unknown:
            raise ModelFileError(f"{source}: unknown setting(s) {unknown[:5]} for a {cls.kind} model; "
                                 "fix: write the file with this robodyn version, or retrain")
        params: dict[str, Any] = {}
        for name, value in stored.items():
            if isinstance(value, dict) and set(value) == {"LMSettings"} and isinstance(value["LMSettings"], dict):
                try:
                    value = LMSettings(**value["LMSettings"])
                except (TypeError, SettingsError) as exc:
                    raise ModelFileError(f"{source}: setting {name!r} is not valid LM settings "
                                         f"({' '.join(str(exc).split())[:200]}); fix: retrain the model") from None
            elif name in cls.tuple_params and isinstance(value, list):
                value = tuple(value)
            params[name] = value
        try:
            cls(**params)._validate_params()
        except (SettingsError, TypeError) as exc:
            raise ModelFileError(f"{source}: its settings are not valid ({' '.join(str(exc).split())[:200]}); "
                                 "fix: retrain the model") from None
        return params

    def _validate_params(self) -> None:
        """Check the hyperparameters (called by ``fit``); raise SettingsError naming the fix."""

    def __repr__(self) -> str:
        shown = ", ".join(f"{k}={v!r}" for k, v in self.get_params(deep=False).items() if k not in self.runtime_params)
        return f"{type(self).__name__}({shown})"

    # -- fitted state -------------------------------------------------------------------------
    def _check_fitted(self) -> None:
        check_fitted(self)

    def __getattr__(self, name: str) -> Any:
        # Called only for an attribute that is not there: learned state (``n_``, ``Tp_``, ...)
        # of a model not fitted yet is a NotFittedError (an AttributeError too) with its fix,
        # whichever method of whichever kind asked for it first.
        if name.endswith("_") and not name.startswith("__") and not is_fitted(self):
            check_fitted(self)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def check_compatible(self, dataset: Dataset, *, n: int | None = None, Tp: float | None = None) -> None:
        """Refuse data of another robot (n) or another sampling time (Tp) with a DataError."""
        dataset = check_dataset(dataset)
        n = self.n_ if n is None else n
        Tp = self.Tp_ if Tp is None else Tp
        if dataset.n != n:
            raise DataError(f"the data have {dataset.n} joints but the model has {n}; "
                            "fix: use data of the robot the model was trained on")
        if abs(dataset.Tp - Tp) > TP_RTOL * Tp:
            raise DataError(
                f"the data's sampling time Tp = {dataset.Tp:g} s differs from the model's {Tp:g} s "
                f"(relative tolerance {TP_RTOL:g}); fix: resample the data or train a model at this Tp")

    def _as_states(self, q: Any, name: str = "q") -> tuple[np.ndarray, bool]:
        """``q`` as (N, n) float64 and whether one state (n,) was given."""
        self._check_fitted()
        a = np.asarray(q, dtype=float)
        if a.ndim not in (1, 2) or a.shape[-1] != self.n_:
            raise SettingsError(f"{name} has shape {a.shape}; fix: pass ({self.n_},) for one state "
                                f"or (N, {self.n_}) for N states")
        return np.atleast_2d(a), a.ndim == 1

    def inertia_and_bias(self, q: Any, qd: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(inertia(q), bias(q, qd))``: what a plant needs at each step. Kinds that compute
        both from one evaluation of their networks override this."""
        return self.inertia(q), self.bias(q, qd)

    def inverse_inertia(self, q: Any) -> np.ndarray:
        """M(q)⁻¹, (N, n, n) for q (N, n) or (n, n) for q (n,); pseudo-inverse where singular."""
        return np.linalg.pinv(self.inertia(q))

    def inverse_dynamics(self, q: Any, qd: Any, qdd: Any) -> np.ndarray:
        """The whole torque ``M(q) qdd + bias(q, qd)``, N·m: (N, n) for (N, n) inputs, (n,) for (n,).

        Parameters
        ----------
        q, qd, qdd : array_like, shape (n,) or (N, n)
            Positions, rad; velocities, rad/s; accelerations, rad/s².
        """
        states, single = self._as_states(q)
        accelerations, _ = self._as_states(qdd, "qdd")
        if accelerations.shape != states.shape:
            raise SettingsError(f"<array>: q and qdd must have one shape, got {np.shape(q)} and {np.shape(qdd)}")
        tau = np.einsum("kij,kj->ki", self.inertia(states), accelerations) + self.bias(states, qd)
        return tau[0] if single else tau

    def friction(self, qd: Any) -> np.ndarray:
        """The friction this model keeps apart from the rest of ``bias``, N·m, ``F · q̇ ≥ 0``
        (:mod:`robodyn.dynamics`); zeros here: a kind without a friction term of its own
        holds what friction it learned inside ``bias``. (N, n) or (n,) for q̇ of that shape."""
        velocities, single = self._as_states(qd, "qd")
        out = np.zeros_like(velocities)
        return out[0] if single else out

    # -- files ------------------------------------------------------------------------------------
    def to_state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        """The learned state: float arrays by name and a JSON-serialisable dict."""
        raise NotImplementedError

    @classmethod
    def from_state(cls, params: dict[str, Any], arrays: dict[str, np.ndarray], state: dict[str, Any],
                   *, n: int, Tp: float, source: str) -> "IdentifiedModel":
        """A fitted model from :meth:`to_state`'s output; ModelFileError where it does not fit."""
        raise NotImplementedError

    def save(self, path) -> None:
        """Write the fitted model to ``path`` (.npz), atomically; read it with ``rd.load_model``.

        A URDF the model needs is named relative to the file's folder, with its SHA-256
        (:mod:`robodyn.models.urdf_names`): it must lie in that folder (ModelFileError if not).
        """
        self._check_fitted()
        arrays, state = self.to_state()
        write_model_file(path, kind=self.kind, n=self.n_, Tp=self.Tp_,
                         params=relative_urdf_names(self.stored_params(), path),
                         state=relative_urdf_names(state, path), arrays=arrays)


def check_lm_params(model: Any) -> None:
    """The settings every LM-trained kind shares: ``lm``, ``epochs`` (given once) and ``seed``."""
    if model.lm is not None and not isinstance(model.lm, LMSettings):
        raise SettingsError(f"lm must be an LMSettings or None, got {type(model.lm).__name__}; "
                            "fix: lm=rd.LMSettings(mu=1e-3, ...)")
    if model.epochs is not None:
        if not is_int(model.epochs) or model.epochs < 0:
            raise SettingsError(f"epochs must be an integer >= 0, got {model.epochs!r}")
        if model.lm is not None and model.lm.epochs != model.epochs:
            raise SettingsError(f"epochs={model.epochs} and lm.epochs={model.lm.epochs} disagree; "
                                "fix: give the epoch limit once, as epochs= or as lm=LMSettings(epochs=...)")
    if not is_int(model.seed) or model.seed < 0:
        raise SettingsError(f"seed must be an integer >= 0, got {model.seed!r}")


def lm_settings_of(model: Any, default: LMSettings) -> LMSettings:
    """``model.lm`` (or ``default``) with ``model.epochs`` where given."""
    settings = model.lm or default
    return settings if model.epochs is None else dataclasses.replace(settings, epochs=int(model.epochs))

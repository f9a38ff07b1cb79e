"""The rigid-body model's consistent solve: its prior, scales and the call of the solver.

Units: SI and radians; standard parameters as in :mod:`robodyn.identification.regressor`.

:class:`~robodyn.models.rigid_body.RigidBody` with ``consistent`` on (the default for a
URDF robot) replaces its least-squares base parameters by ``π_b = K φ`` of the standard
parameters φ of :func:`robodyn.identification.consistent.fit_consistent`: every body's
pseudo-inertia positive definite, armature, viscous and Coulomb coefficients ≥ 0 (offsets
free), the prior the URDF's own parameters (``"robot"``) or, for a built-in robot whose
inertial data the estimator must not use, the ``"neutral"`` uniform rods of
:mod:`robodyn.export.priors` sized by the least-squares fit. Its M(q) is then positive
definite at every q by construction (each body's spatial inertia is).
"""

from __future__ import annotations

import dataclasses
import warnings
from typing import Any

import numpy as np

from ..checks import check_bool, check_real, is_real
from ..errors import SettingsError
from ..robots.urdf import URDFRobot
from .rigid_body_gain import alternate, gain_warnings, identifiable, initial_gains, scaled_columns

__all__ = ["DRIVE_KINDS", "EffortWarning", "FREE_KINDS", "check_efforts", "base_map", "check_settings", "consistent_parameters",
           "effort_joints", "given_scale", "scaled_columns", "scaled_efforts"]

#: The per-joint drive columns a RigidBody may have, in its column order.
DRIVE_KINDS = ("armature", "viscous", "coulomb", "coulomb_offset", "offset")
#: Those whose coefficient may take either sign.
FREE_KINDS = ("coulomb_offset", "offset")
#: The URDF's torque per unit of recorded effort outside this range makes the efforts suspect.
PLAUSIBLE_GAIN = (0.2, 5.0)
#: ... judged only where the URDF's rigid-body torque carries this share of the effort's RMS.
MIN_SHARE = 0.3


class EffortWarning(UserWarning):
    """A joint's recorded effort runs against the URDF's own torque, or is far from it in size."""


def check_efforts(Rj: np.ndarray, weights: np.ndarray, K: np.ndarray, pi0: np.ndarray, nb: int,
                  columns: tuple[int, ...], names: list[str], warn: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The URDF's torque per unit of each fitted joint's recorded effort (n,), N·m per unit, the
    share of each effort's RMS that the URDF's rigid-body torque carries (n,) (0 where not
    fitted), and an :class:`EffortWarning` for a negative (flipped sign) or implausible gain.

    Per joint, the recorded effort is regressed on the URDF's rigid-body torque ``Y_j π₀``
    (its drive terms left out: a URDF rarely has them) together with the joint's own drive
    columns (armature, friction, offsets: what the URDF lacks must not bias the gain), from the
    R factors exactly; the gain is the inverse of the URDF torque's coefficient. 1 where a
    joint is not fitted or its coefficient is 0. No warning where the URDF's torque term
    carries less than :data:`MIN_SHARE` of the effort's RMS (a light wrist whose torque is
    mostly its drive's: the gain says nothing there), nor with ``warn`` off (the gains are
    identified: :mod:`.rigid_body_gain` warns about them)."""
    n, r = len(Rj), Rj.shape[1] - 1
    rigid = pi0.copy()
    rigid[10 * nb:] = 0.0
    a_all = np.einsum("jab,b->ja", Rj[:, :, :r], K @ rigid)
    gains, shares = np.ones(n), np.zeros(n)
    for j in np.flatnonzero(weights > 0):
        own = [i for i, c in enumerate(columns) if c >= 10 * nb and (c - 10 * nb) % n == j]
        A = np.column_stack([a_all[j], Rj[j, :, own].T]) if own else a_all[j][:, None]
        coefficient = np.linalg.lstsq(A, Rj[j, :, r], rcond=None)[0][0]
        gains[j] = 1.0 / coefficient if coefficient != 0 else np.inf
        g = gains[j]
        share = shares[j] = abs(coefficient) * np.linalg.norm(a_all[j]) / max(np.linalg.norm(Rj[j, :, r]), 1e-300)
        if not warn or share < MIN_SHARE:  # the URDF's rigid-body torque explains too little of the effort to judge it
            continue
        if g < 0:
            warnings.warn(f"joint {names[j]}: its recorded effort runs against the URDF's own torque (gain {g:.3g} "
                          "N.m per unit along the log): its sign is probably flipped; fix: --effort-scale with a "
                          "negative number for it", EffortWarning, stacklevel=4)
        elif not PLAUSIBLE_GAIN[0] <= g <= PLAUSIBLE_GAIN[1]:
            warnings.warn(f"joint {names[j]}: the URDF's torque is {g:.3g} x its recorded effort along the log: the "
                          "effort is probably not in N.m (or the URDF's inertials are far off); fix: --effort-scale "
                          "with the N.m per unit", EffortWarning, stacklevel=4)
    return gains, shares


def scaled_efforts(dataset: Any, gains: np.ndarray) -> Any:
    """``dataset`` with τ = gains · effort (a new Dataset; the same one if every gain is 1)."""
    if np.all(gains == 1.0):
        return dataset
    return dataclasses.replace(dataset, tau=dataset.tau * gains)  # the measured q̇ and meta kept


def base_map(base: Any) -> np.ndarray:
    """K (r, p) with ``base.project(φ) = K φ``."""
    K = np.zeros((base.rank, base.p))
    K[:, list(base.independent)], K[:, list(base.dependent)] = np.eye(base.rank), base.beta
    return K


def consistent_parameters(model: Any, pin_model: Any, base: Any, factors: dict[str, np.ndarray | None],
                          weights: np.ndarray) -> tuple[np.ndarray, dict[str, Any]]:
    """The consistent standard parameters φ (p,) of a fitted-by-LS RigidBody and a summary.

    Parameters
    ----------
    model : RigidBody
        Fitted by least squares already (the neutral prior reads its M(q)).
    pin_model : pinocchio.Model
    base : BaseParameters
    factors : dict
        ``"all"``, ``"train"``, ``"held_out"``: per-joint R factors (n, r+1, r+1) of
        ``[Y_b,j τ_j]`` (the last two None where nothing is held out).
    weights : ndarray (n,)
        Per-joint weights (0: the joint is not fitted).

    Returns
    -------
    phi : ndarray (p,)
    summary : dict
        ``prior`` (its kind), ``rho``, ``method``, ``validation`` (ρ → held-out value).

    With ``model.effort_gain`` on, a URDF prior and no given ``effort_scale``, the per-joint
    effort gains are identified with φ (:mod:`.rigid_body_gain`) and set as
    ``model.effort_gain_`` (n,) (and ``model.gain_history_``, the objective per step).
    """
    from ..export import priors  # deferred: scipy.optimize (through robodyn.export.priors)
    from ..identification.consistent import LeastSquares, fit_consistent  # deferred: scipy.optimize (through robodyn.identification.consistent)

    nb, n = pin_model.njoints - 1, pin_model.nv
    kinds = [k for k in DRIVE_KINDS if getattr(model, k)]
    p = base.p
    kind = "robot" if isinstance(model.robot_, URDFRobot) else "neutral"
    rng = np.random.default_rng(0x9E17)
    states = rng.uniform(-np.pi, np.pi, (50, n))
    pi0, kind = priors.resolve_prior(kind, model, model.robot_, pin_model, states, p)
    _, length = priors.link_geometry(pin_model)
    massless = pi0[: 10 * nb: 10].max() <= 0
    fallback = float(priors.neutral_prior(model, pin_model, states, 0)[0]) if massless else 1.0
    scale = priors.scales(pi0, nb, n, kinds, length, fallback)
    bounded = np.concatenate([np.zeros(10 * nb, bool)] + [np.full(n, k not in FREE_KINDS) for k in kinds])
    KS = base_map(base) * scale
    z0 = pi0 / scale
    identify = kind == "robot" and bool(getattr(model, "effort_gain", False)) and model.effort_scale is None
    model.urdf_effort_gain_, shares = (check_efforts(factors["all"], weights, base_map(base), pi0, nb,
                                                     base.independent, list(pin_model.names)[1:], warn=False)
                                       if kind == "robot" else (None, None))
    free = np.zeros(len(weights), bool)
    if identify:
        start = initial_gains(model.urdf_effort_gain_, weights > 0)
        free = identifiable(start, shares, weights, MIN_SHARE, PLAUSIBLE_GAIN)
    if kind == "robot" and not free.any():  # no gain to identify: the plain consistent fit, its warnings said
        check_efforts(factors["all"], weights, base_map(base), pi0, nb, base.independent,
                      list(pin_model.names)[1:], warn=True)
        if identify:
            model.effort_gain_, model.gain_history_ = np.ones(len(weights)), []
    if free.any():
        solution, gains, history = alternate(factors, weights, KS, z0, nb, bounded, model.prior_weight,
                                             np.where(free, start, 1.0), free)
        gain_warnings(gains, weights > 0, list(pin_model.names)[1:])
        model.effort_gain_, model.gain_history_ = gains, history
    else:
        everything = LeastSquares.from_factors(factors["all"], weights, KS)
        held, train = None, everything
        if factors.get("held_out") is not None and factors.get("train") is not None:
            train = LeastSquares.from_factors(factors["train"], weights, KS, c=everything.c)
            held = LeastSquares.from_factors(factors["held_out"], weights, KS, c=everything.c)
        solution = fit_consistent(train, held, everything, z0, nb, bounded, model.prior_weight)
    summary = {"prior": kind, "rho": solution.rho, "method": solution.method,
               "validation": {repr(k): v for k, v in solution.validation.items()}}
    return solution.z * scale, summary


def check_settings(model: Any) -> None:
    """SettingsError for unusable ``effort_scale``, ``effort_gain``, ``consistent`` or ``prior_weight``."""
    scale = model.effort_scale
    scale = tuple(np.ravel(scale).tolist()) if isinstance(scale, (list, np.ndarray)) else scale
    if not (scale is None or (isinstance(scale, tuple) and scale and all(
            is_real(v) and np.isfinite(v) and v != 0 for v in scale))):
        raise SettingsError(f"<settings>: effort_scale must be None or one nonzero number per joint (N·m per "
                            f"effort unit, negative where the sign is flipped), got {str(scale)[:60]}")
    gain = getattr(model, "effort_gain", True)
    check_bool(gain, f"<settings>: effort_gain must be True or False, got {gain!r}")
    if model.consistent is not None:
        check_bool(model.consistent, f"<settings>: consistent must be None, True or False, got {model.consistent!r}")
    rho = model.prior_weight
    if rho is not None:
        check_real(rho, f"<settings>: prior_weight must be None or a number >= 0, got {rho!r}; "
                   "fix: leave it None to choose it on held-out data", low=0)
    if rho is not None and model.consistent is False:
        raise SettingsError("<settings>: prior_weight is the consistent solve's, and consistent is off; "
                            "fix: drop prior_weight (--prior-weight) or consistent=False (--no-consistent)")


def effort_joints(episodes: list[Any], n: int) -> np.ndarray:
    """The joints whose effort is recorded (:attr:`robodyn.data.Dataset.effort_joints` of the
    first episode: ``meta["effort_joints"]``, all if absent), sorted 0-based indices."""
    return np.asarray(episodes[0].effort_joints, dtype=int)


def given_scale(scale: Any, n: int) -> np.ndarray:
    """The given effort scales (n,), ones if none."""
    if scale is None:
        return np.ones(n)
    if len(scale) not in (1, n):
        raise SettingsError(f"<settings>: effort_scale has {len(scale)} numbers for {n} joints; fix: give one per joint")
    return np.broadcast_to(np.asarray(scale, dtype=float), (n,)).copy()

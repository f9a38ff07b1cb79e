"""The rigid-body model identified by linear least squares: the reference the field trusts.

Units: q in rad, q̇ in rad/s, γ and q̈ in rad/s², τ in N·m, Tp in s, M in kg·m²; base
parameters in the units of their regressor columns (kg, kg·m, kg·m², N·m·s/rad, N·m).

``τ = Y(q, q̇, q̈) π = M q̈ + C q̇ + G + viscous·q̇ + coulomb·sign(q̇) [+ offset·|sign(q̇)|]``
(:mod:`robodyn.identification.regressor`), of which only the base combinations
``π_b = π_ind + β π_dep`` act on τ. ``fit`` solves ``Y_b(q(k), q̇(k), γ(k)) π_b ≈ τ_in(k)``,
k = 1 … N−2 of each episode, by least squares on the signals of
:mod:`robodyn.signals.discretisation`, or of :mod:`robodyn.signals.filtering` with ``filter=``.

Episodes: signals and filter stay within each; ``predict*`` and ``torque_input`` are per
episode, stacked. Friction on sampled data: :mod:`robodyn.signals.friction`, ``docs/noise.md``.

The base columns are the robot's *structural* base (pivoted QR at seeded random states),
not the data's: fits on different data then have parameters that mean the same thing, and
what the data fail to excite is *reported* (``rank_ < n_base_``, a
:class:`RankDeficientWarning`, infinite ``base_std_``; those directions get the
minimum-norm solution in column-scaled coordinates) instead of silently dropped.

Memory is bounded, and the fit never forms normal equations: :mod:`.rigid_body_fit`.

The regressor and the continuous interface (``inertia``, ``bias``, ``friction``) are
:mod:`.rigid_body_dynamics`'s; the effort's delay :mod:`.rigid_body_delay`'s.
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .. import defaults, robots
from ..checks import check_int, check_real, finite_positive
from ..data import Dataset
from ..errors import RobodynError, SettingsError
from ..io.named_files import urdf_named_inside
from ..robots.base import Robot
from ..robots.urdf import URDFRobot
from ..signals import discretisation as disc
from ..signals.filtering import NO_FILTER, FilterSettings, filtered_signals
from ..signals.friction import check_coulomb_column
from .base import IdentifiedModel
from .episodes import as_episodes
from .filter_param import FilterParam
from .qr_solve import joint_rss
from .rigid_body_consistent import (base_map, check_settings, consistent_parameters, effort_joints,
                                    given_scale, scaled_columns, scaled_efforts)
from .rigid_body_dynamics import RigidBodyDynamics
from .rigid_body_delay import advanced_dataset, candidate_lags, check_effort_delay, delayed
from .rigid_body_fit import (check_acceleration_choice, check_episodes, check_velocity_choice, choose_acceleration,
                             choose_velocity, chunk_items, factor_and_solve, without_velocity)
from .rigid_body_signals import chunk_signals, episode_columns, predict_gamma_columns
from .stick_slip import stick_slip_gamma

__all__ = ["RigidBody", "RankDeficientWarning"]

#: A base parameter whose unit vector lies this much in the data's null space is unexcited.
NULL_FRACTION = 1e-8
_ROBOT_FIX = "fix: pass robot='puma560', 'planar2', a robot description dict or a Robot"
_REBUILD_ERRORS = (RobodynError, TypeError, ValueError, KeyError, OSError, MemoryError, RecursionError)


class RankDeficientWarning(RuntimeWarning):
    """The data do not excite every base parameter of the robot's structure."""


class RigidBody(RigidBodyDynamics, FilterParam, IdentifiedModel):
    """Rigid-body model ``τ = Y(q, q̇, q̈) π`` identified by least squares on base parameters.

    Parameters
    ----------
    robot : str, dict or Robot
        ``"puma560"``, ``"planar2"``, a ``Robot.describe()`` dict, or a Robot (stored as its
        ``describe()``). Only its kinematics and gravity are used, never its inertial parameters.
    armature, viscous, coulomb : bool
        Per-joint columns ``q̈_j`` (kg·m²), ``q̇_j`` (N·m·s/rad), ``sign(q̇_j)`` (N·m). Default on.
    offset : bool
        A constant torque per joint (N·m, column 1 in row j). Default off.
    effort_scale : None or sequence of float
        N·m per unit of each joint's recorded effort, negative where its sign is flipped:
        τ = s_j · effort, i.e. the effort gain fixed at g_j = 1/s_j. None: not given.
    effort_gain : bool
        With the consistent solve and no ``effort_scale``: identify a gain g_j per joint, the
        log's effort being g_j × the model's N·m (:mod:`.rigid_body_gain`). Default on.
    coulomb_offset : bool
        Add ``|sign(q̇_j)|`` (N·m) for Coulomb torques that differ with the direction:
        ``c₊ = coulomb + offset``, ``c₋ = −coulomb + offset`` (the PUMA 560's). Default off.
    weighting : {"ols", "wls"}
        Ordinary LS, or two-step weighted LS with per-joint weights 1/σ_j² of an OLS fit.
    discretisation : {"paper", "zoh"}
        Torque input and velocity of the discrete model (:mod:`robodyn.signals.discretisation`), "zoh" by default.
    filter : FilterSettings
        Filter of q and τ before the differences (:mod:`robodyn.signals.filtering`), in the fit and
        in the model's own predictions; default none (the raw signals, exactly). With a
        filter the Coulomb and offset columns pass through it too.
    coulomb_column : {"sign", "window", "smooth"}
        The Coulomb column: sign(q̇(k)) (default), its mean over the window of γ(k), or
        tanh(q̇/v_s), none at rest (:mod:`robodyn.signals.friction`).
    acceleration : {"position", "velocity", "auto"}
        γ(k) from the (filtered) q (default), from the measured velocity where the data have
        one (:func:`robodyn.signals.filtering.filtered_signals`), or whichever of the two
        predicts the last 20 % of the data better (:func:`.rigid_body_fit.choose_acceleration`).
    velocity : {"measured", "positions", "auto"}
        q̇ from the data's measured velocity where they have one (default), from the positions
        only, or the measured one where it is the positions' derivative (:mod:`robodyn.signals.velocity`).
    stick_slip : bool
        One-step predictions with the Coulomb friction implicit in the step: a joint the
        identified friction can hold stays put (:mod:`.stick_slip`). Default off: the law at q̇(k).
    effort_delay : "none", "auto" or tuple of float
        How many seconds each joint's recorded effort lags the motion (:mod:`.rigid_body_delay`):
        none (default), identified per joint in the fit ("auto", whole samples up to 80 ms), or
        given (s, one value or one per joint).
    min_speed : float
        rad/s; samples where |q̇_j| is below it are left out of joint j's equations, where
        sign(q̇) is unreliable (reversals within a sample, sticking). Default 0: all samples.
    rcond : float, optional
        Relative threshold on the singular values of the column-scaled base regressor on the
        data below which a direction counts as not excited. Default ``max(rows, r)·eps``.
    chunk_size : int
        Samples per regressor chunk (about ``chunk_size·n·p·8`` bytes each); with a filter,
        each episode's filtered signals (six arrays of its size) are held whole as well.
    progress : bool, optional
        Progress bar over chunks; default only on a terminal.
    n_jobs : int, optional
        Worker processes for the chunks (None: one); the result does not depend on it.
    consistent : bool, optional
        Physically consistent identification (:mod:`.rigid_body_consistent`; M(q) positive
        definite by construction). None (default): on for a URDF robot, off for a built-in one.
    prior_weight : float, optional
        ρ ≥ 0 of the consistent solve (:mod:`robodyn.identification.consistent`); None
        (default): chosen on the last 20 % of each episode.

    Attributes
    ----------
    base_parameters_, base_std_ : ndarray (r,)
        π_b and its standard deviations (inf where the data do not excite it).
    base_, base_columns_, base_names_ : BaseParameters, tuple of int, list of str
        The structural base (``base_.project(π)``), its columns, each as a readable sum.
    full_parameters_ : ndarray (p,)
        The minimum-norm π with ``base_.project(π) = π_b``.
    rank_, n_base_, condition_number_ : int, int, float
        Base parameters the data excite, the structure's count r, the condition number of
        the (weighted) base regressor on the training data (SI units, unscaled).
    residual_rms_, joint_sigma_, rows_used_ : ndarray (n,)
        RMS residual of the fit and the OLS σ_j (N·m); the samples each joint kept.
    consistent_ : dict or None
        The consistent solve's summary (None if off; ``base_std_`` stays the LS one).
    effort_gain_, effort_scale_ : ndarray (n,)
        The log's effort units per N·m of each joint (identified, 1/``effort_scale`` or 1), its inverse:
        ``inertia``, ``bias``, ``friction`` are N·m, ``predict_torque``, ``torque_input`` the log's units.
    fitted_joints_ : ndarray of int
        The joints whose torque equations were fitted (those with a recorded effort).
    velocity_, velocity_check_, acceleration_, acceleration_scores_ : str, dict or None, str, dict
        The velocity ("measured" or "positions") and the source of γ used, and for "auto" what
        chose them (the velocity's ``disagreement`` and ``lag_s`` per joint; each source's score).
    effort_delay_ : ndarray (n,)
        Each joint's effort delay, s (whole samples; 0 without ``effort_delay``).
    """

    kind = "RigidBody"
    tuple_params = ("effort_scale", "effort_delay")
    target_name = "tau"  # evaluate() reads target_*, predict_target, true_target
    target_unit = "N·m"

    def __init__(self, *, robot: str | dict | Robot | None = None, armature: bool = True,
                 viscous: bool = True, coulomb: bool = True, coulomb_offset: bool = False,
                 weighting: str = defaults.RIGID_BODY_WEIGHTING, discretisation: str = defaults.RIGID_BODY_DISCRETISATION,
                 filter: FilterSettings = NO_FILTER, coulomb_column: str = defaults.RIGID_BODY_COULOMB_COLUMN,
                 min_speed: float = 0.0, rcond: float | None = None, chunk_size: int = 20000,
                 progress: bool | None = None, n_jobs: int | None = None, consistent: bool | None = defaults.RIGID_BODY_CONSISTENT,
                 prior_weight: float | None = defaults.RIGID_BODY_PRIOR_WEIGHT, offset: bool = False,
                 effort_scale: tuple[float, ...] | None = None, effort_gain: bool = defaults.RIGID_BODY_EFFORT_GAIN,
                 acceleration: str = "position", effort_delay: str | tuple[float, ...] = "none",
                 velocity: str = "measured", stick_slip: bool = False):
        self.robot = robot  # settings stored as given (scikit-learn's rule); checked and used at fit
        self.armature, self.viscous, self.coulomb, self.coulomb_offset = armature, viscous, coulomb, coulomb_offset
        self.weighting, self.discretisation, self.min_speed = weighting, discretisation, min_speed
        self.filter, self.coulomb_column = filter, coulomb_column
        self.rcond, self.chunk_size, self.progress, self.n_jobs = rcond, chunk_size, progress, n_jobs
        self.consistent, self.prior_weight = consistent, prior_weight
        self.offset, self.effort_gain, self.acceleration = offset, effort_gain, acceleration
        self.effort_scale, self.effort_delay, self.velocity = effort_scale, effort_delay, velocity
        self.stick_slip = stick_slip

    # -- settings and the regressor ------------------------------------------------------------
    def _validate_params(self) -> None:
        robot = self.robot
        if robot is None:
            raise SettingsError("<settings>: a rigid-body model needs the robot's kinematics: pass robot=...; "
                                "fix: robot='puma560', 'planar2', a robot description dict or a Robot")
        if not (isinstance(robot, (str, Robot)) or (isinstance(robot, dict) and isinstance(robot.get("name"), str))):
            raise SettingsError(f"<settings>: robot is a {type(robot).__name__}, not a name or a "
                                f"description; {_ROBOT_FIX}")
        for name in ("armature", "viscous", "coulomb", "coulomb_offset", "offset", "stick_slip"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise SettingsError(f"<settings>: {name} must be True or False, got {getattr(self, name)!r}")
        if self.weighting not in ("ols", "wls"):
            raise SettingsError(f"<settings>: weighting must be 'ols' or 'wls', got {self.weighting!r}; "
                                "fix: 'wls' weights each joint by 1/σ² of an OLS fit")
        disc.check_discretisation(self.discretisation)
        self._check_filter()
        check_coulomb_column(self.coulomb_column), check_acceleration_choice(self.acceleration)
        check_effort_delay(self.effort_delay), check_velocity_choice(self.velocity)
        speed = self.min_speed
        check_real(speed, f"<settings>: min_speed must be a number >= 0 (rad/s), got {speed!r}", low=0)
        if self.rcond is not None and not (finite_positive(self.rcond) and self.rcond < 1):
            raise SettingsError(f"<settings>: rcond must be None or a number in (0, 1), got {self.rcond!r}")
        chunk = self.chunk_size
        check_int(chunk, f"<settings>: chunk_size must be an integer 1..1e7, got {chunk!r}", low=1, high=10**7)
        check_settings(self)

    def _consistent_on(self, robot: Robot) -> bool:
        """Whether the fit is the consistent one (None: for a URDF robot)."""
        return isinstance(robot, URDFRobot) if self.consistent is None else bool(self.consistent)

    def _make_robot(self, error: type[Exception], source: str, folder: Path | None = None) -> Robot:
        """The robot of the settings; a URDF named by a model file only inside ``folder``."""
        if isinstance(self.robot, Robot):
            return self.robot
        desc = {"name": self.robot} if isinstance(self.robot, str) else dict(self.robot)
        if desc["name"] == "urdf" and folder is not None:
            desc, reason = urdf_named_inside(desc, folder, named_by="the model file names", owner="model file")
            if desc is None:
                raise error(f"{source}: {reason}; fix: keep the URDF, unchanged, beside the model file")
            self.robot = dict(desc)  # the file found, by its absolute path: saved again, it is named anew
        try:
            return robots.get(desc.pop("name"), **desc)
        except _REBUILD_ERRORS as exc:
            raise error(f"{source}: cannot build the robot {str(self.robot)[:80]} "
                        f"({' '.join(str(exc).split())[:160]}); {_ROBOT_FIX}") from None

    # -- the signals of one episode --------------------------------------------------------------
    def _raw(self) -> bool:
        """No filter: the signals are formed chunk by chunk from the samples (as they always were)."""
        return self.filter.kind == "none"

    def _chunk(self, qe: np.ndarray, te: np.ndarray, Tp: float) -> tuple[np.ndarray, ...]:
        return chunk_signals(qe, te, Tp, self.discretisation, self.coulomb_column)  # unfiltered, qe/te's samples

    def _episode(self, episode: Dataset, Tp: float) -> tuple[np.ndarray, ...]:
        """The signals and columns of one episode (:func:`episode_columns`), (N−2, n) each."""
        if self._raw() and episode.qd is None:
            return self._chunk(episode.q, episode.tau, Tp)
        return episode_columns(episode, Tp, self.discretisation, self.coulomb_column, self.filter, self.acceleration_)

    # -- fitting -------------------------------------------------------------------------------
    def fit(self, dataset: Dataset | list[Dataset]) -> "RigidBody":
        """Identify π_b from ``dataset`` (q (N, n) rad, τ (N, n) N·m) by least squares.

        Parameters
        ----------
        dataset : Dataset or list of Dataset
            One record, a Dataset joining several episodes, or a list of them (same n and
            Tp): each episode's signals are its own (see the module).

        Returns
        -------
        self

        Raises
        ------
        SettingsError, DataError
            No robot or unusable settings (a filter cut-off at or above the data's Nyquist
            frequency); data of another n than the robot's or another Tp than the first
            episode's, or exciting nothing.
        """
        from ..identification.regressor import pinocchio_model  # deferred: scipy.optimize (through robodyn.identification.regressor)

        episodes = as_episodes(dataset)
        self._validate_params()
        robot = self._make_robot(SettingsError, "<settings>")
        Tp, n = episodes[0].Tp, robot.n
        check_episodes(episodes, robot)
        self.velocity_, self.velocity_check_, episodes = choose_velocity(self, episodes)
        self.filter.resolve(Tp, min(e.N for e in episodes))  # a cut-off above Nyquist: SettingsError now
        started = time.perf_counter()
        self.acceleration_, self.acceleration_scores_ = (choose_acceleration(self, episodes) if self.acceleration == "auto"
                                                         else (self.acceleration, {}))
        model = pinocchio_model(robot)
        base = self._structural_base(model)
        cols, r = list(base.independent), base.rank
        use_consistent = self._consistent_on(robot)
        if self.prior_weight is not None and not use_consistent:
            raise SettingsError(f"<settings>: prior_weight is the consistent solve's, off for {robot.name} (not a "
                                "URDF); fix: drop prior_weight (--prior-weight) or pass consistent=True (--consistent)")
        hold = use_consistent and self.prior_weight is None  # the last part of each episode chooses ρ
        lags, choice = candidate_lags(self.effort_delay, Tp, n)  # more than one: a τ column per candidate lag
        items, held = chunk_items(self, episodes, Tp, hold, lags)
        fitted, given = np.isin(np.arange(n), effort_joints(episodes, n)), given_scale(self.effort_scale, n)
        Rj, counts, parts, choice, ls = factor_and_solve(self, model, items, held, Tp, cols, fitted, given, lags, choice)
        pi, cov, rank, null, rss, s = ls["pi"], ls["cov"], ls["rank"], ls["null"], ls["rss"], ls["singular"]
        if rank < r and not use_consistent:  # (with the consistent solve the prior sets them)
            warnings.warn(f"the data excite only {rank} of the {r} base parameters of {robot.name}; the others "
                          "have infinite standard deviations; fix: use a richer excitation ('robodyn excite')",
                          RankDeficientWarning, stacklevel=2)
        std = np.sqrt(np.maximum(np.diag(cov), 0.0))
        std[null > NULL_FRACTION] = np.inf
        K = base_map(base)
        self.robot_, self.base_, self.base_columns_, self.n_base_ = robot, base, tuple(cols), r
        self.base_parameters_, self.base_std_, self.rank_ = pi, std, rank
        self.base_names_ = base.describe(self._columns(robot))
        self.full_parameters_ = np.linalg.lstsq(K, pi, rcond=None)[0]
        self.condition_number_ = float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
        self.n_, self.Tp_, self.n_samples_ = n, Tp, sum(e.N for e in episodes)
        self.fitted_joints_, self.consistent_, self.urdf_effort_gain_ = np.flatnonzero(fitted), None, None
        self.effort_gain_ = 1.0 / given  # identified by the consistent solve where it runs
        self._set_weights()
        if use_consistent:
            phi, self.consistent_ = consistent_parameters(self, model, base, parts, ls["weights"])
            self.full_parameters_, self.base_parameters_ = phi, K @ phi
            rss = joint_rss(scaled_columns(Rj, self.effort_gain_ * given), self.base_parameters_)
            self._set_weights()
        self.effort_scale_, self.residual_rms_ = 1.0 / self.effort_gain_, np.sqrt(rss / np.maximum(counts, 1))
        self.joint_sigma_, self.rows_used_ = np.sqrt(ls["sigma2"]), counts
        self.n_episodes_ = len(episodes)
        self.effort_delay_ = lags[choice] * Tp
        self.training_data_meta_ = dict(episodes[0].meta)
        self.fit_time_ = time.perf_counter() - started
        return self

    # -- the identified model on data ----------------------------------------------------------
    def _per_episode(self, dataset: Dataset, one, newton: bool = True) -> np.ndarray:
        """``one(episode, Tp)`` per episode (rows k = 1 … N_e−2), stacked; ``newton``: efforts ÷ gain, advanced by the delay."""
        self._check_fitted()
        self.check_compatible(dataset)
        dataset = scaled_efforts(dataset, 1.0 / self.effort_gain_) if newton else dataset
        dataset = without_velocity(dataset) if self.velocity_ == "positions" else dataset
        episodes, Tp = as_episodes(dataset), dataset.Tp
        lags = np.rint(self.effort_delay_ / self.Tp_).astype(int) if newton else np.zeros(0, dtype=int)
        if len(episodes) == 1:
            return one(advanced_dataset(dataset, lags), Tp)
        return np.concatenate([one(advanced_dataset(episode, lags), Tp) for episode in episodes])

    def predict(self, dataset: Dataset) -> np.ndarray:
        """One-step predictions ``q(k+1) = Tp² γ + 2q(k) − q(k−1)`` (measured q), k = 1 … N−2
        of each episode, (Σ N_e−2, n) rad; γ of the identified model from the (filtered)
        signals, by :func:`.stick_slip.stick_slip_gamma` with ``stick_slip``, else
        :func:`robodyn.signals.discretisation.predict_gamma` where the Coulomb column is sign(q̇)
        of the unfiltered velocity, else :func:`.rigid_body_signals.predict_gamma_columns`."""
        return self._per_episode(dataset, self._predict_episode)

    def _predict_episode(self, episode: Dataset, Tp: float) -> np.ndarray:
        q, step, d = episode.q, int(self.chunk_size), self.discretisation
        if not self.stick_slip and self._raw() and self.coulomb_column == "sign" and episode.qd is None:
            tau_in = disc.torque_input(episode.tau, d)
            gamma = np.empty_like(tau_in)
            for a in range(0, len(tau_in), step):
                sl = slice(a, a + step)
                gamma[sl] = disc.predict_gamma(self.inertia, self.bias, q[1:-1][sl], q[:-2][sl], tau_in[sl], Tp, d)
        else:
            q_k, qd, gamma_measured, tau_in = self._episode(episode, Tp)[:4]
            backward = qd if d == "paper" else qd - 0.5 * Tp * gamma_measured  # the (filtered) (q(k) − q(k−1))/Tp
            q_k = np.ascontiguousarray(q_k)
            gamma = (stick_slip_gamma(self, q_k, backward, (q[1:-1] - q[:-2]) / Tp, tau_in, Tp) if self.stick_slip
                     else predict_gamma_columns(self, q_k, backward, tau_in, Tp))
        return Tp**2 * gamma + 2.0 * q[1:-1] - q[:-2]

    def predict_torque(self, dataset: Dataset) -> np.ndarray:
        """τ̂(k) = Y(q(k), q̇(k), γ(k)) π, the torque input the model says moved the measured q,
        k = 1 … N−2 of each episode, on the model's (filtered) signals: (Σ N_e−2, n) in the log's
        effort units, g_j × N·m (``effort_gain_``; compare with :meth:`torque_input`), delayed by
        ``effort_delay_`` as the log records it (the first samples of an episode hold its first value)."""
        lags = np.rint(self.effort_delay_ / self.Tp_).astype(int)

        def one(episode: Dataset, Tp: float) -> np.ndarray:
            qk, qd, gamma, _, coulomb, offset = self._episode(episode, Tp)
            return delayed(self._torque(np.ascontiguousarray(qk), qd, gamma, coulomb, offset) * self.effort_gain_, lags)

        return self._per_episode(dataset, one, newton=False)

    def torque_input(self, dataset: Dataset) -> np.ndarray:
        """The measured torque input of the discrete model (filtered, with a filter), k = 1 … N−2
        of each episode, (Σ N_e−2, n) in the log's effort units (as recorded)."""
        def one(episode: Dataset, Tp: float) -> np.ndarray:
            if self._raw():
                return disc.torque_input(episode.tau, self.discretisation)
            return filtered_signals(episode, self.filter, self.discretisation)[3]

        return self._per_episode(dataset, one, newton=False)

    predict_target = predict_torque
    true_target = torque_input

    # -- files ------------------------------------------------------------------------------------
    def to_state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        from .rigid_body_files import to_state  # deferred: scipy.optimize (through robodyn.models.rigid_body_files)

        return to_state(self)

    @classmethod
    def from_state(cls, params, arrays, state, *, n, Tp, source):
        from .rigid_body_files import from_state  # deferred: scipy.optimize (through robodyn.models.rigid_body_files)

        return from_state(cls, params, arrays, state, n=n, Tp=Tp, source=source)

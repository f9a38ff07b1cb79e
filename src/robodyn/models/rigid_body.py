"""The rigid-body model identified by linear least squares: the reference the field trusts.

Units: q in rad, q̇ in rad/s, γ and q̈ in rad/s², τ in N·m, Tp in s, M in kg·m²; base
parameters in the units of their regressor columns (kg, kg·m, kg·m², N·m·s/rad, N·m).

``τ = Y(q, q̇, q̈) π = M q̈ + C q̇ + G + viscous·q̇ + coulomb·sign(q̇) [+ offset·|sign(q̇)|]``
(:mod:`robodyn.identification.regressor`), of which only the base combinations
``π_b = π_ind + β π_dep`` act on τ. ``fit`` solves ``Y_b(q(k), q̇(k), γ(k)) π_b ≈ τ_in(k)``,
k = 1 … N−2 of each episode, by least squares on the signals of
:mod:`robodyn.signals.discretisation`, or of :mod:`robodyn.signals.filtering` with ``filter=``.

Episodes (a list, or a Dataset joining several): signals and filter stay within each, no
chunk straddles a seam; ``predict*`` and ``torque_input`` are per episode, stacked.
Friction on sampled data: ``coulomb_column="window"`` (:mod:`robodyn.signals.friction`);
what it, a filter and WLS buy on a PUMA log with friction: ``docs/noise.md``, section 3.

The base columns are the robot's *structural* base (pivoted QR at seeded random states),
not the data's: fits on different data then have parameters that mean the same thing, and
what the data fail to excite is *reported* (``rank_ < n_base_``, a
:class:`RankDeficientWarning`, infinite ``base_std_``; those directions get the
minimum-norm solution in column-scaled coordinates) instead of silently dropped.

Memory is bounded: ``chunk_size`` samples of the regressor at a time, each chunk reduced per
joint to the (r+1)-square R factor of ``[Y_b,j  τ_j]`` and merged by QR. These give the
solution, each joint's residual ``‖R_j [π; −1]‖`` exactly (no normal equations), the
condition number and the covariance: ``σ² (YᵀY)⁻¹`` for OLS, ``(Σ_j Y_jᵀY_j / σ_j²)⁻¹`` for
the usual two-step WLS (σ_j² from the OLS residuals of joint j). Both assume uncorrelated
residuals: with ``"zoh"``, white torque noise is averaged over two samples and the
deviations come out low by up to √2.

The continuous interface is exact for a model linear in its parameters: column j of M(q)
is ``Y(q, 0, e_j) π − Y(q, 0, 0) π``, and ``bias(q, q̇) = Y(q, q̇, 0) π`` includes friction
(``τ = M q̈ + bias``).
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np
from pinocchio import computeJointTorqueRegressor as regress

from .. import defaults, robots
from ..checks import check_int, check_real, finite_positive
from ..data import Dataset
from ..errors import DataError, RobodynError, SettingsError
from ..io.named_files import urdf_named_inside
from ..parallel import parallel_map, single_threaded_blas
from ..progress import progress_bar
from ..robots.base import Robot
from ..robots.urdf import URDFRobot
from ..signals import discretisation as disc
from ..signals.filtering import NO_FILTER, FilterSettings, check_acceleration, filtered_signals
from ..signals.friction import check_coulomb_column, coulomb_law
from .base import TP_RTOL, IdentifiedModel
from .episodes import as_episodes
from .filter_param import FilterParam
from .qr_solve import joint_rss, merge_factors, solve_factors
from .rigid_body_consistent import (DRIVE_KINDS, base_map, check_settings, consistent_parameters, effort_joints,
                                    given_scale, scaled_columns, scaled_efforts)
from .rigid_body_signals import chunk_signals, episode_columns, predict_gamma_columns

__all__ = ["RigidBody", "RankDeficientWarning"]

#: Seed of the random states that find the structural base (it must not depend on the data).
STRUCTURAL_SEED = 0xB45E
#: Their box: |q| ≤ π rad, |q̇| ≤ 2 rad/s, |q̈| ≤ 10 rad/s².
STRUCTURAL_BOX = (np.pi, 2.0, 10.0)
#: The part of each episode, at its end, that chooses the consistent solve's prior weight.
VALIDATION_FRACTION = 0.2
#: A base parameter whose unit vector lies this much in the data's null space is unexcited.
NULL_FRACTION = 1e-8
_ROBOT_FIX = "fix: pass robot='puma560', 'planar2', a robot description dict or a Robot"
_REBUILD_ERRORS = (RobodynError, TypeError, ValueError, KeyError, OSError, MemoryError, RecursionError)


class RankDeficientWarning(RuntimeWarning):
    """The data do not excite every base parameter of the robot's structure."""


class RigidBody(FilterParam, IdentifiedModel):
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
    acceleration : {"position", "velocity"}
        γ(k) from the (filtered) q (default), or from the measured velocity where the data
        have one (:func:`robodyn.signals.filtering.filtered_signals`).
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
    """

    kind = "RigidBody"
    tuple_params = ("effort_scale",)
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
                 acceleration: str = "position"):
        self._robot_instance = robot if isinstance(robot, Robot) else None
        self.robot = robot.describe() if isinstance(robot, Robot) else robot
        self.armature, self.viscous, self.coulomb, self.coulomb_offset = armature, viscous, coulomb, coulomb_offset
        self.weighting, self.discretisation, self.min_speed = weighting, discretisation, min_speed
        self.filter, self.coulomb_column = filter, coulomb_column
        self.rcond, self.chunk_size, self.progress, self.n_jobs = rcond, chunk_size, progress, n_jobs
        self.consistent, self.prior_weight = consistent, prior_weight
        self.offset, self.effort_gain, self.acceleration = offset, effort_gain, acceleration
        self.effort_scale = tuple(effort_scale) if isinstance(effort_scale, (list, np.ndarray)) else effort_scale

    # -- settings and the regressor ------------------------------------------------------------
    def _validate_params(self) -> None:
        robot = self.robot
        if robot is None:
            raise SettingsError("<settings>: a rigid-body model needs the robot's kinematics: pass robot=...; "
                                "fix: robot='puma560', 'planar2', a robot description dict or a Robot")
        if not (isinstance(robot, str) or (isinstance(robot, dict) and isinstance(robot.get("name"), str))):
            raise SettingsError(f"<settings>: robot is a {type(robot).__name__}, not a name or a "
                                f"description; {_ROBOT_FIX}")
        for name in ("armature", "viscous", "coulomb", "coulomb_offset", "offset"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise SettingsError(f"<settings>: {name} must be True or False, got {getattr(self, name)!r}")
        if self.weighting not in ("ols", "wls"):
            raise SettingsError(f"<settings>: weighting must be 'ols' or 'wls', got {self.weighting!r}; "
                                "fix: 'wls' weights each joint by 1/σ² of an OLS fit")
        disc.check_discretisation(self.discretisation)
        self._check_filter()
        check_coulomb_column(self.coulomb_column), check_acceleration(self.acceleration)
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
        if self._robot_instance is not None:
            return self._robot_instance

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

    def _columns(self, robot: Robot) -> list[str]:
        """Names of the regressor's p columns (see :func:`~robodyn.identification.parameter_names`)."""
        from ..identification.regressor import parameter_names, pinocchio_model  # deferred: scipy.optimize (through robodyn.identification.regressor)

        names = parameter_names(robot, armature=bool(self.armature), viscous=bool(self.viscous),
                                coulomb=bool(self.coulomb))
        joints = list(pinocchio_model(robot).names)[1:]
        return (names + [f"{j}.coulomb_offset" for j in (joints if self.coulomb_offset else [])]
                + [f"{j}.offset" for j in (joints if self.offset else [])])

    def _regress(self, model, data, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                 coulomb: np.ndarray | None = None, offset: np.ndarray | None = None) -> np.ndarray:
        """The regressor (N, n, p) at (N, n) states: Pinocchio's, plus the offset columns;
        ``coulomb``, ``offset`` (N, n) replace sign(q̇), |sign(q̇)| where given."""
        from ..identification.regressor import regressor_batch  # deferred: scipy.optimize (through robodyn.identification.regressor)

        flags = (bool(self.armature), bool(self.viscous), bool(self.coulomb))
        Y = regressor_batch(model, data, q, qd, qdd, flags, coulomb=coulomb)
        diag, parts = np.arange(q.shape[1]), [Y]
        for on, values in ((self.coulomb_offset, np.abs(np.sign(qd)) if offset is None else offset),
                           (self.offset, np.ones_like(qd))):
            if on:
                extra = np.zeros(Y.shape[:2] + (q.shape[1],))
                extra[:, diag, diag] = values
                parts.append(extra)
        return np.concatenate(parts, axis=2) if len(parts) > 1 else Y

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
        return episode_columns(episode, Tp, self.discretisation, self.coulomb_column, self.filter, self.acceleration)

    def _structural_base(self, model):
        """The base columns from seeded random states (see the module docstring)."""
        from ..identification.regressor import base_parameters  # deferred: scipy.optimize (through robodyn.identification.regressor)

        n = model.nv
        p = 10 * (model.njoints - 1) + n * (self.armature + self.viscous + self.coulomb + self.coulomb_offset
                                                 + self.offset)
        rng = np.random.default_rng(STRUCTURAL_SEED)
        q, qd, qdd = (rng.uniform(-b, b, (max(200, 10 * p // n), n)) for b in STRUCTURAL_BOX)
        return base_parameters(self._regress(model, model.createData(), q, qd, qdd))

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
        Tp, n, step = episodes[0].Tp, robot.n, int(self.chunk_size)
        for i, episode in enumerate(episodes):
            label = "the data" if len(episodes) == 1 else f"episode {i} of the data"
            if episode.n != n:
                raise DataError(f"<data>: {label} have {episode.n} joints but the robot {robot.name} has "
                                f"{n}; fix: pass data of this robot, or its robot=")
            if abs(episode.Tp - Tp) > TP_RTOL * Tp:
                raise DataError(f"<data>: {label} have Tp = {episode.Tp:g} s but episode 0 has {Tp:g} s; "
                                "fix: resample the episodes to one Tp")
        self.filter.resolve(Tp, min(e.N for e in episodes))  # a cut-off above Nyquist: SettingsError now
        started = time.perf_counter()
        model = pinocchio_model(robot)
        base = self._structural_base(model)
        cols, r = list(base.independent), base.rank
        use_consistent = self._consistent_on(robot)
        if self.prior_weight is not None and not use_consistent:
            raise SettingsError(f"<settings>: prior_weight is the consistent solve's, off for {robot.name} (not a "
                                "URDF); fix: drop prior_weight (--prior-weight) or pass consistent=True (--consistent)")
        hold = use_consistent and self.prior_weight is None  # the last part of each episode chooses ρ
        items: list[tuple[np.ndarray, ...]] = []  # chunks of one episode each: none straddles a seam
        held: list[bool] = []
        for episode in episodes:
            rows = episode.N - 2
            cut = rows - int(round(VALIDATION_FRACTION * rows)) if hold else rows
            signals = None if self._raw() and episode.qd is None else self._episode(episode, Tp)  # filter, measured q̇
            for lo, hi in ((0, cut), (cut, rows)):
                for a in range(lo, hi, step):
                    b = min(a + step, hi)
                    if signals is None:  # the samples k−1 … k+1 of each chunk; the signals are formed in it
                        items.append((episode.q[a:b + 2], episode.tau[a:b + 2]))
                    else:
                        items.append(tuple(x[a:b] for x in signals))
                    held.append(lo > 0)
        fitted, given = np.isin(np.arange(n), effort_joints(episodes, n)), given_scale(self.effort_scale, n)

        def factor(item: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
            qk, qd, gamma, tau_in, coulomb, offset = self._chunk(*item, Tp) if len(item) == 2 else item
            Y = self._regress(model, model.createData(), np.ascontiguousarray(qk), qd, gamma, coulomb, offset)
            used = (np.abs(qd) >= self.min_speed) & fitted  # (c, n): the rows each joint's equations keep
            A = np.zeros((n, max(len(qk), r + 1), r + 1))
            for j in range(n):
                A[j, :len(qk), :r] = Y[:, j, cols]
                A[j, :len(qk), r] = tau_in[:, j]
                A[j, :len(qk)][~used[:, j]] = 0.0
            del Y  # before the QR copies A: the peak is two chunk-sized arrays, not three
            return np.linalg.qr(A, mode="r"), used.sum(axis=0)

        quiet = None if self.progress is None else not self.progress
        with single_threaded_blas(), progress_bar(total=len(items), desc=self.kind, unit="chunk",
                                                  leave=False, disable=quiet) as bar:
            factors = parallel_map(factor, items, n_jobs=self.n_jobs, poll=lambda k: bar.update(k - bar.n))
            train = merge_factors([f for f, h in zip(factors, held) if not h])
            held_out = merge_factors([f for f, h in zip(factors, held) if h])
            for part in (train, held_out) if isinstance(self.effort_scale, tuple) else ():
                if part is not None:  # τ = s_j · effort: the R factor's last column scales
                    part[0][:, :, r] *= given[:, None]
            Rj, counts = merge_factors([x for x in (train, held_out) if x is not None])
            parts = {"all": Rj, "train": None if held_out is None else train[0],
                     "held_out": None if held_out is None else held_out[0]}
            total = int(counts.sum())
            pi, cov, rank, null, R = solve_factors(Rj, fitted.astype(float), self.rcond, total)
            if rank == 0:
                raise DataError("<data>: the data excite none of the robot's base parameters (no motion, "
                                "no torque); fix: record a moving trajectory")
            rss = joint_rss(Rj, pi)
            floor = (np.finfo(float).eps * np.linalg.norm(Rj[:, :, r], axis=1)) ** 2 + 1e-300
            sigma2 = np.maximum(rss / np.maximum(counts - rank / max(fitted.sum(), 1), 1.0), floor)
            weights = fitted / sigma2 if self.weighting == "wls" else fitted.astype(float)
            if self.weighting == "wls":
                pi, cov, rank, null, R = solve_factors(Rj, weights, self.rcond, total)
                rss = joint_rss(Rj, pi)
            else:
                cov = cov * (rss.sum() / max(total - rank, 1))
            s = np.linalg.svd(R, compute_uv=False)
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
            phi, self.consistent_ = consistent_parameters(self, model, base, parts, weights)
            self.full_parameters_, self.base_parameters_ = phi, K @ phi
            rss = joint_rss(scaled_columns(Rj, self.effort_gain_ * given), self.base_parameters_)
            self._set_weights()
        self.effort_scale_, self.residual_rms_ = 1.0 / self.effort_gain_, np.sqrt(rss / np.maximum(counts, 1))
        self.joint_sigma_, self.rows_used_ = np.sqrt(sigma2), counts
        self.n_episodes_ = len(episodes)
        self.training_data_meta_ = dict(episodes[0].meta)
        self.fit_time_ = time.perf_counter() - started
        return self

    def _set_weights(self) -> None:
        """The identified π_b laid out for evaluation: rigid-body weights (10 per body) and
        per-joint drive coefficients (armature, viscous, Coulomb, offset; those switched on)."""
        from ..identification.regressor import pinocchio_model  # deferred: scipy.optimize (through robodyn.identification.regressor)

        self._model = pinocchio_model(self.robot_)
        self._data = self._model.createData()
        w = np.zeros(self.base_.p)  # π_b scattered over the p columns
        w[list(self.base_columns_)] = self.base_parameters_
        rigid, n = 10 * (self._model.njoints - 1), self.n_
        names = [k for k in DRIVE_KINDS if getattr(self, k)]
        self._w_rigid = w[:rigid]
        self._w_drive = {k: w[rigid + i * n: rigid + (i + 1) * n] for i, k in enumerate(names)}

    # -- the identified model ------------------------------------------------------------------
    def _torque(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, coulomb: np.ndarray | None = None,
                offset: np.ndarray | None = None) -> np.ndarray:
        """``Y(q, q̇, q̈) π`` for (N, n) states, without building Y: (N, n) N·m; ``coulomb``,
        ``offset`` replace the Coulomb law's signals at q̇ (:func:`~robodyn.signals.friction.coulomb_law`) where given."""
        model, data, w = self._model, self._data, self._w_rigid
        out = np.empty(q.shape)
        for k in range(len(q)):
            out[k] = regress(model, data, q[k], qd[k], qdd[k]) @ w
        law, law_offset = coulomb_law(qd, self.coulomb_column)
        signals = {"armature": qdd, "viscous": qd, "coulomb": law if coulomb is None else coulomb,
                   "coulomb_offset": law_offset if offset is None else offset, "offset": 1.0}
        for name, coefficient in self._w_drive.items():
            out += coefficient * signals[name]
        return out

    def inertia(self, q: Any) -> np.ndarray:
        """Identified M(q), (N, n, n) for q (N, n) or (n, n) for q (n,), kg·m² (armature included)."""
        states, single = self._as_states(q)
        N, n = states.shape
        model, data, w, zero, unit = self._model, self._data, self._w_rigid, np.zeros(n), np.eye(n)
        M = np.empty((N, n, n))
        for k in range(N):
            g = regress(model, data, states[k], zero, zero) @ w
            for j in range(n):  # column j: Y(q, 0, e_j) π − Y(q, 0, 0) π
                M[k, :, j] = regress(model, data, states[k], zero, unit[j]) @ w - g
        if "armature" in self._w_drive:
            M[:, np.arange(n), np.arange(n)] += self._w_drive["armature"]
        M = 0.5 * (M + M.transpose(0, 2, 1))
        return M[0] if single else M

    def bias(self, q: Any, qd: Any) -> np.ndarray:
        """``Y(q, q̇, 0) π``: Coriolis, centrifugal, gravity and friction torque, N·m, for q, q̇
        (n,) or (N, n) in rad, rad/s; ``τ = M(q) q̈ + bias(q, q̇)``."""
        states, single = self._as_states(q)
        velocities, _ = self._as_states(qd, "qd")
        if velocities.shape != states.shape:
            raise SettingsError(f"<array>: q and qd must have one shape, got {np.shape(q)} and {np.shape(qd)}")
        H = self._torque(states, velocities, np.zeros_like(states))
        return H[0] if single else H

    def friction(self, qd: Any) -> np.ndarray:
        """The identified friction, the part of :meth:`bias` it adds, N·m, with a robot's sign
        (:mod:`robodyn.dynamics`; it opposes the motion): viscous·q̇ + coulomb·c(q̇)
        [+ offset·|c(q̇)|], c = sign, or tanh(q̇/v_s) for ``coulomb_column="smooth"``; zero
        without friction columns. Controllers feed it forward at the reference velocity."""
        velocities, single = self._as_states(qd, "qd")
        law, law_offset = coulomb_law(velocities, self.coulomb_column)
        signals = {"viscous": velocities, "coulomb": law, "coulomb_offset": law_offset}
        out = np.zeros_like(velocities)
        for name, coefficient in self._w_drive.items():
            if name in signals:
                out += coefficient * signals[name]
        return out[0] if single else out

    def condition_number(self, q: Any) -> np.ndarray:
        """2-norm condition number of the identified M at each q, (N,)."""
        states, _ = self._as_states(q)
        return np.linalg.cond(self.inertia(states))

    def _checked(self, dataset: Dataset, newton: bool = True) -> Dataset:
        self._check_fitted()
        self.check_compatible(dataset)
        return scaled_efforts(dataset, 1.0 / self.effort_gain_) if newton else dataset

    def _per_episode(self, dataset: Dataset, one, newton: bool = True) -> np.ndarray:
        """``one(episode, Tp)`` (rows k = 1 … N_e−2) per episode, stacked; efforts ÷ ``effort_gain_`` if ``newton``."""
        dataset = self._checked(dataset, newton)
        episodes, Tp = as_episodes(dataset), dataset.Tp
        if len(episodes) == 1:
            return one(dataset, Tp)
        return np.concatenate([one(episode, Tp) for episode in episodes])

    def predict(self, dataset: Dataset) -> np.ndarray:
        """One-step predictions ``q(k+1) = Tp² γ + 2q(k) − q(k−1)`` (measured q), k = 1 … N−2
        of each episode, (Σ N_e−2, n) rad; γ of the identified model from the (filtered)
        signals, by :func:`robodyn.signals.discretisation.predict_gamma` where the Coulomb column is
        sign(q̇) of the unfiltered velocity, else by
        :func:`~robodyn.models.rigid_body_signals.predict_gamma_columns`."""
        return self._per_episode(dataset, self._predict_episode)

    def _predict_episode(self, episode: Dataset, Tp: float) -> np.ndarray:
        q, step, d = episode.q, int(self.chunk_size), self.discretisation
        if self._raw() and self.coulomb_column == "sign" and episode.qd is None:
            tau_in = disc.torque_input(episode.tau, d)
            gamma = np.empty_like(tau_in)
            for a in range(0, len(tau_in), step):
                sl = slice(a, a + step)
                gamma[sl] = disc.predict_gamma(self.inertia, self.bias, q[1:-1][sl], q[:-2][sl], tau_in[sl], Tp, d)
        else:
            q_k, qd, gamma_measured, tau_in = self._episode(episode, Tp)[:4]
            backward = qd if d == "paper" else qd - 0.5 * Tp * gamma_measured  # the (filtered) (q(k) − q(k−1))/Tp
            gamma = predict_gamma_columns(self, np.ascontiguousarray(q_k), backward, tau_in, Tp)
        return Tp**2 * gamma + 2.0 * q[1:-1] - q[:-2]

    def predict_torque(self, dataset: Dataset) -> np.ndarray:
        """τ̂(k) = Y(q(k), q̇(k), γ(k)) π, the torque input the model says moved the measured q,
        k = 1 … N−2 of each episode, on the model's (filtered) signals: (Σ N_e−2, n) in the log's
        effort units, g_j × N·m (``effort_gain_``; compare with :meth:`torque_input`)."""
        def one(episode: Dataset, Tp: float) -> np.ndarray:
            qk, qd, gamma, _, coulomb, offset = self._episode(episode, Tp)
            return self._torque(np.ascontiguousarray(qk), qd, gamma, coulomb, offset) * self.effort_gain_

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

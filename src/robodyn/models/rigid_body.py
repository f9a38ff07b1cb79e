"""The rigid-body model identified by linear least squares: the reference the field trusts.

Units: q in rad, q̇ in rad/s, γ and q̈ in rad/s², τ in N·m, Tp in s, M in kg·m²; base
parameters in the units of their regressor columns (kg, kg·m, kg·m², N·m·s/rad, N·m).

``τ = Y(q, q̇, q̈) π = M q̈ + C q̇ + G + viscous·q̇ + coulomb·sign(q̇) [+ offset·|sign(q̇)|]``
(:mod:`robodyn.identification.regressor`), of which only the base combinations
``π_b = π_ind + β π_dep`` act on τ. ``fit`` solves ``Y_b(q(k), q̇(k), γ(k)) π_b ≈ τ_in(k)``,
k = 1 … N−2 of each episode, by least squares on the signals of
:mod:`robodyn.discretisation`, or of :mod:`robodyn.filtering` with ``filter=``.

Episodes (a list, or a Dataset joining several): signals and filter stay within each, no
chunk straddles a seam; ``predict*`` and ``torque_input`` are per episode, stacked.
Friction on sampled data: ``coulomb_column="window"`` (:mod:`robodyn.identification.friction`);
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

from .. import discretisation as disc
from ..data import Dataset
from ..errors import DataError, ModelFileError, RobodynError, SettingsError
from ..filtering import NO_FILTER, FilterSettings, filtered_signals
from ..robots.base import Robot
from .base import TP_RTOL, IdentifiedModel, finite_positive
from .episodes import as_episodes
from .filter_param import FilterParam
from .qr_solve import joint_rss, solve_factors
from .rigid_body_signals import chunk_signals, episode_columns, predict_gamma_columns

__all__ = ["RigidBody", "RankDeficientWarning"]

#: Seed of the random states that find the structural base (it must not depend on the data).
STRUCTURAL_SEED = 0xB45E
#: Their box: |q| ≤ π rad, |q̇| ≤ 2 rad/s, |q̈| ≤ 10 rad/s².
STRUCTURAL_BOX = (np.pi, 2.0, 10.0)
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
    coulomb_offset : bool
        Add ``|sign(q̇_j)|`` (N·m) for Coulomb torques that differ with the direction:
        ``c₊ = coulomb + offset``, ``c₋ = −coulomb + offset`` (the PUMA 560's). Default off.
    weighting : {"ols", "wls"}
        Ordinary LS, or two-step weighted LS with per-joint weights 1/σ_j² of an OLS fit.
    discretisation : {"paper", "zoh"}
        Torque input and velocity of the discrete model (:mod:`robodyn.discretisation`).
    filter : FilterSettings
        Filter of q and τ before the differences (:mod:`robodyn.filtering`), in the fit and
        in the model's own predictions; default none (the raw signals, exactly). With a
        filter the Coulomb and offset columns pass through it too.
    coulomb_column : {"sign", "window"}
        The Coulomb column: sign(q̇(k)) (default), or its mean over the window of γ(k)
        (:mod:`robodyn.identification.friction`).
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
    """

    kind = "RigidBody"
    target_name = "tau"  # evaluate() reads target_*, predict_target, true_target
    target_unit = "N·m"

    def __init__(self, *, robot: str | dict | Robot | None = None, armature: bool = True,
                 viscous: bool = True, coulomb: bool = True, coulomb_offset: bool = False,
                 weighting: str = "ols", discretisation: str = "paper",
                 filter: FilterSettings = NO_FILTER, coulomb_column: str = "sign",
                 min_speed: float = 0.0, rcond: float | None = None, chunk_size: int = 20000,
                 progress: bool | None = None, n_jobs: int | None = None):
        self._robot_instance = robot if isinstance(robot, Robot) else None
        self.robot = robot.describe() if isinstance(robot, Robot) else robot
        self.armature, self.viscous, self.coulomb, self.coulomb_offset = armature, viscous, coulomb, coulomb_offset
        self.weighting, self.discretisation, self.min_speed = weighting, discretisation, min_speed
        self.filter, self.coulomb_column = filter, coulomb_column
        self.rcond, self.chunk_size, self.progress, self.n_jobs = rcond, chunk_size, progress, n_jobs

    # -- settings and the regressor ------------------------------------------------------------
    def _validate_params(self) -> None:
        robot = self.robot
        if robot is None:
            raise SettingsError("<settings>: a rigid-body model needs the robot's kinematics: pass robot=...; "
                                "fix: robot='puma560', 'planar2', a robot description dict or a Robot")
        if not (isinstance(robot, str) or (isinstance(robot, dict) and isinstance(robot.get("name"), str))):
            raise SettingsError(f"<settings>: robot is a {type(robot).__name__}, not a name or a "
                                f"description; {_ROBOT_FIX}")
        for name in ("armature", "viscous", "coulomb", "coulomb_offset"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise SettingsError(f"<settings>: {name} must be True or False, got {getattr(self, name)!r}")
        if self.weighting not in ("ols", "wls"):
            raise SettingsError(f"<settings>: weighting must be 'ols' or 'wls', got {self.weighting!r}; "
                                "fix: 'wls' weights each joint by 1/σ² of an OLS fit")
        disc.check_discretisation(self.discretisation)
        from ..identification.friction import check_coulomb_column

        self._check_filter()
        check_coulomb_column(self.coulomb_column)
        speed = self.min_speed
        if isinstance(speed, bool) or not isinstance(speed, (int, float)) or not 0 <= speed < np.inf:
            raise SettingsError(f"<settings>: min_speed must be a number >= 0 (rad/s), got {speed!r}")
        if self.rcond is not None and not (finite_positive(self.rcond) and self.rcond < 1):
            raise SettingsError(f"<settings>: rcond must be None or a number in (0, 1), got {self.rcond!r}")
        chunk = self.chunk_size
        if not isinstance(chunk, (int, np.integer)) or isinstance(chunk, bool) or not 1 <= chunk <= 10**7:
            raise SettingsError(f"<settings>: chunk_size must be an integer 1..1e7, got {chunk!r}")

    def _make_robot(self, error: type[Exception], source: str, folder: Path | None = None) -> Robot:
        """The robot of the settings; a URDF named by a model file only inside ``folder``."""
        if self._robot_instance is not None:
            return self._robot_instance
        from .. import robots

        desc = {"name": self.robot} if isinstance(self.robot, str) else dict(self.robot)
        if desc["name"] == "urdf" and folder is not None:
            from ..evaluation import _urdf_inside  # the oracle's rule for files named by files

            desc, reason = _urdf_inside(desc, folder)
            if desc is None:
                reason = reason.replace("the data name", "the model file names").replace("data file", "model file")
                raise error(f"{source}: {reason}; fix: keep the URDF, unchanged, beside the model file")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return robots.get(desc.pop("name"), **desc)
        except _REBUILD_ERRORS as exc:
            raise error(f"{source}: cannot build the robot {str(self.robot)[:80]} "
                        f"({' '.join(str(exc).split())[:160]}); {_ROBOT_FIX}") from None

    def _columns(self, robot: Robot) -> list[str]:
        """Names of the regressor's p columns (see :func:`~robodyn.identification.parameter_names`)."""
        from ..identification.regressor import parameter_names, pinocchio_model

        names = parameter_names(robot, armature=bool(self.armature), viscous=bool(self.viscous),
                                coulomb=bool(self.coulomb))
        joints = list(pinocchio_model(robot).names)[1:] if self.coulomb_offset else []
        return names + [f"{j}.coulomb_offset" for j in joints]

    def _regress(self, model, data, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray,
                 coulomb: np.ndarray | None = None, offset: np.ndarray | None = None) -> np.ndarray:
        """The regressor (N, n, p) at (N, n) states: Pinocchio's, plus the offset columns;
        ``coulomb``, ``offset`` (N, n) replace sign(q̇), |sign(q̇)| where given."""
        from ..identification.regressor import regressor_batch

        flags = (bool(self.armature), bool(self.viscous), bool(self.coulomb))
        Y = regressor_batch(model, data, q, qd, qdd, flags, coulomb=coulomb)
        if not self.coulomb_offset:
            return Y
        diag = np.arange(q.shape[1])
        extra = np.zeros(Y.shape[:2] + (q.shape[1],))
        extra[:, diag, diag] = np.abs(np.sign(qd)) if offset is None else offset
        return np.concatenate([Y, extra], axis=2)

    # -- the signals of one episode --------------------------------------------------------------
    def _raw(self) -> bool:
        """No filter: the signals are formed chunk by chunk from the samples (as they always were)."""
        return self.filter.kind == "none"

    def _chunk(self, qe: np.ndarray, te: np.ndarray, Tp: float) -> tuple[np.ndarray, ...]:
        """Unfiltered signals and columns of the samples in ``qe``, ``te`` (:func:`chunk_signals`)."""
        return chunk_signals(qe, te, Tp, self.discretisation, self.coulomb_column)

    def _episode(self, episode: Dataset, Tp: float) -> tuple[np.ndarray, ...]:
        """The signals and columns of one episode (:func:`episode_columns`), (N−2, n) each."""
        if self._raw():
            return self._chunk(episode.q, episode.tau, Tp)
        return episode_columns(episode, Tp, self.discretisation, self.coulomb_column, self.filter)

    def _structural_base(self, model):
        """The base columns from seeded random states (see the module docstring)."""
        from ..identification.regressor import base_parameters

        n = model.nv
        p = 10 * (model.njoints - 1) + n * (self.armature + self.viscous + self.coulomb + self.coulomb_offset)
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
        from ..identification.regressor import pinocchio_model
        from ..parallel import parallel_map, single_threaded_blas
        from ..progress import progress_bar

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
        items: list[tuple[np.ndarray, ...]] = []  # chunks of one episode each: none straddles a seam
        for episode in episodes:
            rows = episode.N - 2
            if self._raw():  # the samples k−1 … k+1 of each chunk; the signals are formed in it
                items += [(episode.q[a:min(a + step, rows) + 2], episode.tau[a:min(a + step, rows) + 2])
                          for a in range(0, rows, step)]
            else:  # the filter runs over the whole episode first
                signals = self._episode(episode, Tp)
                items += [tuple(x[a:a + step] for x in signals) for a in range(0, rows, step)]

        def factor(item: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
            qk, qd, gamma, tau_in, coulomb, offset = self._chunk(*item, Tp) if len(item) == 2 else item
            Y = self._regress(model, model.createData(), np.ascontiguousarray(qk), qd, gamma, coulomb, offset)
            used = np.abs(qd) >= self.min_speed  # (c, n): the rows each joint's equations keep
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
            Rj, counts = factors[0]
            for Rc, used in factors[1:]:  # merged in order: the same sums for any n_jobs
                Rj, counts = np.linalg.qr(np.concatenate([Rj, Rc], axis=1), mode="r"), counts + used
            total = int(counts.sum())
            pi, cov, rank, null, R = solve_factors(Rj, np.ones(n), self.rcond, total)
            if rank == 0:
                raise DataError("<data>: the data excite none of the robot's base parameters (no motion, "
                                "no torque); fix: record a moving trajectory")
            rss = joint_rss(Rj, pi)
            floor = (np.finfo(float).eps * np.linalg.norm(Rj[:, :, r], axis=1)) ** 2 + 1e-300
            sigma2 = np.maximum(rss / np.maximum(counts - rank / n, 1.0), floor)
            if self.weighting == "wls":
                pi, cov, rank, null, R = solve_factors(Rj, 1.0 / sigma2, self.rcond, total)
                rss = joint_rss(Rj, pi)
            else:
                cov = cov * (rss.sum() / max(total - rank, 1))
            s = np.linalg.svd(R, compute_uv=False)
        if rank < r:
            warnings.warn(f"the data excite only {rank} of the {r} base parameters of {robot.name}; the "
                          "others have infinite standard deviations; fix: use a richer excitation "
                          "('robodyn excite')", RankDeficientWarning, stacklevel=2)
        std = np.sqrt(np.maximum(np.diag(cov), 0.0))
        std[null > NULL_FRACTION] = np.inf
        K = np.zeros((r, base.p))  # project(π) = K π
        K[:, cols], K[:, list(base.dependent)] = np.eye(r), base.beta
        self.robot_, self.base_, self.base_columns_, self.n_base_ = robot, base, tuple(cols), r
        self.base_parameters_, self.base_std_, self.rank_ = pi, std, rank
        self.base_names_ = base.describe(self._columns(robot))
        self.full_parameters_ = np.linalg.lstsq(K, pi, rcond=None)[0]
        self.condition_number_ = float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
        self.residual_rms_ = np.sqrt(rss / np.maximum(counts, 1))
        self.joint_sigma_, self.rows_used_ = np.sqrt(sigma2), counts
        self.n_, self.Tp_, self.n_samples_ = n, Tp, sum(e.N for e in episodes)
        self.n_episodes_ = len(episodes)
        self.training_data_meta_ = dict(episodes[0].meta)
        self._set_weights()
        self.fit_time_ = time.perf_counter() - started
        return self

    def _set_weights(self) -> None:
        """The identified π_b laid out for evaluation: rigid-body weights (10 per body) and
        per-joint drive coefficients (armature, viscous, Coulomb, offset; those switched on)."""
        from ..identification.regressor import pinocchio_model

        self._model = pinocchio_model(self.robot_)
        self._data = self._model.createData()
        w = np.zeros(self.base_.p)  # π_b scattered over the p columns
        w[list(self.base_columns_)] = self.base_parameters_
        rigid, n = 10 * (self._model.njoints - 1), self.n_
        names = [k for k in ("armature", "viscous", "coulomb", "coulomb_offset") if getattr(self, k)]
        self._w_rigid = w[:rigid]
        self._w_drive = {k: w[rigid + i * n: rigid + (i + 1) * n] for i, k in enumerate(names)}

    # -- the identified model ------------------------------------------------------------------
    def _torque(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, coulomb: np.ndarray | None = None,
                offset: np.ndarray | None = None) -> np.ndarray:
        """``Y(q, q̇, q̈) π`` for (N, n) states, without building Y: (N, n) N·m; ``coulomb``,
        ``offset`` replace sign(q̇), |sign(q̇)| where given."""
        from pinocchio import computeJointTorqueRegressor as regress

        model, data, w = self._model, self._data, self._w_rigid
        out = np.empty(q.shape)
        for k in range(len(q)):
            out[k] = regress(model, data, q[k], qd[k], qdd[k]) @ w
        signals = {"armature": qdd, "viscous": qd,
                   "coulomb": np.sign(qd) if coulomb is None else coulomb,
                   "coulomb_offset": np.abs(np.sign(qd)) if offset is None else offset}
        for name, coefficient in self._w_drive.items():
            out += coefficient * signals[name]
        return out

    def inertia(self, q: Any) -> np.ndarray:
        """Identified M(q), (N, n, n) for q (N, n) or (n, n) for q (n,), kg·m² (armature included)."""
        from pinocchio import computeJointTorqueRegressor as regress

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

    #: ``bias`` holds the friction too (a robot's does not): see :meth:`friction`
    bias_includes_friction = True

    def friction(self, qd: Any) -> np.ndarray:
        """The identified friction torque on the joints, N·m, as a robot's ``friction`` (it
        opposes the motion): −(viscous·q̇ + coulomb·sign(q̇) [+ offset·|sign(q̇)|]); zero
        without friction columns. Controllers feed it forward at the reference velocity."""
        velocities, single = self._as_states(qd, "qd")
        signals = {"viscous": velocities, "coulomb": np.sign(velocities),
                   "coulomb_offset": np.abs(np.sign(velocities))}
        out = np.zeros_like(velocities)
        for name, coefficient in self._w_drive.items():
            if name in signals:
                out -= coefficient * signals[name]
        return out[0] if single else out

    def condition_number(self, q: Any) -> np.ndarray:
        """2-norm condition number of the identified M at each q, (N,)."""
        states, _ = self._as_states(q)
        return np.linalg.cond(self.inertia(states))

    def _checked(self, dataset: Dataset) -> Dataset:
        self._check_fitted()
        self.check_compatible(dataset)
        return dataset

    def _per_episode(self, dataset: Dataset, one) -> np.ndarray:
        """``one(episode, Tp)`` (rows k = 1 … N_e−2) for each episode of ``dataset``, stacked."""
        dataset = self._checked(dataset)
        episodes, Tp = as_episodes(dataset), dataset.Tp
        if len(episodes) == 1:
            return one(dataset, Tp)
        return np.concatenate([one(episode, Tp) for episode in episodes])

    def predict(self, dataset: Dataset) -> np.ndarray:
        """One-step predictions ``q(k+1) = Tp² γ + 2q(k) − q(k−1)`` (measured q), k = 1 … N−2
        of each episode, (Σ N_e−2, n) rad; γ of the identified model from the (filtered)
        signals, by :func:`robodyn.discretisation.predict_gamma` where the Coulomb column is
        sign(q̇) of the unfiltered velocity, else by
        :func:`~robodyn.models.rigid_body_signals.predict_gamma_columns`."""
        return self._per_episode(dataset, self._predict_episode)

    def _predict_episode(self, episode: Dataset, Tp: float) -> np.ndarray:
        q, step, d = episode.q, int(self.chunk_size), self.discretisation
        if self._raw() and self.coulomb_column == "sign":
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
        k = 1 … N−2 of each episode, on the model's (filtered) signals: (Σ N_e−2, n) N·m
        (compare with :meth:`torque_input`)."""
        def one(episode: Dataset, Tp: float) -> np.ndarray:
            qk, qd, gamma, _, coulomb, offset = self._episode(episode, Tp)
            return self._torque(np.ascontiguousarray(qk), qd, gamma, coulomb, offset)

        return self._per_episode(dataset, one)

    def torque_input(self, dataset: Dataset) -> np.ndarray:
        """The measured torque input of the discrete model (filtered, with a filter), k = 1 … N−2
        of each episode, (Σ N_e−2, n) N·m."""
        def one(episode: Dataset, Tp: float) -> np.ndarray:
            if self._raw():
                return disc.torque_input(episode.tau, self.discretisation)
            return filtered_signals(episode, self.filter, self.discretisation)[3]

        return self._per_episode(dataset, one)

    predict_target = predict_torque
    true_target = torque_input

    # -- files ------------------------------------------------------------------------------------
    def to_state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        finite = np.isfinite(self.base_std_)
        arrays = {"base_parameters": self.base_parameters_, "full_parameters": self.full_parameters_,
                  "base_std": np.where(finite, self.base_std_, 0.0), "base_beta": self.base_.beta,
                  "joint_sigma": self.joint_sigma_}
        state = {"base": {"independent": list(self.base_columns_), "tol": self.base_.tol,
                          "names": list(self.base_names_), "unexcited": np.flatnonzero(~finite).tolist()},
                 "robot": self.robot_.describe(), "rank": self.rank_, "condition_number": self.condition_number_,
                 "training": {"residual_rms": self.residual_rms_.tolist(), "rows_used": self.rows_used_.tolist(),
                              "n_samples": self.n_samples_, "episodes": self.n_episodes_, "fit_time_s": self.fit_time_,
                              "training_data": self.training_data_meta_}}
        return arrays, state

    @classmethod
    def from_state(cls, params, arrays, state, *, n, Tp, source):
        from ..identification.regressor import BaseParameters
        from ..io.meta import get

        def fail(problem: str) -> ModelFileError:
            return ModelFileError(f"{source}: {problem}; fix: the file is damaged, retrain the model")

        model = cls(**cls.decode_filter(params, source))
        try:
            model._validate_params()
        except SettingsError as exc:
            raise fail(f"its settings are not valid ({' '.join(str(exc).split())[:160]})") from None
        robot = model._make_robot(ModelFileError, source, Path(source).resolve().parent)
        if robot.n != n:
            raise fail(f"its robot has {robot.n} joints but the file says n = {n}")
        names = model._columns(robot)
        p, opts = len(names), dict(source=source, error=ModelFileError, root="state")
        cols = get(state, "base.independent", "int-list", required=True, minimum=0, maximum=p - 1,
                   increasing=True, **opts)
        r = len(cols)
        shapes = {"base_parameters": (r,), "base_std": (r,), "base_beta": (r, p - r), "full_parameters": (p,),
                  "joint_sigma": (n,)}
        for name, shape in shapes.items():
            a = arrays.get(name)
            if a is None or np.shape(a) != shape or r == 0:
                raise fail(f"array {name!r} has shape {None if a is None else np.shape(a)}, expected {shape}")
            if not np.all(np.isfinite(a)) or (name.endswith(("std", "sigma")) and np.any(a < 0)):
                raise fail(f"array {name!r} holds NaN, Inf or negative deviations")
        a = {name: np.asarray(arrays[name], dtype=float) for name in shapes}
        unexcited = get(state, "base.unexcited", "int-list", default=[], minimum=0, maximum=r - 1, **opts)
        base = BaseParameters(independent=tuple(cols), dependent=tuple(sorted(set(range(p)) - set(cols))),
                              beta=a["base_beta"], rank=r, p=p, r_diag=np.empty(0),
                              tol=get(state, "base.tol", float, default=0.0, minimum=0, **opts))
        labels = get(state, "base.names", list, default=[], **opts)
        training = get(state, "training", dict, default={}, **opts)
        residual = get(state, "training.residual_rms", "number-list", length=n, minimum=0,
                       default=[np.nan] * n, **opts)
        used = get(state, "training.rows_used", "int-list", length=n, minimum=0, default=[0] * n, **opts)
        model.robot_, model.base_, model.base_columns_, model.n_base_ = robot, base, tuple(cols), r
        model.base_parameters_, model.full_parameters_ = a["base_parameters"], a["full_parameters"]
        model.base_std_ = np.where(np.isin(np.arange(r), unexcited), np.inf, a["base_std"])
        model.base_names_ = [str(s)[:400] for s in labels] if len(labels) == r else base.describe(names)
        model.rank_ = get(state, "rank", int, default=r, minimum=0, maximum=r, **opts)
        model.condition_number_ = get(state, "condition_number", float, default=float("inf"), **opts)
        model.residual_rms_, model.rows_used_ = np.asarray(residual, dtype=float), np.asarray(used)
        model.joint_sigma_, model.n_, model.Tp_ = a["joint_sigma"], n, Tp
        model.n_samples_ = get(training, "n_samples", int, default=0, minimum=0, **opts)
        model.n_episodes_ = get(training, "episodes", int, default=1, minimum=1, **opts)
        fit_time, data_meta = training.get("fit_time_s"), training.get("training_data")
        model.fit_time_ = float(fit_time) if finite_positive(fit_time) else float("nan")
        model.training_data_meta_ = data_meta if isinstance(data_meta, dict) else {}
        model._set_weights()
        return model

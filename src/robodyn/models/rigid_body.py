"""The rigid-body model identified by linear least squares: the reference the field trusts.

Units: q in rad, q̇ in rad/s, γ and q̈ in rad/s², τ in N·m, Tp in s, M in kg·m²; base
parameters in the units of their regressor columns (kg, kg·m, kg·m², N·m·s/rad, N·m).

The model is linear in its parameters (:mod:`robodyn.identification.regressor`)::

    τ = Y(q, q̇, q̈) π = M(q) q̈ + C(q, q̇) q̇ + G(q) + viscous·q̇ + coulomb·sign(q̇) [+ offset·|sign(q̇)|]

and only the base combinations ``π_b = π_ind + β π_dep`` act on τ. ``fit`` takes the
discrete signals of :mod:`robodyn.discretisation` for k = 1 … N−2 (q(k), q̇(k), γ(k), and
τ(k) for ``"paper"`` or (τ(k−1) + τ(k))/2 for ``"zoh"``) and solves
``Y_b(q(k), q̇(k), γ(k)) π_b ≈ τ_in(k)`` by least squares.

Base columns come from the robot's *structural* base (pivoted QR of the regressor at seeded
random states), not from the data: fits of one robot on different data then have
parameters that mean the same thing, a model file's columns do not depend on the
trajectory, and what the data fail to excite is *reported* (``rank_ < n_base_``, a
:class:`RankDeficientWarning`, infinite ``base_std_``) instead of silently dropped. The
unexcited directions get the minimum-norm solution in column-scaled coordinates.

Memory is bounded: the regressor is built ``chunk_size`` samples at a time, and each chunk
is reduced per joint to the R factor of ``[Y_b,j  τ_j]`` ((r+1) square), merged by QR. The
R factors give the solution, each joint's residual ``‖R_j [π; −1]‖`` exactly (no normal
equations, no cancellation), the condition number and the covariance: ``σ² (YᵀY)⁻¹`` for
OLS, and for the usual two-step WLS (rows of joint j weighted by 1/σ_j², σ_j² from the OLS
residuals) ``(Σ_j Y_jᵀY_j / σ_j²)⁻¹``. They assume uncorrelated residuals; with ``"zoh"``
white torque noise becomes correlated over two samples and the deviations come out low by
up to √2.

The continuous interface is exact for a model linear in its parameters: column j of M(q)
is ``Y(q, 0, e_j) π − Y(q, 0, 0) π`` and ``bias(q, q̇) = Y(q, q̇, 0) π`` (friction included:
``τ = M q̈ + bias``).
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
from ..robots.base import Robot
from .base import IdentifiedModel, check_dataset, finite_positive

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


def _chunk_signals(qe: np.ndarray, te: np.ndarray, Tp: float, d: str):
    """q(k), q̇(k), γ(k), τ_in(k) for the samples inside ``qe``, ``te`` (rows k−1 … k+1)."""
    gamma = (qe[2:] - 2.0 * qe[1:-1] + qe[:-2]) / Tp**2  # as Dataset.gamma
    return qe[1:-1], disc.velocity(qe, Tp, d), gamma, disc.torque_input(te, d)


def _solve(Rj: np.ndarray, weights: np.ndarray, rcond: float | None, rows: int):
    """Weighted LS from per-joint R factors (n, r+1, r+1): π (r,), (YᵀWY)⁺ (r, r), the rank,
    each parameter's share in the data's null space (r,), and R (r, r) of W^½ Y."""
    n, r1, _ = Rj.shape
    r = r1 - 1
    S = np.linalg.qr((Rj * np.sqrt(weights)[:, None, None]).reshape(n * r1, r1), mode="r")
    R, z = S[:r, :r], S[:r, r]
    scale = np.linalg.norm(R, axis=0)
    scale[scale == 0] = 1.0  # a column the data never excite: singular value 0
    U, s, Vt = np.linalg.svd(R / scale)
    tol = (max(rows, r) * np.finfo(float).eps if rcond is None else rcond) * s[0]
    k = int(np.sum(s > tol)) if s[0] > 0 else 0
    V = Vt[:k].T
    pi = (V @ ((U[:, :k].T @ z) / s[:k])) / scale
    cov = (V / s[:k] ** 2) @ V.T / np.outer(scale, scale)
    return pi, cov, k, 1.0 - np.sum(V**2, axis=1), R


def _joint_rss(Rj: np.ndarray, pi: np.ndarray) -> np.ndarray:
    """‖Y_j π − τ_j‖² per joint (n,), exactly, from the R factors of [Y_j τ_j]."""
    return np.sum((Rj @ np.append(pi, -1.0)) ** 2, axis=1)


class RigidBody(IdentifiedModel):
    """Rigid-body model ``τ = Y(q, q̇, q̈) π`` identified by least squares on base parameters.

    Parameters
    ----------
    robot : str, dict or Robot
        The kinematics: ``"puma560"``, ``"planar2"``, a description as ``Robot.describe()``
        gives, or a Robot (stored as its ``describe()``). Only its kinematic structure and
        gravity are used, never its inertial parameters.
    armature, viscous, coulomb : bool
        Regressor columns per joint: ``q̈_j`` (armature, kg·m²), ``q̇_j`` (N·m·s/rad),
        ``sign(q̇_j)`` (symmetric Coulomb, N·m). Default all on.
    coulomb_offset : bool
        Add ``|sign(q̇_j)|`` per joint (N·m): Coulomb torques that differ with the direction,
        ``c₊ = coulomb + offset``, ``c₋ = −coulomb + offset`` (the PUMA 560's). Default off.
    weighting : {"ols", "wls"}
        Ordinary LS, or two-step weighted LS with per-joint weights 1/σ_j² of an OLS fit.
    discretisation : {"paper", "zoh"}
        Torque input and velocity of the discrete model (:mod:`robodyn.discretisation`).
    min_speed : float
        rad/s. Samples where joint j moves slower (|q̇_j| of the discretisation) are left out
        of joint j's equations: there sign(q̇) is unreliable (reversals within a sample,
        sticking). Default 0 (use every sample).
    rcond : float, optional
        Relative threshold on the singular values of the column-scaled base regressor on
        the data below which a direction counts as not excited. Default ``max(rows, r)·eps``.
    chunk_size : int
        Samples per regressor chunk (a chunk holds about ``chunk_size·n·p·8`` bytes).
    progress : bool, optional
        Progress bar over chunks; default only on a terminal.
    n_jobs : int, optional
        Worker processes for the chunks (None: one). The result does not depend on it.

    Attributes
    ----------
    base_parameters_, base_std_ : ndarray (r,)
        π_b and its standard deviations (inf where the data do not excite it).
    base_columns_, base_names_ : tuple of int, list of str
        The base columns of the regressor, and each base parameter as a readable sum.
    base_ : BaseParameters
        The structural base (``base_.project(pi)`` maps a full π to base parameters).
    full_parameters_ : ndarray (p,)
        The minimum-norm π with ``base_.project(π) = π_b``.
    rank_, n_base_ : int
        Base parameters the data excite, and the structure's count r.
    condition_number_ : float
        Of the (weighted) base regressor on the training data, SI units, unscaled.
    residual_rms_, joint_sigma_ : ndarray (n,)
        RMS torque residual of the fit and the OLS σ_j behind the weights, N·m.
    rows_used_ : ndarray (n,)
        Samples each joint's equations kept (see ``min_speed``).
    """

    kind = "RigidBody"
    target_name = "tau"  # evaluate() reads target_*, predict_target, true_target
    target_unit = "N·m"

    def __init__(self, *, robot: str | dict | Robot | None = None, armature: bool = True,
                 viscous: bool = True, coulomb: bool = True, coulomb_offset: bool = False,
                 weighting: str = "ols", discretisation: str = "paper", min_speed: float = 0.0,
                 rcond: float | None = None, chunk_size: int = 20000, progress: bool | None = None,
                 n_jobs: int | None = None):
        self._robot_instance = robot if isinstance(robot, Robot) else None
        self.robot = robot.describe() if isinstance(robot, Robot) else robot
        self.armature, self.viscous, self.coulomb = armature, viscous, coulomb
        self.coulomb_offset = coulomb_offset
        self.weighting = weighting
        self.discretisation = discretisation
        self.min_speed = min_speed
        self.rcond = rcond
        self.chunk_size = chunk_size
        self.progress = progress
        self.n_jobs = n_jobs

    # -- settings and the regressor ------------------------------------------------------------
    def _validate_params(self) -> None:
        robot = self.robot
        if robot is None:
            raise SettingsError("<settings>: a rigid-body model needs the robot's kinematics: pass "
                                "robot=...; " + _ROBOT_FIX)
        if not (isinstance(robot, str) or (isinstance(robot, dict) and isinstance(robot.get("name"), str))):
            raise SettingsError(f"<settings>: robot is a {type(robot).__name__}, not a name or a "
                                f"description with a 'name'; {_ROBOT_FIX}")
        for name in ("armature", "viscous", "coulomb", "coulomb_offset"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise SettingsError(f"<settings>: {name} must be True or False, got {getattr(self, name)!r}")
        if self.weighting not in ("ols", "wls"):
            raise SettingsError(f"<settings>: weighting must be 'ols' or 'wls', got {self.weighting!r}; "
                                "fix: 'wls' weights each joint by 1/σ² of an OLS fit")
        disc.check_discretisation(self.discretisation)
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

    def _regress(self, model, data, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """The regressor (N, n, p) at (N, n) states: Pinocchio's, plus the offset columns."""
        from ..identification.regressor import regressor_batch

        Y = regressor_batch(model, data, q, qd, qdd, (bool(self.armature), bool(self.viscous), bool(self.coulomb)))
        if not self.coulomb_offset:
            return Y
        diag = np.arange(q.shape[1])
        extra = np.zeros(Y.shape[:2] + (q.shape[1],))
        extra[:, diag, diag] = np.abs(np.sign(qd))
        return np.concatenate([Y, extra], axis=2)

    def _structural_base(self, model):
        """The base columns from seeded random states (see the module docstring)."""
        from ..identification.regressor import base_parameters

        n = model.nv
        p = 10 * (model.njoints - 1) + n * (self.armature + self.viscous + self.coulomb + self.coulomb_offset)
        rng = np.random.default_rng(STRUCTURAL_SEED)
        q, qd, qdd = (rng.uniform(-b, b, (max(200, 10 * p // n), n)) for b in STRUCTURAL_BOX)
        return base_parameters(self._regress(model, model.createData(), q, qd, qdd))

    # -- fitting -------------------------------------------------------------------------------
    def fit(self, dataset: Dataset) -> "RigidBody":
        """Identify the base parameters from ``dataset`` (q (N, n) rad, τ (N, n) N·m) by LS.

        Returns
        -------
        self

        Raises
        ------
        SettingsError
            No robot, or settings that cannot be used.
        DataError
            The data's n differs from the robot's, or the data excite nothing.
        """
        from ..identification.regressor import pinocchio_model
        from ..parallel import parallel_map, single_threaded_blas
        from ..progress import progress_bar

        dataset = check_dataset(dataset)
        self._validate_params()
        robot = self._make_robot(SettingsError, "<settings>")
        if robot.n != dataset.n:
            raise DataError(f"<data>: the data have {dataset.n} joints but the robot {robot.name} has "
                            f"{robot.n}; fix: pass data of this robot, or its robot=")
        started = time.perf_counter()
        d, Tp, n, step = self.discretisation, dataset.Tp, dataset.n, int(self.chunk_size)
        model = pinocchio_model(robot)
        base = self._structural_base(model)
        cols, r, rows = list(base.independent), base.rank, dataset.N - 2
        items = [(dataset.q[a:min(a + step, rows) + 2], dataset.tau[a:min(a + step, rows) + 2])
                 for a in range(0, rows, step)]

        def factor(item: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
            qk, qd, gamma, tau_in = _chunk_signals(*item, Tp, d)
            Y = self._regress(model, model.createData(), qk, qd, gamma)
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
            pi, cov, rank, null, R = _solve(Rj, np.ones(n), self.rcond, total)
            if rank == 0:
                raise DataError("<data>: the data excite none of the robot's base parameters (no motion, "
                                "no torque); fix: record a moving trajectory")
            rss = _joint_rss(Rj, pi)
            floor = (np.finfo(float).eps * np.linalg.norm(Rj[:, :, r], axis=1)) ** 2 + 1e-300
            sigma2 = np.maximum(rss / np.maximum(counts - rank / n, 1.0), floor)
            if self.weighting == "wls":
                pi, cov, rank, null, R = _solve(Rj, 1.0 / sigma2, self.rcond, total)
                rss = _joint_rss(Rj, pi)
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
        self.n_, self.Tp_, self.n_samples_ = n, Tp, dataset.N
        self.training_data_meta_ = dict(dataset.meta)
        self._set_weights()
        self.fit_time_ = time.perf_counter() - started
        return self

    def _set_weights(self) -> None:
        from ..identification.regressor import pinocchio_model

        self._model = pinocchio_model(self.robot_)
        self._data = self._model.createData()
        self._w = np.zeros(self.base_.p)  # π_b scattered over the p columns
        self._w[list(self.base_columns_)] = self.base_parameters_

    # -- the identified model ------------------------------------------------------------------
    def _torque(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """``Y(q, q̇, q̈) π`` for (N, n) states, ``chunk_size`` states at a time: (N, n) N·m."""
        out = np.empty_like(q)
        for a in range(0, len(q), int(self.chunk_size)):
            sl = slice(a, a + int(self.chunk_size))
            out[sl] = self._regress(self._model, self._data, q[sl], qd[sl], qdd[sl]) @ self._w
        return out

    def inertia(self, q: Any) -> np.ndarray:
        """Identified M(q), (N, n, n) for q (N, n) or (n, n) for q (n,), kg·m² (armature included)."""
        states, single = self._as_states(q)
        N, n = states.shape
        M = np.empty((N, n, n))
        step = max(1, int(self.chunk_size) // (n + 1))
        qdd = np.tile(np.vstack([np.zeros(n), np.eye(n)]), (min(step, N), 1))
        for a in range(0, N, step):
            qs = np.repeat(states[a:a + step], n + 1, axis=0)
            T = self._torque(qs, np.zeros_like(qs), qdd[:len(qs)]).reshape(-1, n + 1, n)
            Mc = (T[:, 1:, :] - T[:, :1, :]).transpose(0, 2, 1)  # [k, i, j]: τ_i of q̈ = e_j
            M[a:a + step] = 0.5 * (Mc + Mc.transpose(0, 2, 1))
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

    def condition_number(self, q: Any) -> np.ndarray:
        """2-norm condition number of the identified M at each q, (N,)."""
        states, _ = self._as_states(q)
        return np.linalg.cond(self.inertia(states))

    def _checked(self, dataset: Dataset) -> Dataset:
        self._check_fitted()
        self.check_compatible(dataset)
        return dataset

    def predict(self, dataset: Dataset) -> np.ndarray:
        """One-step predictions ``q(k+1) = Tp² γ + 2q(k) − q(k−1)``, k = 1 … N−2, (N−2, n) rad;
        γ by :func:`robodyn.discretisation.predict_gamma` on the identified M and bias."""
        dataset = self._checked(dataset)
        q, Tp, tau_in = dataset.q, dataset.Tp, disc.torque_input(dataset.tau, self.discretisation)
        gamma = np.empty_like(tau_in)
        for a in range(0, len(tau_in), int(self.chunk_size)):
            sl = slice(a, a + int(self.chunk_size))
            gamma[sl] = disc.predict_gamma(self.inertia, self.bias, q[1:-1][sl], q[:-2][sl], tau_in[sl],
                                           Tp, self.discretisation)
        return Tp**2 * gamma + 2.0 * q[1:-1] - q[:-2]

    def predict_torque(self, dataset: Dataset) -> np.ndarray:
        """τ̂(k) = Y(q(k), q̇(k), γ(k)) π, the torque input the model says moved the measured q,
        k = 1 … N−2: (N−2, n) N·m (compare with :meth:`torque_input`)."""
        dataset = self._checked(dataset)
        qk, qd, gamma, _ = _chunk_signals(dataset.q, dataset.tau, dataset.Tp, self.discretisation)
        return self._torque(np.ascontiguousarray(qk), qd, gamma)

    def torque_input(self, dataset: Dataset) -> np.ndarray:
        """The measured torque input of the discrete model, (N−2, n) N·m."""
        return disc.torque_input(self._checked(dataset).tau, self.discretisation)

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
                              "n_samples": self.n_samples_, "fit_time_s": self.fit_time_,
                              "training_data": self.training_data_meta_}}
        return arrays, state

    @classmethod
    def from_state(cls, params, arrays, state, *, n, Tp, source):
        from ..identification.regressor import BaseParameters
        from ..io.meta import get

        def fail(problem: str) -> ModelFileError:
            return ModelFileError(f"{source}: {problem}; fix: the file is damaged, retrain the model")

        model = cls(**params)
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
        if not cols:
            raise fail("state.base.independent is empty")
        r = len(cols)

        def array(name: str, shape: tuple[int, ...]) -> np.ndarray:
            a = arrays.get(name)
            if a is None or np.shape(a) != shape:
                raise fail(f"array {name!r} has shape {None if a is None else np.shape(a)}, expected {shape}")
            if not np.all(np.isfinite(a)):
                raise fail(f"array {name!r} holds NaN or Inf")
            return np.asarray(a, dtype=float)

        std = array("base_std", (r,))
        if np.any(std < 0):
            raise fail("array 'base_std' holds negative standard deviations")
        unexcited = get(state, "base.unexcited", "int-list", default=[], minimum=0, maximum=r - 1, **opts)
        base = BaseParameters(independent=tuple(cols), dependent=tuple(sorted(set(range(p)) - set(cols))),
                              beta=array("base_beta", (r, p - r)), rank=r, p=p, r_diag=np.empty(0),
                              tol=get(state, "base.tol", float, default=0.0, minimum=0, **opts))
        labels = get(state, "base.names", list, default=[], **opts)
        training = get(state, "training", dict, default={}, **opts)
        residual = get(state, "training.residual_rms", "number-list", length=n, minimum=0, **opts)
        used = get(state, "training.rows_used", "int-list", length=n, minimum=0, **opts)
        model.robot_, model.base_, model.base_columns_, model.n_base_ = robot, base, tuple(cols), r
        model.base_parameters_ = array("base_parameters", (r,))
        model.base_std_ = np.where(np.isin(np.arange(r), unexcited), np.inf, std)
        model.base_names_ = ([str(s)[:400] for s in labels] if len(labels) == r else base.describe(names))
        model.full_parameters_ = array("full_parameters", (p,))
        model.joint_sigma_ = array("joint_sigma", (n,))
        model.rank_ = get(state, "rank", int, default=r, minimum=0, maximum=r, **opts)
        model.condition_number_ = get(state, "condition_number", float, default=float("inf"), **opts)
        model.residual_rms_ = np.asarray(residual if residual is not None else [np.nan] * n, dtype=float)
        model.rows_used_ = np.asarray(used if used is not None else [0] * n)
        model.n_, model.Tp_ = n, Tp
        samples, fit_time = training.get("n_samples"), training.get("fit_time_s")
        model.n_samples_ = samples if isinstance(samples, int) and not isinstance(samples, bool) else 0
        model.fit_time_ = float(fit_time) if finite_positive(fit_time) else float("nan")
        data_meta = training.get("training_data", {})
        model.training_data_meta_ = data_meta if isinstance(data_meta, dict) else {}
        model._set_weights()
        return model

"""The rigid-body model identified by linear least squares: the reference the field trusts.

Units: q in rad, q̇ in rad/s, γ and q̈ in rad/s², τ in N·m, Tp in s, M in kg·m²; base
parameters in the units of their regressor columns (kg, kg·m, kg·m², N·m·s/rad, N·m).

The model is linear in its parameters (:mod:`robodyn.identification.regressor`)::

    τ = Y(q, q̇, q̈) π = M(q) q̈ + C(q, q̇) q̇ + G(q) + viscous·q̇ + Coulomb·sign(q̇),

and only the base combinations ``π_b = π_ind + β π_dep`` act on τ. ``fit`` takes the
discrete signals of :mod:`robodyn.discretisation` for k = 1 … N−2 — q(k), q̇(k), γ(k) and
the torque input (τ(k) for ``"paper"``, (τ(k−1) + τ(k))/2 for ``"zoh"``) — and solves
``Y_b(q(k), q̇(k), γ(k)) π_b ≈ τ_in(k)`` in the least-squares sense.

Base columns. They come from the robot's *structural* base (QR with column pivoting of the
regressor at seeded random states), not from the data: fits of one robot on different
data then have parameters that mean the same thing and compare, a model file's columns do
not depend on the trajectory, and what the data fail to excite is *reported* — ``rank_`` below
``n_base_``, a :class:`RankDeficientWarning`, infinite ``base_std_`` — instead of silently
dropped from the model. The unexcited directions get the minimum-norm solution (in
column-scaled coordinates).

Memory. The regressor is built in chunks of ``chunk_size`` samples; each chunk is reduced
per joint to the R factor of ``[Y_b,j  τ_j]`` (r+1 square) and merged by QR, so a fit holds
one chunk's regressor and n small triangles, whatever N is. The R factors give the
solution, every joint's residual ``‖R_j [π; −1]‖`` exactly (no normal equations, no
cancellation), the condition number and the covariance. Weighted LS (``"wls"``) is the
usual two-step: per-joint residual variances σ_j² of an OLS fit weight the rows by 1/σ_j²,
and the covariance is then ``(Σ_j Y_jᵀ Y_j / σ_j²)⁻¹``; for OLS it is ``σ² (YᵀY)⁻¹``.

The continuous interface is exact for a linear-in-parameters model: column j of M(q) is
``Y(q, 0, e_j) π − Y(q, 0, 0) π`` and ``bias(q, q̇) = Y(q, q̇, 0) π`` (friction included,
so ``τ = M q̈ + bias``).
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
#: Box of those states: |q| ≤ π rad, |q̇| ≤ 2 rad/s, |q̈| ≤ 10 rad/s².
STRUCTURAL_BOX = (np.pi, 2.0, 10.0)
#: A base parameter whose unit vector lies this much in the data's null space is unexcited.
NULL_FRACTION = 1e-8
_ROBOT_FIX = "fix: pass robot='puma560', 'planar2', a robot description dict or a Robot"


class RankDeficientWarning(RuntimeWarning):
    """The data do not excite every base parameter of the robot's structure."""


def _json_errors() -> tuple[type[BaseException], ...]:
    return (RobodynError, TypeError, ValueError, KeyError, OSError, MemoryError, RecursionError)


def _structural_base(robot: Robot, flags: tuple[bool, bool, bool]):
    """The robot's base columns from seeded random states (see the module docstring)."""
    from ..identification.regressor import base_parameters, pinocchio_model, regressor_batch

    model, n = pinocchio_model(robot), robot.n
    p = 10 * (model.njoints - 1) + n * sum(flags)
    rng = np.random.default_rng(STRUCTURAL_SEED)
    count = max(200, 10 * p // n)
    q, qd, qdd = (rng.uniform(-b, b, (count, n)) for b in STRUCTURAL_BOX)
    return base_parameters(regressor_batch(model, model.createData(), q, qd, qdd, flags))


def _chunk_signals(qe: np.ndarray, te: np.ndarray, Tp: float, d: str):
    """q(k), q̇(k), γ(k), τ_in(k) of the samples inside ``qe``/``te`` (rows k−1 … k+1)."""
    gamma = (qe[2:] - 2.0 * qe[1:-1] + qe[:-2]) / Tp**2  # as Dataset.gamma
    return qe[1:-1], disc.velocity(qe, Tp, d), gamma, disc.torque_input(te, d)


def _solve(Rj: np.ndarray, weights: np.ndarray, rcond: float | None, rows: int):
    """Weighted LS from per-joint R factors (n, r+1, r+1): π (r,), (YᵀWY)⁺ (r, r), the
    rank, each parameter's share in the null space (r,) and the unscaled R (r, r)."""
    n, r1, _ = Rj.shape
    r = r1 - 1
    S = np.linalg.qr((Rj * np.sqrt(weights)[:, None, None]).reshape(n * r1, r1), mode="r")
    R, z = S[:r, :r], S[:r, r]
    scale = np.linalg.norm(R, axis=0)
    scale[scale == 0] = 1.0  # a column the data never excite: singular value 0, not excited
    U, s, Vt = np.linalg.svd(R / scale)
    tol = (max(rows, r) * np.finfo(float).eps if rcond is None else rcond) * s[0]
    k = int(np.sum(s > tol)) if s[0] > 0 else 0
    V = Vt[:k].T
    pi = (V @ ((U[:, :k].T @ z) / s[:k])) / scale
    cov = (V / s[:k] ** 2) @ V.T / np.outer(scale, scale)
    return pi, cov, k, 1.0 - np.sum(V**2, axis=1), R


def _joint_rss(Rj: np.ndarray, pi: np.ndarray) -> np.ndarray:
    """‖Y_j π − τ_j‖² per joint, exactly, from the R factors of [Y_j τ_j]."""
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
    weighting : {"ols", "wls"}
        Ordinary LS, or two-step weighted LS with per-joint weights 1/σ_j² from an OLS fit.
    discretisation : {"paper", "zoh"}
        Torque input and velocity of the discrete model (:mod:`robodyn.discretisation`).
    rcond : float, optional
        Relative threshold on the singular values of the column-scaled base regressor on
        the data below which a direction counts as not excited. Default ``max(rows, r)·eps``.
    chunk_size : int
        Samples per regressor chunk (memory: about ``chunk_size·n·p·8`` bytes per chunk).
    progress : bool, optional
        Progress bar over chunks; default only on a terminal.
    n_jobs : int, optional
        Worker processes for the chunks (None: one). The result does not depend on it.

    Attributes
    ----------
    base_parameters_, base_std_ : ndarray (r,)
        π_b and its standard deviations (inf where the data do not excite it).
    base_columns_, base_names_ : tuple of int, list of str
        Base columns of the regressor and each base parameter as a readable sum.
    full_parameters_ : ndarray (p,)
        The minimum-norm π with ``project(π) = π_b`` (a consistent full vector).
    rank_, n_base_ : int
        Base parameters the data excite, and the structure's count r.
    condition_number_ : float
        Of the base regressor on the training data (SI units, unscaled).
    residual_rms_, joint_sigma_ : ndarray (n,)
        RMS torque residual of the fit and the OLS σ_j of the weights, N·m.
    """

    kind = "RigidBody"
    target_name = "tau"
    target_unit = "N·m"

    def __init__(self, *, robot: str | dict | Robot | None = None, armature: bool = True,
                 viscous: bool = True, coulomb: bool = True, weighting: str = "ols",
                 discretisation: str = "paper", min_speed: float = 0.0, rcond: float | None = None,
                 chunk_size: int = 20000, progress: bool | None = None, n_jobs: int | None = None):
        self._robot_instance = robot if isinstance(robot, Robot) else None
        self.robot = robot.describe() if isinstance(robot, Robot) else robot
        self.armature = armature
        self.viscous = viscous
        self.coulomb = coulomb
        self.weighting = weighting
        self.discretisation = discretisation
        self.min_speed = min_speed
        self.rcond = rcond
        self.chunk_size = chunk_size
        self.progress = progress
        self.n_jobs = n_jobs

    # -- settings ------------------------------------------------------------------------------
    def _validate_params(self) -> None:
        robot = self.robot
        if robot is None:
            raise SettingsError("<settings>: a rigid-body model needs the robot's kinematics: pass "
                                "robot=...; " + _ROBOT_FIX)
        if not (isinstance(robot, str) or (isinstance(robot, dict) and isinstance(robot.get("name"), str))):
            raise SettingsError(f"<settings>: robot is {type(robot).__name__}, not a name or a "
                                f"description with a 'name'; {_ROBOT_FIX}")
        for name in ("armature", "viscous", "coulomb"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise SettingsError(f"<settings>: {name} must be True or False, got {getattr(self, name)!r}")
        if self.weighting not in ("ols", "wls"):
            raise SettingsError(f"<settings>: weighting must be 'ols' or 'wls', got {self.weighting!r}; "
                                "fix: 'wls' weights each joint by 1/σ² of an OLS fit")
        disc.check_discretisation(self.discretisation)
        if not (isinstance(self.min_speed, (int, float)) and not isinstance(self.min_speed, bool)
                and 0 <= self.min_speed < np.inf):
            raise SettingsError(f"<settings>: min_speed must be a number >= 0 (rad/s), got {self.min_speed!r}")
        if self.rcond is not None and not (finite_positive(self.rcond) and self.rcond < 1):
            raise SettingsError(f"<settings>: rcond must be None or a number in (0, 1), got {self.rcond!r}")
        chunk = self.chunk_size
        if not isinstance(chunk, (int, np.integer)) or isinstance(chunk, bool) or not 1 <= chunk <= 10**7:
            raise SettingsError(f"<settings>: chunk_size must be an integer 1..1e7, got {chunk!r}")

    def _flags(self) -> tuple[bool, bool, bool]:
        return bool(self.armature), bool(self.viscous), bool(self.coulomb)

    def _make_robot(self, error: type[Exception], source: str, folder: Path | None = None) -> Robot:
        """The robot of the settings; a URDF named by a file only inside ``folder``."""
        if self._robot_instance is not None:
            return self._robot_instance
        from .. import robots

        desc = {"name": self.robot} if isinstance(self.robot, str) else dict(self.robot)
        if desc["name"] == "urdf" and folder is not None:
            from ..evaluation import _urdf_inside

            desc, reason = _urdf_inside(desc, folder)
            if desc is None:
                raise error(f"{source}: {reason}; fix: keep the URDF, unchanged, beside the model file")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return robots.get(desc.pop("name"), **desc)
        except _json_errors() as exc:
            raise error(f"{source}: cannot build the robot {str(self.robot)[:80]} "
                        f"({' '.join(str(exc).split())[:160]}); {_ROBOT_FIX}") from None

    # -- fitting -------------------------------------------------------------------------------
    def fit(self, dataset: Dataset) -> "RigidBody":
        """Identify the base parameters from ``dataset`` (N ≥ 3 samples of q, τ) by LS.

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
        from ..identification.regressor import parameter_names, pinocchio_model, regressor_batch
        from ..parallel import parallel_map, single_threaded_blas
        from ..progress import progress_bar

        dataset = check_dataset(dataset)
        self._validate_params()
        robot = self._make_robot(SettingsError, "<settings>")
        if robot.n != dataset.n:
            raise DataError(f"<data>: the data have {dataset.n} joints but the robot {robot.name} has "
                            f"{robot.n}; fix: pass data of this robot, or its robot=")
        started = time.perf_counter()
        flags, d, Tp, n = self._flags(), self.discretisation, dataset.Tp, dataset.n
        base = _structural_base(robot, flags)
        cols, r, rows = list(base.independent), base.rank, dataset.N - 2
        model = pinocchio_model(robot)
        step = int(self.chunk_size)
        items = [(dataset.q[a:min(a + step, rows) + 2], dataset.tau[a:min(a + step, rows) + 2])
                 for a in range(0, rows, step)]

        def factor(item: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
            qk, qd, gamma, tau_in = _chunk_signals(*item, Tp, d)
            Y = regressor_batch(model, model.createData(), qk, qd, gamma, flags)
            used = np.abs(qd) >= self.min_speed  # (c, n): rows each joint's equations keep
            A = np.zeros((n, max(len(qk), r + 1), r + 1))
            for j in range(n):
                A[j, :len(qk), :r] = Y[:, j, cols]
                A[j, :len(qk), r] = tau_in[:, j]
                A[j, :len(qk)][~used[:, j]] = 0.0
            return np.linalg.qr(A, mode="r"), used.sum(axis=0)

        with single_threaded_blas(), progress_bar(total=len(items), desc=self.kind, unit="chunk",
                                                  leave=False, disable=None if self.progress is None
                                                  else not self.progress) as bar:
            factors = parallel_map(factor, items, n_jobs=self.n_jobs, poll=lambda k: bar.update(k - bar.n))
            Rj, counts = factors[0]
            for Rc, used in factors[1:]:
                Rj, counts = np.linalg.qr(np.concatenate([Rj, Rc], axis=1), mode="r"), counts + used
            pi, cov, rank, null, R = _solve(Rj, np.ones(n), self.rcond, int(counts.sum()))
        if rank == 0:
            raise DataError("<data>: the data excite none of the robot's base parameters (no motion, no "
                            "torque); fix: record a moving trajectory")
        rss = _joint_rss(Rj, pi)
        floor = (np.finfo(float).eps * np.linalg.norm(Rj[:, :, r], axis=1)) ** 2 + 1e-300
        sigma2 = np.maximum(rss / np.maximum(counts - rank / n, 1.0), floor)
        if self.weighting == "wls":
            pi, cov, rank, null, _ = _solve(Rj, 1.0 / sigma2, self.rcond, int(counts.sum()))
            rss = _joint_rss(Rj, pi)
        else:
            cov = cov * (rss.sum() / max(int(counts.sum()) - rank, 1))
        std = np.sqrt(np.maximum(np.diag(cov), 0.0))
        std[null > NULL_FRACTION] = np.inf
        s = np.linalg.svd(R, compute_uv=False)
        if rank < r:
            warnings.warn(f"the data excite only {rank} of the {r} base parameters of {robot.name}; "
                          "the others have infinite standard deviations; fix: use a richer excitation "
                          "('robodyn excite')", RankDeficientWarning, stacklevel=2)
        K = np.zeros((r, base.p))
        K[:, cols] = np.eye(r)
        K[:, list(base.dependent)] = base.beta
        self.robot_, self.base_, self.base_columns_, self.n_base_ = robot, base, tuple(cols), r
        self.base_parameters_, self.base_std_, self.rank_ = pi, std, rank
        self.base_names_ = base.describe(parameter_names(robot, armature=flags[0], viscous=flags[1],
                                                         coulomb=flags[2]))
        self.full_parameters_ = np.linalg.lstsq(K, pi, rcond=None)[0]
        self.condition_number_ = float(s[0] / s[-1]) if s[-1] > 0 else float("inf")
        self.residual_rms_ = np.sqrt(rss / np.maximum(counts, 1))
        self.rows_used_ = counts
        self.joint_sigma_ = np.sqrt(sigma2)
        self.n_, self.Tp_, self.n_samples_ = n, Tp, dataset.N
        self.training_data_meta_ = dict(dataset.meta)
        self._set_weights()
        self.fit_time_ = time.perf_counter() - started
        return self

    def _set_weights(self) -> None:
        from ..identification.regressor import pinocchio_model

        self._model = pinocchio_model(self.robot_)
        self._data = self._model.createData()
        self._w = np.zeros(self.base_.p)
        self._w[list(self.base_columns_)] = self.base_parameters_

    # -- the identified model ------------------------------------------------------------------
    def _torque(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """``Y(q, q̇, q̈) π`` for (N, n) states, in chunks of ``chunk_size`` states: (N, n) N·m."""
        from ..identification.regressor import regressor_batch

        out = np.empty_like(q)
        step = int(self.chunk_size)
        for a in range(0, len(q), step):
            sl = slice(a, a + step)
            Y = regressor_batch(self._model, self._data, q[sl], qd[sl], qdd[sl], self._flags())
            out[sl] = Y @ self._w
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
            Mc = (T[:, 1:, :] - T[:, :1, :]).transpose(0, 2, 1)  # [k, i, j]: τ_i from q̈ = e_j
            M[a:a + step] = 0.5 * (Mc + Mc.transpose(0, 2, 1))
        return M[0] if single else M

    def bias(self, q: Any, qd: Any) -> np.ndarray:
        """``Y(q, q̇, 0) π``: Coriolis, centrifugal, gravity and friction torques, N·m;
        q, q̇ (n,) or (N, n). ``τ = M(q) q̈ + bias(q, q̇)``."""
        states, single = self._as_states(q)
        velocities, _ = self._as_states(qd, "qd")
        if velocities.shape != states.shape:
            raise SettingsError(f"<array>: q and qd must have the same shape, got {np.shape(q)} and {np.shape(qd)}")
        H = self._torque(states, velocities, np.zeros_like(states))
        return H[0] if single else H

    def condition_number(self, q: Any) -> np.ndarray:
        """2-norm condition number of the identified M at each q, (N,)."""
        states, _ = self._as_states(q)
        return np.linalg.cond(self.inertia(states))

    def _states_of(self, dataset: Dataset) -> tuple[Dataset, float]:
        self._check_fitted()
        dataset = check_dataset(dataset)
        self.check_compatible(dataset)
        return dataset, dataset.Tp

    def predict(self, dataset: Dataset) -> np.ndarray:
        """One-step predictions ``q(k+1) = Tp² γ + 2q(k) − q(k−1)``, k = 1 … N−2, (N−2, n) rad,
        with γ from :func:`robodyn.discretisation.predict_gamma` on the identified M, bias."""
        dataset, Tp = self._states_of(dataset)
        q, tau_in = dataset.q, disc.torque_input(dataset.tau, self.discretisation)
        gamma = np.empty_like(tau_in)
        step = int(self.chunk_size)
        for a in range(0, len(tau_in), step):
            sl = slice(a, a + step)
            gamma[sl] = disc.predict_gamma(self.inertia, self.bias, q[1:-1][sl], q[:-2][sl], tau_in[sl],
                                           Tp, self.discretisation)
        return Tp**2 * gamma + 2.0 * q[1:-1] - q[:-2]

    def predict_torque(self, dataset: Dataset) -> np.ndarray:
        """τ̂(k) = Y(q(k), q̇(k), γ(k)) π: the torque input the model says produced the measured
        motion, k = 1 … N−2, (N−2, n) N·m (compare with :meth:`torque_input`)."""
        dataset, Tp = self._states_of(dataset)
        qk, qd, gamma, _ = _chunk_signals(dataset.q, dataset.tau, Tp, self.discretisation)
        return self._torque(np.ascontiguousarray(qk), qd, gamma)

    def torque_input(self, dataset: Dataset) -> np.ndarray:
        """The measured torque input of the discrete model, (N−2, n) N·m."""
        dataset, _ = self._states_of(dataset)
        return disc.torque_input(dataset.tau, self.discretisation)

    predict_target = predict_torque  # the names evaluate() reads
    true_target = torque_input

    # -- files ------------------------------------------------------------------------------------
    def to_state(self) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        unexcited = [int(i) for i in np.flatnonzero(~np.isfinite(self.base_std_))]
        arrays = {"base_parameters": self.base_parameters_, "full_parameters": self.full_parameters_,
                  "base_std": np.where(np.isfinite(self.base_std_), self.base_std_, 0.0),
                  "base_beta": self.base_.beta, "joint_sigma": self.joint_sigma_}
        state = {"base": {"independent": list(self.base_columns_), "tol": self.base_.tol,
                          "names": list(self.base_names_), "unexcited": unexcited},
                 "robot": self.robot_.describe(), "rank": self.rank_,
                 "condition_number": self.condition_number_,
                 "training": {"residual_rms": self.residual_rms_.tolist(), "n_samples": self.n_samples_,
                              "fit_time_s": self.fit_time_, "training_data": self.training_data_meta_}}
        return arrays, state

    @classmethod
    def from_state(cls, params, arrays, state, *, n, Tp, source):
        from ..identification.regressor import BaseParameters, parameter_names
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
        flags = model._flags()
        names = parameter_names(robot, armature=flags[0], viscous=flags[1], coulomb=flags[2])
        p = len(names)
        opts = dict(source=source, error=ModelFileError, root="state")
        cols = get(state, "base.independent", "int-list", required=True, minimum=0, maximum=p - 1,
                   increasing=True, **opts)
        r = len(cols)
        if r == 0:
            raise fail("state.base.independent is empty")

        def array(name: str, shape: tuple[int, ...]) -> np.ndarray:
            a = arrays.get(name)
            if a is None or np.shape(a) != shape:
                raise fail(f"array {name!r} has shape {None if a is None else np.shape(a)}, expected {shape}")
            a = np.asarray(a, dtype=float)
            if not np.all(np.isfinite(a)):
                raise fail(f"array {name!r} holds NaN or Inf")
            return a

        std = array("base_std", (r,))
        unexcited = get(state, "base.unexcited", "int-list", default=[], minimum=0, maximum=r - 1, **opts)
        if np.any(std < 0):
            raise fail("array 'base_std' holds negative standard deviations")
        dependent = tuple(sorted(set(range(p)) - set(cols)))
        base = BaseParameters(independent=tuple(cols), dependent=dependent,
                              beta=array("base_beta", (r, p - r)), rank=r, p=p,
                              tol=get(state, "base.tol", float, default=0.0, minimum=0, **opts),
                              r_diag=np.empty(0))
        base_names = get(state, "base.names", list, default=[], length=r, **opts)
        residual = get(state, "training.residual_rms", "number-list", length=n, minimum=0, **opts)
        training = get(state, "training", dict, default={}, **opts)
        model.robot_, model.base_, model.base_columns_, model.n_base_ = robot, base, tuple(cols), r
        model.base_parameters_ = array("base_parameters", (r,))
        model.base_std_ = np.where(np.isin(np.arange(r), unexcited), np.inf, std)
        model.base_names_ = [str(s)[:400] for s in base_names] or base.describe(names)
        model.full_parameters_ = array("full_parameters", (p,))
        model.joint_sigma_ = array("joint_sigma", (n,))
        model.rank_ = get(state, "rank", int, default=r, minimum=0, maximum=r, **opts)
        model.condition_number_ = get(state, "condition_number", float, default=float("inf"), **opts)
        model.residual_rms_ = np.asarray(residual if residual is not None else [np.nan] * n)
        model.n_, model.Tp_ = n, Tp
        samples = training.get("n_samples")
        model.n_samples_ = samples if isinstance(samples, int) and not isinstance(samples, bool) else 0
        fit_time = training.get("fit_time_s")
        model.fit_time_ = float(fit_time) if finite_positive(fit_time) else float("nan")
        meta = training.get("training_data", {})
        model.training_data_meta_ = meta if isinstance(meta, dict) else {}
        model._set_weights()
        return model

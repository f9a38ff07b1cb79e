"""Datasets of joint positions and torques: the :class:`Dataset` type, its files, validation, γ.

Units: SI and radians. ``t`` in s, ``q`` in rad, ``tau`` in N·m, ``Tp`` in s, γ in rad/s²,
the optional measured velocity ``qd`` in rad/s (m/s for a prismatic joint).
Arrays are time-major: ``q[k, j]`` is joint ``j`` at sample ``k``.

Files
-----
``.npz`` and ``.csv``, described in :mod:`robodyn.io.dataset_files` (which reads them as
untrusted input); :func:`load_dataset` reads and validates, :meth:`Dataset.save` writes.

Validation
----------
One helper, :func:`validate_arrays` (:mod:`robodyn.io.validation`), is used by
:class:`Dataset` and by the loaders. It
refuses, with a one-line :class:`~robodyn.errors.DataError` naming the source, the key or
column, the first bad sample and the fix: non-numeric arrays; ``t`` not 1-D; ``q`` or ``tau``
not 2-D; n = 0; n differing between ``q`` and ``tau``; lengths differing; fewer than 3
samples; NaN or Inf; ``t`` not strictly increasing; ``t`` not uniform. Uniform means every
step ``t[k] - t[k-1]`` is within ``1e-6 * Tp + 1e-9 s`` of the median step ``Tp``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from robodyn.errors import DataError, UsageError
from robodyn.io.dataset_files import (check_output_path, dataset_suffix, meta_json, read_csv, read_npz_dataset,
                                      write_csv, write_npz)
from robodyn.io.episode_meta import RESERVED_META, effort_joint_indices, episode_starts
from robodyn.io.validation import UNIFORM_ATOL, UNIFORM_RTOL, validate_arrays, validate_velocity

__all__ = [
    "Dataset",
    "load_dataset",
    "validate_arrays",
    "check_output_path",
    "join_episodes",
    "UNIFORM_RTOL",
    "UNIFORM_ATOL",
]

_ARRAY_SOURCE = "<array>"


def _frozen(a: ArrayLike) -> NDArray[np.float64]:
    out = np.array(a, dtype=np.float64, copy=True)
    out.setflags(write=False)
    return out


# ------------------------------------------------------------------------------ Dataset


@dataclass(frozen=True, eq=False, repr=False)
class Dataset:
    """Uniformly sampled joint positions and torques of an n-joint manipulator.

    Construction validates the arrays with :func:`validate_arrays` and stores float64,
    read-only copies, so a Dataset cannot be changed after it is made.

    Parameters
    ----------
    t : array_like, shape (N,)
        Time stamps, s; strictly increasing and uniform (each step within
        1e-6 · Tp + 1e-9 s of the median step Tp).
    q : array_like, shape (N, n)
        Joint positions, rad.
    tau : array_like, shape (N, n)
        Joint torques, N·m.
    meta : dict, optional
        Provenance, JSON-serialisable (robot, controller, trajectory, Tp, seed, robodyn
        version, ...). Stored as a shallow copy; checked for JSON on saving.
        ``meta["effort_joints"]``: the sorted 0-based joints whose torque is recorded
        (absent: all); the others' τ columns hold 0.0 (:attr:`effort_joints`).
    qd : array_like, shape (N, n), optional
        Measured joint velocities, rad/s (m/s for a prismatic joint); None (the default)
        when the log has none. Models that take q̇ use it where given instead of a
        difference of q.

    Raises
    ------
    DataError
        If the arrays are not a valid dataset (source ``<array>``) or `meta` is not a dict.

    Notes
    -----
    Equality is identity (``eq=False``): compare the arrays with ``numpy.array_equal``.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    tau: NDArray[np.float64]
    meta: dict[str, Any] = field(default_factory=dict)
    qd: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        validate_arrays(self.t, self.q, self.tau, source=_ARRAY_SOURCE)
        if self.qd is not None:
            validate_velocity(self.qd, len(self.t), np.shape(self.q)[1], source=_ARRAY_SOURCE)
            object.__setattr__(self, "qd", _frozen(self.qd))
        if not isinstance(self.meta, Mapping):
            raise DataError(
                f"{_ARRAY_SOURCE}: meta must be a dict, got {type(self.meta).__name__}; "
                "fix: pass meta as a dict of JSON values"
            )
        object.__setattr__(self, "t", _frozen(self.t))
        object.__setattr__(self, "q", _frozen(self.q))
        object.__setattr__(self, "tau", _frozen(self.tau))
        object.__setattr__(self, "meta", dict(self.meta))
        if self.meta.get("effort_joints") is not None:
            effort_joint_indices(self.meta, self.n, _ARRAY_SOURCE)

    def __repr__(self) -> str:
        velocity = ", qd" if self.qd is not None else ""
        return (
            f"Dataset(N={self.N}, n={self.n}, Tp={self.Tp!r} s, "
            f"t=[{float(self.t[0])!r} .. {float(self.t[-1])!r}] s{velocity}, meta keys={sorted(self.meta)})"
        )

    @property
    def effort_joints(self) -> NDArray[np.intp]:
        """The 0-based joints whose torque is recorded, sorted: ``meta["effort_joints"]``,
        or every joint when absent; the other joints' τ columns hold 0.0, to be neither
        fitted nor scored."""
        return effort_joint_indices(self.meta, self.n, _ARRAY_SOURCE)

    def _rows(self, sel: slice) -> NDArray[np.float64] | None:
        return None if self.qd is None else self.qd[sel]

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.q.shape[1])

    @property
    def N(self) -> int:  # noqa: N802 - the paper's name for the number of samples
        """Number of samples."""
        return int(self.t.shape[0])

    @property
    def n_samples(self) -> int:
        """Number of samples (same as :attr:`N`)."""
        return self.N

    @property
    def Tp(self) -> float:  # noqa: N802 - the paper's name for the sampling period
        """Sampling period, s: the median of ``diff(t)``."""
        return float(np.median(np.diff(self.t)))

    def gamma(self) -> NDArray[np.float64]:
        """Second difference of the joint positions (paper eq. 4).

        ``γ(k) = (q(k+1) − 2 q(k) + q(k−1)) / Tp²`` for k = 1 … N−2, a discrete estimate of
        q̈ at sample k with error ``Tp² q⁗ / 12 + O(Tp⁴)``.

        Returns
        -------
        ndarray, shape (N-2, n)
            γ in rad/s²; row ``i`` belongs to sample ``k = i + 1``.
        """
        q = self.q
        return (q[2:] - 2.0 * q[1:-1] + q[:-2]) / self.Tp**2

    @property
    def episode_starts(self) -> tuple[int, ...]:
        """The first sample of each episode: ``meta["episodes"]``, or ``(0,)`` for one record.

        Raises
        ------
        DataError
            If ``meta["episodes"]`` does not start at 0, is not strictly increasing, leaves an
            episode of fewer than 3 samples or points past the end, or ``meta["episode_meta"]``
            is not one object per episode.
        """
        return episode_starts(self.meta, self.N, _ARRAY_SOURCE)

    def episodes(self) -> list[Dataset]:
        """The episodes of a dataset that joins several records (``meta["episodes"]``).

        Each holds its samples with ``meta`` kept but ``episodes`` removed, and, where the
        dataset records them, its own ``episode_meta`` entry merged in. A dataset without
        ``meta["episodes"]`` is one episode: ``[self]``.
        """
        starts = self.episode_starts
        if len(starts) == 1:
            return [self]
        bounds = list(starts) + [self.N]
        per_episode = self.meta.get("episode_meta")
        # the joined duration T is not an episode's: only its own (from episode_meta) is kept
        shared = {k: v for k, v in self.meta.items() if k not in ("episodes", "episode_meta", "T")}
        out = []
        for i, (a, b) in enumerate(zip(bounds[:-1], bounds[1:])):
            meta = dict(shared)
            if isinstance(per_episode, list):
                meta.update({k: v for k, v in per_episode[i].items() if k not in RESERVED_META})
            meta["episode"] = i
            out.append(Dataset(self.t[a:b], self.q[a:b], self.tau[a:b], meta, self._rows(slice(a, b))))
        return out

    def slice(self, start: int | None, stop: int | None) -> Dataset:
        """The samples ``start:stop`` (Python slice semantics) as a new Dataset, meta kept.

        Parameters
        ----------
        start, stop : int or None
            Sample range; ``t`` keeps its values (it is not shifted to 0).

        Raises
        ------
        DataError
            If the range holds fewer than 3 samples.
        """
        sel = slice(start, stop)
        t, q, tau = self.t[sel], self.q[sel], self.tau[sel]
        validate_arrays(t, q, tau, source=f"Dataset.slice({start}, {stop})")
        meta = dict(self.meta)
        if "episodes" in meta:
            # the episodes the range touches, renumbered from its first sample
            first, last, _ = sel.indices(self.N)
            starts = self.episode_starts
            inside = [i for i, s in enumerate(starts) if first < s < last]
            current = max(i for i, s in enumerate(starts) if s <= first)
            kept = [current] + inside
            meta["episodes"] = [0] + [starts[i] - first for i in inside]
            if isinstance(meta.get("episode_meta"), list) and len(meta["episode_meta"]) == len(starts):
                meta["episode_meta"] = [meta["episode_meta"][i] for i in kept]
            else:
                meta.pop("episode_meta", None)
            if len(kept) == 1:
                meta.pop("episodes")
                meta.update(meta.pop("episode_meta", [{}])[0])
            elif min(np.diff(meta["episodes"] + [last - first])) < 3:
                raise DataError(f"Dataset.slice({start}, {stop}): the range keeps fewer than 3 samples of an "
                                "episode; fix: slice at episode boundaries (Dataset.episode_starts)")
        return Dataset(t, q, tau, meta, self._rows(sel))

    # ---------------------------------------------------------------------- saving

    def save(self, path: str | os.PathLike[str]) -> None:
        """Write the dataset to `path`, format by extension (``.npz`` or ``.csv``), atomically.

        Parameters
        ----------
        path : str or os.PathLike
            Output file; see the module docstring for the formats.

        Raises
        ------
        DataError
            If the extension is not ``.npz``/``.csv`` or `meta` is not JSON-serialisable;
            nothing is written.
        OutputError
            If the file cannot be written; an existing file is left as it was.
        """
        suffix = dataset_suffix(path, action="save")
        if suffix == ".npz":
            self.to_npz(path)
        else:
            self.to_csv(path)

    def to_npz(self, path: str | os.PathLike[str]) -> None:
        """Write an ``.npz`` file (keys ``t``, ``q``, ``tau``, ``meta``, and ``qd`` if measured) atomically.

        The extension is not checked here: use :meth:`save` for that. Raises as :meth:`save`.
        """
        write_npz(path, self.t, self.q, self.tau, meta_json(self.meta, str(path)), qd=self.qd)

    def to_csv(self, path: str | os.PathLike[str]) -> None:
        """Write a ``.csv`` file (``# meta:`` line, header, ``%.17g`` rows; ``qd1..qdn`` after the
        torques if measured) atomically.

        The extension is not checked here: use :meth:`save` for that. Raises as :meth:`save`.
        """
        write_csv(path, self.t, self.q, self.tau, meta_json(self.meta, str(path)), qd=self.qd)


def join_episodes(episodes: list[Dataset], meta: Mapping[str, Any] | None = None) -> Dataset:
    """One dataset holding several episodes of one robot, with their boundaries.

    The samples are stacked in order on one uniform time grid (``t = t₀ + k·Tp``, so the
    file formats hold it unchanged); ``meta["episodes"]`` records the first sample of each
    episode and ``meta["episode_meta"]`` the keys of each episode's meta that differ from
    the first episode's. :meth:`Dataset.episodes` splits it again, and every model forms
    q̇ and γ within an episode, never across a seam.

    Parameters
    ----------
    episodes : list of Dataset
        At least one; same n and Tp (relative 1e-6).
    meta : dict, optional
        The joined dataset's meta (default: the first episode's).

    Raises
    ------
    DataError
        If the list is empty or the episodes differ in n or Tp.
    """
    if not episodes:
        raise DataError("<argument>: no episodes to join; fix: pass a non-empty list of Datasets")
    first = episodes[0]
    for i, e in enumerate(episodes):
        if e.n != first.n or abs(e.Tp - first.Tp) > UNIFORM_RTOL * first.Tp:
            raise DataError(f"<argument>: episode {i} has n = {e.n}, Tp = {e.Tp:g} s but episode 0 has "
                            f"n = {first.n}, Tp = {first.Tp:g} s; fix: join records of one robot at one Tp")
    parts = [e for ep in episodes for e in ep.episodes()]
    lengths = [p.N for p in parts]
    t = float(first.t[0]) + first.Tp * np.arange(sum(lengths))
    # what all episodes share stays at the top; what differs (each one's reference, its
    # duration T, ...) goes to episode_meta
    per_episode = ("episode", "T")
    shared = {k: v for k, v in parts[0].meta.items()
              if k not in per_episode and all(k in p.meta and p.meta[k] == v for p in parts[1:])}
    out_meta = dict(shared if meta is None else meta)
    out_meta["episodes"] = [int(s) for s in np.concatenate([[0], np.cumsum(lengths)[:-1]])]
    out_meta["episode_meta"] = [{k: v for k, v in p.meta.items() if k != "episode" and k not in shared}
                                for p in parts]
    out_meta["T"] = float(len(t) * first.Tp)
    # a measured velocity is kept only where every episode has one (else none: never half)
    qd = np.vstack([p.qd for p in parts]) if all(p.qd is not None for p in parts) else None
    return Dataset(t, np.vstack([p.q for p in parts]), np.vstack([p.tau for p in parts]), out_meta, qd)


# ------------------------------------------------------------------------- file I/O


def load_dataset(path: str | os.PathLike[str], *, degrees: bool = False) -> Dataset:
    """Read and validate a dataset file, format by extension (``.npz`` or ``.csv``).

    Parameters
    ----------
    path : str or os.PathLike
        The file; see the module docstring for the formats.
    degrees : bool, default False
        The CSV ``q`` columns are in degrees: convert them with ``numpy.deg2rad``
        (``t`` and ``tau`` are unchanged). CSV only: ``.npz`` files are always in radians,
        and ``degrees=True`` with one raises :class:`UsageError` rather than being ignored.

    Returns
    -------
    Dataset
        With ``meta`` from the file (``{}`` if absent).

    Raises
    ------
    DataError
        If the file is missing or unreadable, has an unknown extension, or fails validation
        (see :func:`validate_arrays`; the message names the file and the key or column).
    UsageError
        If `degrees` is given for an ``.npz`` file.
    """
    p = Path(path)
    source = str(path)
    suffix = dataset_suffix(path, action="load")
    if not p.exists():
        raise DataError(f"{source}: no such file; fix: check the path")
    if not p.is_file():
        raise DataError(f"{source}: not a regular file; fix: give the path of a .npz or .csv file")
    if suffix == ".csv":
        raw = read_csv(p, source, degrees)
    elif degrees:
        raise UsageError(
            f"{source}: degrees=True applies to CSV files only, and .npz datasets are always in "
            "radians; fix: drop the degrees option (or convert q with numpy.deg2rad and re-save)"
        )
    else:
        raw = read_npz_dataset(p, source)
    validate_arrays(raw.t, raw.q, raw.tau, source=source)
    if raw.qd is not None:
        validate_velocity(raw.qd, len(raw.t), raw.q.shape[1], source=source)
    episode_starts(raw.meta, len(raw.t), source)
    effort_joint_indices(raw.meta, raw.q.shape[1], source)
    return Dataset(raw.t, raw.q, raw.tau, raw.meta, raw.qd)


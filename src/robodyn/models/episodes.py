"""Training data made of several episodes, and the discrete signals of each.

Units: q in rad, q̇ in rad/s, γ in rad/s², τ in N·m, Tp in s.

Data that identify a robot come from several excitations (different seeds, start states
across the joint box). Each episode is a :class:`~robodyn.data.Dataset` of its own; the
discrete signals (:mod:`robodyn.signals.discretisation`: q(k), q̇(k), γ(k) and the torque input, for
k = 1 … N−2) are formed inside each episode and only then stacked, so no γ(k) or q̇(k) ever
uses samples of two episodes: the seam between two records is not a motion.

With ``filter=`` (:class:`~robodyn.signals.filtering.FilterSettings`) each episode is filtered on
its own (:func:`robodyn.signals.filtering.filtered_signals`) and ``q_prev`` is the q(k−1) that the
filtered backward velocity implies, q(k) − Tp·q̇_b(k) (q̇_b the "paper" velocity, which the
"zoh" one is q̇_b + (Tp/2) γ): what :func:`robodyn.signals.discretisation.predict_gamma` needs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..data import Dataset
from ..errors import DataError
from ..signals.discretisation import check_discretisation, torque_input, velocity
from ..signals.filtering import FilterSettings, filtered_signals
from .base import TP_RTOL, check_dataset

__all__ = ["EpisodeSignals", "as_episodes", "episode_signals"]

#: The most episodes one fit accepts (each is a separate array; beyond this, concatenate).
MAX_EPISODES = 100_000


def as_episodes(data, what: str = "dataset") -> list[Dataset]:
    """``data`` as a non-empty list of single-episode Datasets.

    ``data`` is one Dataset or a list or tuple of them; a Dataset that joins several
    episodes (``meta["episodes"]``, :func:`robodyn.data.join_episodes`) counts as its
    episodes.
    """
    items = list(data) if isinstance(data, (list, tuple)) else [data]
    if not items:
        raise DataError(f"<argument>: {what} is an empty list; fix: pass one Dataset or a list of "
                        "Datasets (one per episode)")
    out: list[Dataset] = []
    for i, d in enumerate(items):
        label = what if not isinstance(data, (list, tuple)) else f"{what}[{i}]"
        out.extend(check_dataset(d, label).episodes())
        if len(out) > MAX_EPISODES:
            raise DataError(f"<argument>: {what} has more than {MAX_EPISODES} episodes; "
                            "fix: join short records of one run before fitting")
    return out


@dataclass(frozen=True)
class EpisodeSignals:
    """The discrete signals of every episode, stacked (each array (K, n), K = Σ (N_e − 2)).

    ``q`` = q(k), ``q_prev`` = q(k−1), ``qd`` the discretisation's velocity, ``gamma`` =
    γ(k), ``tau`` the discretisation's torque input; ``episode`` (K,) the episode index of
    each row; ``n``, ``Tp``; ``lengths`` the samples of each episode.
    """

    q: np.ndarray
    q_prev: np.ndarray
    qd: np.ndarray
    gamma: np.ndarray
    tau: np.ndarray
    episode: np.ndarray
    n: int
    Tp: float
    lengths: tuple[int, ...]

    @property
    def K(self) -> int:  # noqa: N802 - rows of the stacked signals
        return int(len(self.q))

    def rows(self, part: slice | np.ndarray) -> "EpisodeSignals":
        """The rows ``part``: views for a slice, copies for an index array."""
        return EpisodeSignals(self.q[part], self.q_prev[part], self.qd[part], self.gamma[part],
                              self.tau[part], self.episode[part], self.n, self.Tp, self.lengths)

    def every(self, stride: int) -> "EpisodeSignals":
        """Every ``stride``-th row of each episode (k = 1, 1 + stride, …), as copies; the
        signals themselves were formed from consecutive samples."""
        if stride == 1:
            return self
        starts = np.concatenate([[0], np.cumsum([length - 2 for length in self.lengths])[:-1]])
        first = starts[self.episode]
        keep = np.flatnonzero((np.arange(self.K) - first) % stride == 0)
        return self.rows(keep)


def episode_signals(episodes: list[Dataset], discretisation: str, *, n: int | None = None,
                    Tp: float | None = None, what: str = "dataset",
                    filter: FilterSettings | None = None) -> EpisodeSignals:
    """The stacked discrete signals of ``episodes`` (see the module).

    Every episode must have the same number of joints and sampling time as the first (or
    as ``n``, ``Tp`` where given: validation data are checked against the training data).
    ``filter`` (default none: the raw signals, exactly) filters each episode on its own.

    Raises
    ------
    DataError
        Naming the episode and the fix where n or Tp differ.
    SettingsError
        A cut-off at or above the Nyquist frequency, a window longer than an episode.
    """
    raw = filter is None or filter.kind == "none"
    d = check_discretisation(discretisation)
    n = episodes[0].n if n is None else int(n)
    Tp = episodes[0].Tp if Tp is None else float(Tp)
    parts: list[tuple[np.ndarray, ...]] = []
    for index, data in enumerate(episodes):
        label = what if len(episodes) == 1 else f"{what}[{index}]"
        if data.n != n:
            raise DataError(f"<argument>: {label} has {data.n} joints but the training data have {n}; "
                            "fix: give every episode the same robot's joints")
        if abs(data.Tp - Tp) > TP_RTOL * Tp:
            raise DataError(f"<argument>: {label} has Tp = {data.Tp:g} s but the training data {Tp:g} s "
                            f"(relative tolerance {TP_RTOL:g}); fix: resample the episodes to one Tp")
        index_column = np.full(data.N - 2, index, dtype=np.int64)
        if raw:
            q = data.q
            parts.append((q[1:-1], q[:-2], velocity(q, Tp, d), data.gamma(), torque_input(data.tau, d),
                          index_column))
            continue
        q_k, qd, gamma, tau = filtered_signals(data, filter, d)
        backward = qd if d == "paper" else qd - 0.5 * Tp * gamma
        parts.append((q_k, q_k - Tp * backward, qd, gamma, tau, index_column))
    stacked = [np.ascontiguousarray(np.concatenate(arrays)) for arrays in zip(*parts)]
    return EpisodeSignals(*stacked, n=n, Tp=Tp, lengths=tuple(int(e.N) for e in episodes))

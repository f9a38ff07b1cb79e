"""The episode boundaries of a dataset's meta: ``meta["episodes"]`` and ``meta["episode_meta"]``.

A dataset that joins several records (:func:`robodyn.data.join_episodes`) keeps them on one
uniform time grid and lists the first sample of each in ``meta["episodes"]``; each one's
own meta keys (its reference, duration, ...) are in ``meta["episode_meta"]``. A file may
come from someone else: :func:`episode_starts` checks both before anything uses them.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ..checks import is_int
from ..errors import DataError

__all__ = ["RESERVED_META", "effort_joint_indices", "episode_starts"]


#: Meta keys that describe the episodes themselves (never taken from an episode's own meta).
RESERVED_META = ("episodes", "episode_meta", "episode")


def episode_starts(meta: Mapping[str, Any], N: int, source: str) -> tuple[int, ...]:
    """The episode starts of a dataset of N samples from its ``meta`` (see
    :attr:`Dataset.episode_starts`), checked; errors name ``source``."""
    starts = meta.get("episodes")
    if starts is None:
        if meta.get("episode_meta") is not None:
            raise DataError(f"{source}: meta['episode_meta'] without meta['episodes']; fix: remove it, or give the "
                            "episode starts in meta['episodes']")
        return (0,)
    ok = (isinstance(starts, (list, tuple)) and 1 <= len(starts) <= N
          and all(is_int(v) and 0 <= v < N for v in starts))
    if ok:
        bounds = [int(v) for v in starts] + [N]
        ok = bounds[0] == 0 and all(b - a >= 3 for a, b in zip(bounds[:-1], bounds[1:]))
    if not ok:
        raise DataError(f"{source}: meta['episodes'] = {str(starts)[:60]} is not a list of episode starts "
                        f"(0 first, increasing, each episode ≥ 3 of the {N} samples); fix: give the first sample "
                        "index of each episode, or remove the key")
    per_episode = meta.get("episode_meta")
    if per_episode is not None and not (isinstance(per_episode, list) and len(per_episode) == len(starts)
                                        and all(isinstance(e, Mapping) for e in per_episode)):
        raise DataError(f"{source}: meta['episode_meta'] is not one object per episode ({len(starts)}); fix: give "
                        "a list of objects, one per entry of meta['episodes'], or remove it")
    return tuple(int(v) for v in starts)


def effort_joint_indices(meta: Mapping[str, Any], n: int, source: str) -> np.ndarray:
    """The joints whose torque is recorded: ``meta["effort_joints"]`` (sorted 0-based
    indices, at least one, each below n), or every joint 0 … n−1 when absent; checked,
    errors name ``source``."""
    chosen = meta.get("effort_joints")
    if chosen is None:
        return np.arange(n)
    ok = (isinstance(chosen, (list, tuple)) and 1 <= len(chosen) <= n
          and all(is_int(v) and 0 <= v < n for v in chosen)
          and all(b > a for a, b in zip(chosen[:-1], chosen[1:])))
    if not ok:
        raise DataError(f"{source}: meta['effort_joints'] = {str(chosen)[:60]} is not a list of joint indices "
                        f"(sorted, 0-based, below n = {n}); fix: list the joints whose effort is recorded, or "
                        "remove the key (all joints)")
    return np.asarray(chosen, dtype=np.intp)

"""Training/validation splits of episodes: by time within each episode, or by episode.

Units: samples (indices); the datasets keep theirs (t s, q rad, τ N·m).

- **By time** (``val_fraction``): the last fraction of *each* episode is validation, so
  every episode's motion is seen in training and every episode is tested on its future.
  ``gap`` samples (default :data:`SPLIT_GAP` = 2) between the two parts are used by
  neither: γ(k) spans k−1 … k+1, so no sample lies within one step of the other part and
  no γ of one part could reach into the other, even if a caller put the parts back
  together. Filtering (:mod:`robodyn.signals.filtering`) is applied to each part on its own.
- **By episode** (``val_episodes``): whole episodes, named by their index in the list or
  by their ``meta["episode_name"]`` (``"log.csv#2"``, as :func:`~robodyn.logs.load_log`
  writes it).

Each part keeps its episode's meta, with ``split`` (``"train"``/``"val"``) and the sample
range taken (``split_range``, indices into the episode).
"""

from __future__ import annotations

from collections.abc import Sequence

from ..checks import check_int, check_real
from ..data import Dataset
from ..errors import SettingsError
from ..io.meta import quote
from .mapping import shown_names

__all__ = ["split", "SPLIT_GAP", "MIN_PART_SAMPLES"]

#: Samples left out between the training and the validation part of an episode.
SPLIT_GAP = 2
#: Fewest samples a part may have (a γ needs 3).
MIN_PART_SAMPLES = 3


def _tagged(ds: Dataset, part: str, start: int, stop: int) -> Dataset:
    piece = ds.slice(start, stop)
    meta = {**piece.meta, "split": part, "split_range": [start, stop]}
    return Dataset(piece.t, piece.q, piece.tau, meta, piece.qd)


def split(episodes: Sequence[Dataset], *, val_fraction: float | None = None,
          val_episodes: Sequence[int | str] | None = None, gap: int = SPLIT_GAP
          ) -> tuple[list[Dataset], list[Dataset]]:
    """Split episodes into training and validation datasets (see the module docstring).

    Parameters
    ----------
    episodes : sequence of Dataset
        Uniform episodes, e.g. from :func:`~robodyn.logs.load_log`.
    val_fraction : float, optional
        0 < f < 1: the last fraction of each episode's samples is validation.
    val_episodes : sequence of int or str, optional
        Episodes for validation: indices into `episodes` (negative counts from the end) or
        ``meta["episode_name"]`` values.
    gap : int
        Samples dropped between the parts of an episode (by time only).

    Returns
    -------
    train, val : list of Dataset

    Raises
    ------
    SettingsError
        Neither or both of `val_fraction` and `val_episodes`; a fraction outside (0, 1);
        an episode too short to split (named); an unknown episode (listing the names);
        every episode in validation.
    """
    episodes = list(episodes)
    if not episodes:
        raise SettingsError("split: no episodes; fix: load a log first")
    if (val_fraction is None) == (val_episodes is None):
        raise SettingsError("split: give exactly one of val_fraction and val_episodes; fix: e.g. "
                            "val_fraction=0.2, or val_episodes=[-1]")
    check_int(gap, f"split: gap = {gap!r} is not a number of samples >= 0; fix: give e.g. 2", low=0, numpy=False)
    if val_fraction is not None:
        check_real(val_fraction, f"split: val_fraction = {val_fraction!r} is not between 0 and 1; fix: "
                   "give the validation share, e.g. 0.2", low=0.0, high=1.0, low_open=True, high_open=True)
        train, val = [], []
        for i, ds in enumerate(episodes):
            n_val = int(round(val_fraction * ds.N))
            n_train = ds.N - n_val - gap
            if min(n_val, n_train) < MIN_PART_SAMPLES:
                name = ds.meta.get("episode_name", f"#{i}")
                raise SettingsError(f"split: episode {quote(name)} has {ds.N} samples, too few to "
                                    f"keep {MIN_PART_SAMPLES} for each part with val_fraction = "
                                    f"{val_fraction:g} and gap = {gap}; fix: change val_fraction, "
                                    "or split by episode (val_episodes)")
            train.append(_tagged(ds, "train", 0, n_train))
            val.append(_tagged(ds, "val", ds.N - n_val, ds.N))
        return train, val
    names = [str(ds.meta.get("episode_name", f"#{i}")) for i, ds in enumerate(episodes)]
    chosen: set[int] = set()
    for item in val_episodes:  # type: ignore[union-attr]
        if isinstance(item, bool):
            item = str(item)
        if isinstance(item, int):
            if not -len(episodes) <= item < len(episodes):
                raise SettingsError(f"split: episode index {item} is out of range (there are "
                                    f"{len(episodes)} episodes); fix: give 0 … {len(episodes) - 1}")
            chosen.add(item % len(episodes))
        elif isinstance(item, str) and item in names:
            chosen.add(names.index(item))
        else:
            raise SettingsError(f"split: no episode {quote(item)} (episodes: {shown_names(names)}); "
                                "fix: give an index or one of these names")
    if len(chosen) == len(episodes):
        raise SettingsError("split: every episode is in val_episodes, none is left to train on; fix: "
                            "leave at least one episode out")
    train = [_tagged(ds, "train", 0, ds.N) for i, ds in enumerate(episodes) if i not in chosen]
    val = [_tagged(ds, "val", 0, ds.N) for i, ds in enumerate(episodes) if i in chosen]
    return train, val

"""Your own robot's logs: CSV, Parquet and ROS 2 bags into uniform Dataset episodes.

Units: SI and radians out (t s, q rad, τ N·m); the log's own units are declared by a
column mapping (``q=joint{i}_pos:deg``) or, for bags, are ROS's (rad, N·m).

>>> from robodyn.logs import load_log, split
>>> episodes = load_log("run.csv", mapping="t=time:ms,q=joint{i}_pos,tau=joint{i}_effort",
...                     resample=0.01)                                   # doctest: +SKIP
>>> train, val = split(episodes, val_fraction=0.2)                        # doctest: +SKIP

Modules: :mod:`.mapping` (column mappings), :mod:`.csv_log`, :mod:`.parquet_log` and
:mod:`.rosbag_log` (readers; pyarrow and rosbags are optional, ``pip install
'robodyn[logs]'``, and imported only when such a file is read), :mod:`.resampling`
(uniform grids, gaps, jitter), :mod:`.plausibility` (unit-mistake warnings),
:mod:`.splitting` (training/validation splits), :mod:`.loader` (:func:`load_log`).
"""

from __future__ import annotations

from .loader import LogWarning, load_log, read_log
from .mapping import DEFAULT_MAPPING, ColumnMapping, as_mapping
from .plausibility import check_plausibility
from .resampling import Resampled, resample
from .splitting import split
from .table import RawLog

__all__ = ["load_log", "read_log", "LogWarning", "ColumnMapping", "DEFAULT_MAPPING", "as_mapping",
           "check_plausibility", "resample", "Resampled", "split", "RawLog"]

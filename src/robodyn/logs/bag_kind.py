"""Which kind of bag a path is, decided by its content, not by its name.

A ROS 2 bag is a folder (holding ``metadata.yaml`` and its storage files) or one of its
storage files (``.db3``, ``.mcap``); a ROS 1 bag is a file that starts with the magic line
``#ROSBAG V2.0``. A ROS 2 folder named ``run.bag`` is a ROS 2 bag, and a ROS 1 bag is
known as one whatever its name.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

__all__ = ["ROS1_MAGIC", "bag_kind"]

#: The first bytes of every ROS 1 bag (format 2.0, the only one ROS 1 writes).
ROS1_MAGIC = b"#ROSBAG V2.0"
#: Storage files of rosbag2 that are read on their own.
ROS2_STORAGE_SUFFIXES = (".db3", ".mcap")


def _starts_with_ros1_magic(path: Path) -> bool:
    try:
        with open(path, "rb") as f:
            return f.read(len(ROS1_MAGIC)) == ROS1_MAGIC
    except OSError:
        return False


def bag_kind(path: str | os.PathLike[str]) -> Literal["ros2", "ros1"] | None:
    """``"ros2"`` for a ROS 2 bag, ``"ros1"`` for a ROS 1 bag, None for anything else.

    A folder is taken as a ROS 2 bag (its reader names what is missing if it has no
    ``metadata.yaml``); a file by its first bytes (ROS 1), or as a rosbag2 storage file by
    its suffix. Reads at most 12 bytes; a path that cannot be read is None.
    """
    p = Path(path)
    if p.is_dir():
        return "ros2"
    if not p.is_file():
        return None
    if _starts_with_ros1_magic(p):
        return "ros1"
    if p.suffix.lower() in ROS2_STORAGE_SUFFIXES:
        return "ros2"
    return None

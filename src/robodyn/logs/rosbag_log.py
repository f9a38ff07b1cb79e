"""ROS 2 bags: ``sensor_msgs/msg/JointState`` on one topic, joints by name (needs rosbags).

Units: ROS's (REP 103): position in rad, velocity in rad/s, effort in N·m, stamps in ns; out
t in s (from the first message), q in rad, q̇ in rad/s, τ in N·m. The velocity becomes the
measured ``qd`` where every message carries one per name (else none, and a note says so
if some did). ``degrees=True`` in :func:`robodyn.logs.load_log`
still applies to a bag whose driver publishes degrees.

Which bags. A rosbag2 directory (``metadata.yaml`` with sqlite3 ``.db3`` or ``.mcap``
files), or a single ``.db3`` or ``.mcap`` file, read with the pure-Python ``rosbags``
library (an optional dependency, ``pip install 'robodyn[logs]'``, imported when a bag is
read). ROS 1 ``.bag`` files are not read.

What is read.
- The topic: ``topic``, or else the one JointState topic of the bag (several: refused,
  listing them). An unknown topic is refused listing the topics found and their types.
- The joints, by name: ``joints`` in that order, or else the order of the first message.
  A message that lacks one of them (another joint group publishing on the same topic,
  a gripper say) or carries no effort for them is skipped and counted in the notes; when
  no message has them all, the message lists the joints asked for and the names found.
- Time: ``header.stamp``, the measurement time. If any message has a zero stamp (drivers
  that never set it), the bag's receive time is used for every message instead (mixing
  two clocks would make jumps), and a note says so. Messages are sorted by that time
  (a bag is in receive order; stamps of concurrent publishers can cross).

Speed: messages sharing the first message's layout (same names, same lengths: the usual
case) are decoded in blocks with NumPy (:mod:`robodyn.logs.jointstate_cdr`); others go
through rosbags' decoder (about 10 µs each). Memory: the output arrays plus a block of
:data:`BLOCK` raw messages.

Untrusted bags: ``metadata.yaml`` is size-checked before rosbags reads it, and a storage
file or link that resolves outside the bag directory is refused (robodyn opens no file
the user did not name). Whatever rosbags raises on a damaged bag becomes one line.
"""

from __future__ import annotations

import os
import sqlite3
import struct
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import DataError, RobodynError, SettingsError
from ..io.meta import clean_source, quote
from .jointstate_cdr import Layout, parse_layout
from .mapping import shown_names
from .table import MAX_SAMPLES, RawLog

__all__ = ["read_rosbag_log", "is_rosbag", "JOINT_STATE", "BLOCK"]

#: The message type read.
JOINT_STATE = "sensor_msgs/msg/JointState"
#: Raw messages decoded together (memory: about 300 bytes each for 6 joints).
BLOCK = 65536
#: Messages tried as the fast path's layout before every message goes through rosbags.
MAX_LAYOUT_TRIES = 8
#: Largest metadata.yaml read, bytes.
MAX_METADATA_BYTES = 16 * 2**20
_INSTALL = "pip install 'robodyn[logs]'"


def is_rosbag(path: Path) -> bool:
    """A rosbag2 directory (holding metadata.yaml) or a ``.db3``/``.mcap`` file."""
    return (path.is_dir() and (path / "metadata.yaml").is_file()) or path.suffix in (".db3", ".mcap")


def _errors() -> tuple[type[BaseException], ...]:
    from rosbags.rosbag2 import ReaderError  # deferred: rosbags, optional (robodyn[logs])

    return (ReaderError, OSError, ValueError, KeyError, IndexError, EOFError,
            struct.error, sqlite3.Error, UnicodeDecodeError)


def _check_directory(path: Path, source: str) -> None:
    meta = path / "metadata.yaml"
    if meta.stat().st_size > MAX_METADATA_BYTES:
        raise DataError(f"{source}: metadata.yaml is larger than {MAX_METADATA_BYTES >> 20} MiB; "
                        "fix: give a bag written by ros2 bag record or rosbags")
    root = path.resolve()
    for child in path.iterdir():
        if child.is_symlink() and root not in child.resolve().parents:
            raise DataError(f"{source}: {quote(child.name)} links outside the bag directory; fix: "
                            "copy the storage files into the bag directory")


class _Collector:
    """Growing output arrays (stamps, receive times, q, τ) for the selected joints."""

    def __init__(self, declared: int, n: int) -> None:
        size = max(16, min(declared, MAX_SAMPLES))
        self.stamp = np.empty(size, np.int64)
        self.received = np.empty(size, np.int64)
        self.seq = np.empty(size, np.int64)  # place in the bag's message order
        self.q = np.empty((size, n))
        self.tau = np.empty((size, n))
        self.qd = np.empty((size, n))  # NaN where a message carries no velocity
        self.count = 0

    def add(self, stamp: np.ndarray, received: np.ndarray, seq: np.ndarray, q: np.ndarray,
            tau: np.ndarray, qd: np.ndarray | None = None) -> None:
        m = len(stamp)
        if self.count + m > MAX_SAMPLES:
            raise DataError(f"more than {MAX_SAMPLES} messages")
        if self.count + m > len(self.stamp):
            size = max(2 * len(self.stamp), self.count + m)
            for name in ("stamp", "received", "seq", "q", "tau", "qd"):
                old = getattr(self, name)
                new = np.empty((size, *old.shape[1:]), old.dtype)
                new[: self.count] = old[: self.count]
                setattr(self, name, new)
        sl = slice(self.count, self.count + m)
        self.stamp[sl], self.received[sl], self.seq[sl] = stamp, received, seq
        self.q[sl], self.tau[sl] = q, tau
        self.qd[sl] = np.nan if qd is None else qd
        self.count += m


class _Decoder:
    """Turns blocks of raw messages into rows of the collector (fast path or rosbags')."""

    def __init__(self, typestore: Any, joints: list[str] | None, declared: int) -> None:
        self.typestore = typestore
        self.joints = joints
        self.declared = declared
        self.layout: Layout | None = None
        self.order: list[int] | None = None  # layout's index of each wanted joint
        self.out: _Collector | None = None
        self.names_seen: dict[str, None] = {}
        self.skipped = {"joints": 0, "effort": 0, "position": 0}
        self.tries = 0
        self.seen = 0  # messages passed to block() so far

    def _adopt(self, raw: bytes, msg: Any) -> None:
        """Use `raw`'s layout for the fast path if it agrees with rosbags' decoding of it."""
        self.tries += 1
        layout = parse_layout(raw)
        if layout is None or not set(self.joints) <= set(layout.names):  # type: ignore[arg-type]
            return
        stamp, pos, eff, ok = layout.decode([raw])
        if (ok[0] and list(layout.names) == list(msg.name)
                and np.array_equal(pos[0], msg.position, equal_nan=True)
                and np.array_equal(eff[0], msg.effort, equal_nan=True)
                and stamp[0] == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec):
            self.layout = layout
            self.order = [layout.names.index(j) for j in self.joints]  # type: ignore[union-attr]

    def _slow(self, raw: bytes, received: int, seq: int) -> None:
        msg = self.typestore.deserialize_cdr(raw, JOINT_STATE)
        names = list(msg.name)
        if self.out is None:  # the first message: the default joints and the output arrays
            self.joints = names if self.joints is None else self.joints
            self.out = _Collector(self.declared, len(self.joints))
        self.names_seen.update(dict.fromkeys(names[:64]))
        index = {name: i for i, name in enumerate(names)}
        if not all(j in index for j in self.joints):  # type: ignore[union-attr]
            self.skipped["joints"] += 1
            return
        if len(msg.position) != len(names):
            self.skipped["position"] += 1
            return
        if len(msg.effort) != len(names):
            self.skipped["effort"] += 1
            return
        if self.layout is None and self.tries < MAX_LAYOUT_TRIES:
            self._adopt(raw, msg)
        cols = [index[j] for j in self.joints]  # type: ignore[union-attr]
        stamp = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
        qd = np.asarray(msg.velocity, float)[cols][None] if len(msg.velocity) == len(names) else None
        self.out.add(np.array([stamp]), np.array([received]), np.array([seq]),  # type: ignore[union-attr]
                     np.asarray(msg.position, float)[cols][None], np.asarray(msg.effort, float)[cols][None], qd)

    def block(self, raws: list[bytes], received: list[int]) -> None:
        """Decode one block of raw messages (and their receive times, ns) into the output."""
        start = 0
        while self.layout is None and start < len(raws) and self.tries < MAX_LAYOUT_TRIES:
            self._slow(raws[start], received[start], self.seen)  # until one gives the fast layout
            start += 1
            self.seen += 1
        raws, received = raws[start:], received[start:]
        first, self.seen = self.seen, self.seen + len(raws)
        layout = self.layout
        fast: list[int] = []
        if layout is not None:
            lengths = np.fromiter(map(len, raws), np.int64, len(raws))
            fast = np.flatnonzero(lengths == layout.length).tolist()
        slow = set(range(len(raws)))
        if fast:
            chosen = [raws[i] for i in fast]
            stamp, pos, eff, ok = layout.decode(chosen)  # type: ignore[union-attr]
            vel = layout.decode_velocity(chosen)  # type: ignore[union-attr]
            rec = np.asarray(received, np.int64)[fast]
            seq = first + np.asarray(fast, np.int64)
            self.out.add(stamp[ok], rec[ok], seq[ok], pos[ok][:, self.order],  # type: ignore[union-attr]
                         eff[ok][:, self.order], None if vel is None else vel[ok][:, self.order])
            slow -= {fast[i] for i in np.flatnonzero(ok)}
        for i in sorted(slow):
            self._slow(raws[i], received[i], first + i)


def _pick_topic(topics: dict[str, Any], topic: str | None, source: str) -> str:
    items = list(topics.items())
    listed = ", ".join(f"{quote(name)} ({quote(info.msgtype)})" for name, info in items[:12])
    listed = (listed + (f", … ({len(items)} in all)" if len(items) > 12 else "")) or "none"
    if topic is None:
        states = [name for name, info in topics.items() if info.msgtype == JOINT_STATE]
        if len(states) != 1:
            what = "no JointState topic" if not states else f"{len(states)} JointState topics"
            raise DataError(f"{source}: the bag has {what} (topics found: {listed}); fix: "
                            + ("record sensor_msgs/msg/JointState" if not states else
                               "name the topic (topic=..., --topic)"))
        return states[0]
    if topic not in topics:
        raise DataError(f"{source}: no topic {quote(topic)} in the bag (topics found: {listed}); "
                        "fix: name one of the topics found")
    if topics[topic].msgtype != JOINT_STATE:
        raise DataError(f"{source}: topic {quote(topic)} has type {quote(topics[topic].msgtype)}, not "
                        f"{JOINT_STATE}; fix: name a JointState topic")
    return topic


def read_rosbag_log(path: str | os.PathLike[str], *, topic: str | None = None,
                    joints: list[str] | None = None) -> RawLog:
    """Read joint positions and efforts from a ROS 2 bag (see the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        A rosbag2 directory, or a ``.db3`` or ``.mcap`` file.
    topic : str, optional
        The JointState topic; default the bag's only one.
    joints : list of str, optional
        Joint names in the order wanted; default the first message's order.

    Returns
    -------
    RawLog
        ``t`` (N,) s from the first message, ``q`` (N, n) rad, ``tau`` (N, n) N·m; its notes
        say which clock was used and how many messages were skipped.

    Raises
    ------
    SettingsError
        rosbags is not installed (naming ``pip install 'robodyn[logs]'``); `joints` empty
        or repeated.
    DataError
        One line naming the bag: unreadable; unknown topic (listing topics); no message
        with every joint (listing both sets); no effort. A NaN or inf position or effort is kept
        here, its message dropped later (:mod:`robodyn.logs.repair`).
    """
    source = clean_source(path)
    try:
        from rosbags.rosbag2 import Reader  # deferred: rosbags, optional (robodyn[logs])
        from rosbags.typesys import Stores, get_typestore  # deferred: rosbags, optional (robodyn[logs])
    except ImportError:
        raise SettingsError(f"{source}: reading ROS 2 bags needs rosbags, which is not installed; "
                            f"fix: {_INSTALL}") from None
    joints = _check_joints(joints, source)
    p = _check_bag_path(Path(path), source)
    decoder = _Decoder(get_typestore(Stores.ROS2_HUMBLE), joints, 0)
    name = _decode(Reader, p, topic, decoder, source)
    out = decoder.out
    _check_decoded(decoder, name, source)
    wanted = decoder.joints or []
    n = out.count
    t, stamp, order, clock, notes = _time_order(out, decoder, name)
    q, tau, qd = out.q[:n][order], out.tau[:n][order], out.qd[:n][order]
    if not np.isfinite(qd).all():  # a velocity is used only where every message carries one
        if np.isfinite(qd).any():
            notes.append("some messages carry no velocity (or a non-finite one): the velocity is not used")
        qd = None
    columns = {"t": [clock], "q": [f"{j}.position" for j in wanted], "tau": [f"{j}.effort" for j in wanted]}
    if qd is not None:
        columns["qd"] = [f"{j}.velocity" for j in wanted]
    return RawLog(t=t, q=q, tau=tau, t0=float(stamp[0]) * 1e-9, columns=columns,
                  meta={"format": "rosbag2", "topic": name, "joints": wanted, "clock": clock,
                        "units": {"t": "ns", "q": "rad", "tau": "N.m", **({"qd": "rad/s"} if qd is not None else {})}},
                  notes=notes, qd=qd)


def _check_joints(joints: list[str] | None, source: str) -> list[str] | None:
    """The joint names asked for, as a list, refused if empty, repeated or not names."""
    if joints is not None:
        joints = list(joints)
        if not joints or len(set(joints)) != len(joints) or not all(isinstance(j, str) for j in joints):
            raise SettingsError(f"{source}: joints must be distinct joint names, got "
                                f"{shown_names([str(j) for j in joints])}; fix: name each joint once")
    return joints


def _check_bag_path(p: Path, source: str) -> Path:
    """``p`` if it is a bag file or a rosbag2 directory within the bounds."""
    if not p.exists():
        raise DataError(f"{source}: no such file or directory; fix: check the path")
    if p.is_dir():
        if not (p / "metadata.yaml").is_file():
            raise DataError(f"{source}: a directory without metadata.yaml, not a rosbag2 bag; fix: "
                            "give the bag directory, or its .db3 or .mcap file")
        _check_directory(p, source)
    return p


def _decode(Reader: Any, p: Path, topic: str | None, decoder: _Decoder, source: str) -> str:
    """Feed every message of the JointState topic to ``decoder``, in blocks; its name."""
    try:
        with Reader(p) as reader:
            name = _pick_topic(reader.topics, topic, source)
            connections = [c for c in reader.connections if c.topic == name]
            decoder.declared = sum(int(c.msgcount or 0) for c in connections)
            raws: list[bytes] = []
            received: list[int] = []
            for _, stamp, raw in reader.messages(connections=connections):
                raws.append(raw if isinstance(raw, bytes) else bytes(raw))
                received.append(stamp)
                if len(raws) == BLOCK:
                    decoder.block(raws, received)
                    raws, received = [], []
            if raws:
                decoder.block(raws, received)
    except RobodynError as exc:
        raise type(exc)(str(exc) if str(exc).startswith(source) else f"{source}: {exc}; fix: split "
                        "the bag") from None
    except _errors() as exc:
        raise DataError(f"{source}: not a readable ROS 2 bag ({type(exc).__name__}: "
                        f"{quote(str(exc), 80)}); fix: give a rosbag2 directory, .db3 or .mcap "
                        "file, undamaged") from None
    return name


def _check_decoded(decoder: _Decoder, name: str, source: str) -> None:
    """Refuse a topic without messages, or whose messages all lacked a joint, a position or an effort."""
    out = decoder.out
    if out is None:
        raise DataError(f"{source}: topic {quote(name)} holds no messages; fix: record the joint "
                        "states, or name another topic")
    wanted = decoder.joints or []
    if out.count == 0:
        skipped = decoder.skipped
        if skipped["joints"] and not (skipped["effort"] or skipped["position"]):
            missing = [j for j in wanted if j not in decoder.names_seen]
            raise DataError(f"{source}: no message on {quote(name)} has every joint asked for; "
                            f"missing {shown_names(missing)} (asked: {shown_names(wanted)}; names "
                            f"found: {shown_names(list(decoder.names_seen))}); fix: name joints "
                            "that the topic publishes")
        what = "effort" if skipped["effort"] else "position"
        raise DataError(f"{source}: the JointState messages on {quote(name)} carry no {what} values "
                        f"for the joints; fix: record a topic whose messages fill {what} "
                        "(one value per name)")


def _time_order(out: Any, decoder: _Decoder,
                name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, str, list[str]]:
    """t (N,) s from the first message, the sorted stamps (ns), the messages' order, the
    clock used (header stamps, or the receive time where one is zero) and the notes."""
    n = out.count
    stamp, received = out.stamp[:n], out.received[:n]
    notes = []
    clock = "header.stamp"
    zero = int(np.count_nonzero(stamp == 0))
    if zero:
        clock = "receive time"
        notes.append(f"{zero} of {n} messages have a zero header stamp: the bag's receive time is "
                     "used for every message instead")
        stamp = received
    in_bag = np.argsort(out.seq[:n], kind="stable")
    stamp, received = stamp[in_bag], received[in_bag]
    order = in_bag[np.argsort(stamp, kind="stable")]
    crossed = int(np.count_nonzero(np.diff(stamp) < 0))
    if crossed:
        notes.append(f"{crossed} messages were out of time order in the bag and were sorted by {clock}")
    for key, text in (("joints", "lacked one of the joints"), ("position", "had no position for "
                      "every name"), ("effort", "had no effort for every name")):
        if decoder.skipped[key]:
            notes.append(f"{decoder.skipped[key]} messages on {quote(name)} {text} and were skipped")
    stamp = np.sort(stamp, kind="stable")
    t = (stamp - stamp[0]).astype(np.float64) * 1e-9
    return t, stamp, order, clock, notes

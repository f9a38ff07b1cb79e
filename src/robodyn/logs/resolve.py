"""A column mapping applied to one table's header: :func:`resolve_columns` → :class:`ResolvedColumns`.

Units: none here (indices and names); the factors to SI come from the mapping.

Patterns. ``{i}`` numbers the joints 1 … n, ``{i0}`` 0 … n−1, and ``{name}`` names them:
``q={name}_position`` with the joints' names given (``joints=``, ``--joints``) reads
``<joint>_position`` for each, in that order; without them it takes every column that
matches, in the header's order. The other roles' ``{name}`` patterns use the same joints.

Efforts on some joints. ``effort_joints`` (names of the joints, or 1-based numbers) says
which joints have a torque column: τ is then read for those only (a ``{name}`` or ``{i}``
pattern is filled in for them, a list names their columns) and the loader fills the other
joints' τ with 0.0. Without it, q and τ must have the same number of joints.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import DataError, SettingsError
from ..io.meta import clean_source, quote

__all__ = ["MissingColumnError", "ResolvedColumns", "effort_indices", "placeholder", "resolve_columns", "shown_names", "NAME", "MAX_JOINTS",
           "SHOWN_NAMES"]

#: The placeholder for a joint's name.
NAME = "{name}"
#: Most joints a mapping may have.
MAX_JOINTS = 64
#: Most column names listed in a message.
SHOWN_NAMES = 12
_EXAMPLE = "t=time,q=joint{i}_pos,tau=joint{i}_effort (units: t=time:ms, q=...:deg)"


def shown_names(names: Sequence[str], limit: int = SHOWN_NAMES) -> str:
    """Up to `limit` names, each escaped and cut by :func:`quote`, and how many in all."""
    shown = ", ".join(quote(name) for name in names[:limit])
    if len(names) > limit:
        shown += f", … ({len(names)} in all)"
    return shown or "none"


@dataclass(frozen=True)
class ResolvedColumns:
    """A mapping applied to one table: the column indices and names of t, q, τ (and q̇).

    ``t`` is one index (None where the mapping names no time column); ``q`` n indices in joint order; ``tau`` one index per joint with an
    effort (``effort`` lists those joints, 0-based: all n unless the mapping was resolved
    with ``effort_joints``); ``qd`` n indices or None; ``names`` maps each role to the
    header names used (for messages and meta); ``factors`` each role to its unit factor to
    SI; ``joints`` the joints' names where known (``{name}`` or ``joints=``).
    """

    t: int | None
    q: tuple[int, ...]
    tau: tuple[int, ...]
    names: dict[str, tuple[str, ...]]
    factors: dict[str, float]
    qd: tuple[int, ...] | None = None
    effort: tuple[int, ...] | None = None
    joints: tuple[str, ...] | None = None

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.q)

    @property
    def effort_joints(self) -> tuple[int, ...]:
        """The 0-based joints with a torque column."""
        return tuple(range(self.n)) if self.effort is None else self.effort

    @property
    def indices(self) -> tuple[int, ...]:
        """Every mapped column: t first (if mapped), then q, then τ, then q̇ (if mapped)."""
        return (*(() if self.t is None else (self.t,)), *self.q, *self.tau, *(self.qd or ()))


def placeholder(pattern: str) -> tuple[str, int] | None:
    """``("{i}", 1)``, ``("{i0}", 0)`` or ``("{name}", -1)`` if `pattern` holds one, else None."""
    found = [(p, s) for p, s in (("{i}", 1), ("{i0}", 0), (NAME, -1)) if p in pattern]
    if not found:
        return None
    if len(found) > 1 or pattern.count(found[0][0]) > 1:
        raise SettingsError(f"mapping: pattern {quote(pattern)} holds more than one placeholder; "
                            "fix: use one {i} (joints 1..n), one {i0} (joints 0..n-1) or one {name}")
    return found[0]


def effort_indices(effort_joints: Sequence[str | int], labels: Sequence[str], src: str) -> tuple[int, ...]:
    """0-based indices of the joints named (by label, or 1-based number), sorted."""
    out = set()
    for item in effort_joints:
        text = str(item).strip()
        if text in labels:
            out.add(list(labels).index(text))
        elif text.isdigit() and 1 <= int(text) <= len(labels):
            out.add(int(text) - 1)
        else:
            raise SettingsError(f"{src}: effort joint {quote(text)} is not one of the log's joints "
                                f"({shown_names(list(labels))}); fix: name joints of the mapping's q "
                                "columns (or give their 1-based numbers)")
    if not out:
        raise SettingsError(f"{src}: no effort joints named; fix: name at least one joint, or leave the "
                            "option out (efforts on every joint)")
    return tuple(sorted(out))


def resolve_columns(mapping: Any, names: Sequence[str], *, source: str, factors: dict[str, float],
                    default: bool = False, joints: Sequence[str] | None = None,
                    effort_joints: Sequence[str | int] | None = None) -> ResolvedColumns:
    """Apply a :class:`~robodyn.logs.mapping.ColumnMapping` to a header (see its ``resolve``
    and the module docstring); ``factors`` are its unit factors per role, ``default`` says
    it is robodyn's own header (for the advice)."""
    src = clean_source(source)
    header = _Header(mapping, names, src, default, joints)
    t = None if mapping.t is None else header.index(mapping.t, "t")
    q_names = header.columns("q")
    n = len(q_names)
    if joints is not None and len(joints) != n:
        raise SettingsError(f"{src}: {len(joints)} joints are named but the mapping's q has {n} columns; "
                            "fix: name the joints in a q={name}_... pattern, or drop the joint names")
    joint_labels = list(header.labels) if header.labels is not None else q_names
    effort = None if effort_joints is None else effort_indices(effort_joints, joint_labels, src)
    tau_names = _tau_names(mapping, header.columns, effort, n, header.labels, src)
    missing = [j for j, name in enumerate(tau_names) if name not in header.where]
    if effort is None and missing and len(missing) < n:
        have = [joint_labels[j] for j in range(n) if j not in missing]
        raise DataError(f"{src}: the log has tau columns for {n - len(missing)} of the {n} joints (no "
                        f"{quote(tau_names[missing[0]])}); fix: name the joints whose effort is recorded, "
                        f"--effort-joints {','.join(have)} (effort_joints=)")
    qd_names = header.columns("qd") if mapping.qd is not None else None
    if qd_names is not None and len(qd_names) != n:
        raise DataError(f"{src}: the mapping gives {n} q columns but {len(qd_names)} qd columns; fix: map "
                        "one velocity column per joint position column")
    q = tuple(header.index(name, "q") for name in q_names)
    tau = tuple(header.index(name, "tau") for name in tau_names)
    qd = None if qd_names is None else tuple(header.index(name, "qd") for name in qd_names)
    _check_roles(names, (("t", () if t is None else (t,)), ("q", q), ("tau", tau), ("qd", qd or ())), src)
    shown = {"t": () if t is None else (mapping.t,), "q": tuple(q_names), "tau": tuple(tau_names)}
    if qd_names is not None:
        shown["qd"] = tuple(qd_names)
    return ResolvedColumns(t=t, q=q, tau=tau, names=shown, qd=qd, effort=effort,
                           factors=factors,
                           joints=None if header.labels is None else tuple(header.labels))


def _check_roles(names: Sequence[str], roles: tuple[tuple[str, tuple[int, ...]], ...], src: str) -> None:
    """Refuse a column mapped to two roles."""
    used: dict[int, str] = {}
    for role, cols in roles:
        for j in cols:
            if j in used:
                raise DataError(f"{src}: column {quote(names[j])} is mapped twice ({used[j]} and "
                                f"{role}); fix: give each column one role")
            used[j] = role


class MissingColumnError(DataError):
    """A column the mapping names is not in the log's header; ``column`` is its name."""

    def __init__(self, message: str, column: str):
        super().__init__(message)
        self.column = column


class _Header:
    """A log's header as a mapping reads it: where each name stands, and the joints a
    ``{name}`` pattern found (``labels``; the names given, if any)."""

    def __init__(self, mapping: Any, names: Sequence[str], src: str, default: bool,
                 joints: Sequence[str] | None) -> None:
        self.mapping, self.names, self.src = mapping, names, src
        self.where: dict[str, list[int]] = {}
        for j, name in enumerate(names):
            self.where.setdefault(name, []).append(j)
        self.found = shown_names(list(names))
        self.hint = ("give a mapping naming the log's columns, e.g. " + _EXAMPLE if default
                     else "correct the mapping to the log's column names")
        self.labels: list[str] | None = list(joints) if joints is not None else None

    def index(self, name: str, role: str) -> int:
        if name not in self.where:
            raise MissingColumnError(f"{self.src}: the mapping's {role} column {quote(name)} is not in the log "
                                     f"(columns found: {self.found}); fix: {self.hint}", name)
        if len(self.where[name]) > 1:
            a, b = self.where[name][:2]
            raise DataError(f"{self.src}: column {quote(name)} appears twice in the header (columns "
                            f"{a + 1} and {b + 1}); fix: rename one, or map the other")
        return self.where[name][0]

    def numbered(self, role: str, spec: str, holder: str, start: int) -> list[str]:
        head, tail = spec.split(holder)
        digits = "0|[1-9][0-9]*" if start == 0 else "[1-9][0-9]*"
        rx = re.compile(re.escape(head) + f"({digits})" + re.escape(tail))
        ks = {int(m.group(1)): name for name in self.names if (m := rx.fullmatch(name))}
        if not ks:
            raise DataError(f"{self.src}: the mapping {role}={quote(spec)} matches no column (columns "
                            f"found: {self.found}); fix: {self.hint}")
        last = start + self.mapping.n - 1 if self.mapping.n is not None else max(ks)
        if last - start + 1 > MAX_JOINTS:
            raise DataError(f"{self.src}: the mapping {role}={quote(spec)} finds joint {last}, more "
                            f"than {MAX_JOINTS} joints; fix: give n= or list the columns")
        gaps = [k for k in range(start, last + 1) if k not in ks]
        if gaps:
            want = head + str(gaps[0]) + tail
            matched = shown_names([ks[k] for k in sorted(ks)])
            raise DataError(f"{self.src}: the mapping {role}={quote(spec)} has no column {quote(want)} "
                            f"for joint {gaps[0]} (found: {matched}); fix: add the column, or "
                            "list the columns explicitly (q=a|b|c) or give n=")
        return [ks[k] for k in range(start, last + 1)]

    def named(self, role: str, spec: str) -> list[str]:
        head, tail = spec.split(NAME)
        if self.labels is None:  # the joints are the columns that match, in the header's order
            rx = re.compile(re.escape(head) + "(.+)" + re.escape(tail))
            self.labels = [m.group(1) for name in self.names if (m := rx.fullmatch(name))]
            if not self.labels:
                raise DataError(f"{self.src}: the mapping {role}={quote(spec)} matches no column (columns "
                                f"found: {self.found}); fix: {self.hint}")
            if len(self.labels) > MAX_JOINTS:
                raise DataError(f"{self.src}: the mapping {role}={quote(spec)} matches {len(self.labels)} columns, "
                                f"more than {MAX_JOINTS} joints; fix: name the joints (--joints)")
        return [head + label + tail for label in self.labels]

    def columns(self, role: str) -> list[str]:
        spec = getattr(self.mapping, role)
        if not isinstance(spec, str):
            return list(spec)
        holder, start = placeholder(spec)  # type: ignore[misc]
        return self.named(role, spec) if holder == NAME else self.numbered(role, spec, holder, start)


def _tau_names(mapping: Any, columns, effort: tuple[int, ...] | None, n: int,
               labels: list[str] | None, src: str) -> list[str]:
    """The τ columns: one per joint, or one per effort joint."""
    spec = mapping.tau
    if effort is None:
        tau_names = columns("tau")
        if len(tau_names) != n:
            raise DataError(f"{src}: the mapping gives {n} q columns but {len(tau_names)} tau columns; fix: "
                            "map one torque column per joint position column, or name the joints whose "
                            "effort is recorded (--effort-joints, effort_joints=)")
        return tau_names
    if not isinstance(spec, str):
        if len(spec) == n:
            return [spec[j] for j in effort]
        if len(spec) == len(effort):
            return list(spec)
        raise DataError(f"{src}: the mapping lists {len(spec)} tau columns for {len(effort)} effort joints "
                        f"of {n}; fix: list one torque column per effort joint")
    holder, start = placeholder(spec)  # type: ignore[misc]
    head, tail = spec.split(holder)
    if holder == NAME:
        if labels is None:
            raise SettingsError(f"{src}: tau={quote(spec)} names the joints but q does not; fix: use "
                                "q={name}_... too, or name the joints (--joints)")
        return [head + labels[j] + tail for j in effort]
    return [head + str(j + start) + tail for j in effort]

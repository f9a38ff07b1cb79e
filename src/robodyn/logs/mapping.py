"""Which columns of a log are t, q and τ, and in which units: :class:`ColumnMapping`.

Units: the mapping converts to SI and radians: t to s, q to rad, τ to N·m.

A log from your own robot names its columns as its logger likes (``time``,
``joint1_pos``, ``joint1_effort``, ...). A mapping says which are which. Two forms:

**Text** (a command-line option)::

    t=time:ms,q=joint{i}_pos:deg,tau=joint{i}_effort
    t=stamp,q=a|b|c,tau=ea|eb|ec
    t=time,q=joint{i}_pos,tau=joint{i}_effort,n=6

Entries are separated by ``,``; each is ``role=columns[:unit]`` with role ``t``, ``q`` or
``tau``, or ``n=<joints>``. Columns are either one pattern holding ``{i}`` (joints
numbered 1, 2, …, n) or ``{i0}`` (numbered 0, 1, …, n−1), or an explicit list of names
in joint order separated by ``|``. Spaces around names are ignored. In the text form a
column name cannot hold ``,`` ``|`` ``=`` or ``:``: use a mapping file for such names.

**JSON file** (``mapping.json``; JSON because robodyn already reads JSON from untrusted
files with size and depth limits, :func:`robodyn.io.meta.parse_json_object`)::

    {"t": "time", "q": "joint{i}_pos", "tau": ["e1", "e2", "e3"],
     "units": {"t": "ms", "q": "deg", "tau": "N.m"}, "n": 3}

Names in the file are literal (any characters); units only under ``"units"``. Unknown
keys are refused, so a typo (``"unit"``) does not pass silently.

Units (:data:`UNITS`): t ``s`` (default), ``ms``, ``us`` (or ``µs``), ``ns``; q ``rad``
(default), ``deg``; tau ``N.m`` (default; also ``Nm``, ``N·m``), ``mN.m``.

Number of joints. A pattern matches the columns ``prefix<k>suffix`` for k = 1, 2, …
(without leading zeros); without ``n`` the joints are 1 … the largest k found, and every
k in between must be there (a gap is named: ``joint3_pos`` missing). With ``n`` the
joints are 1 … n and larger k are ignored. q and τ must have the same number of joints.

The default, :data:`DEFAULT_MAPPING`, is robodyn's own header ``t,q{i},tau{i}`` in SI.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import DataError, SettingsError
from ..io.meta import clean_source, parse_json_object, quote

__all__ = ["ColumnMapping", "ResolvedColumns", "DEFAULT_MAPPING", "UNITS", "ROLES",
           "as_mapping", "shown_names", "MAX_MAPPING_BYTES"]

#: The roles a column can have.
ROLES = ("t", "q", "tau")
#: Unit name -> factor to SI (s, rad, N·m), per role.
UNITS: dict[str, dict[str, float]] = {
    "t": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9},
    "q": {"rad": 1.0, "deg": math.pi / 180.0},
    "tau": {"N.m": 1.0, "Nm": 1.0, "N·m": 1.0, "mN.m": 1e-3},
}
_SI = {"t": "s", "q": "rad", "tau": "N.m"}
#: Largest mapping file read, bytes.
MAX_MAPPING_BYTES = 64 * 1024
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
    """A mapping applied to one table: the column indices and names of t, q and τ.

    ``t`` is one index, ``q`` and ``tau`` n indices each in joint order; ``names`` maps
    each role to the header names used (for messages and meta); ``factors`` maps each role
    to its unit factor to SI.
    """

    t: int
    q: tuple[int, ...]
    tau: tuple[int, ...]
    names: dict[str, tuple[str, ...]]
    factors: dict[str, float]

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.q)

    @property
    def indices(self) -> tuple[int, ...]:
        """Every mapped column, t first, then q, then τ."""
        return (self.t, *self.q, *self.tau)


def _placeholder(pattern: str) -> tuple[str, int] | None:
    """``("{i}", 1)`` or ``("{i0}", 0)`` if `pattern` holds one placeholder, else None."""
    found = [(p, s) for p, s in (("{i}", 1), ("{i0}", 0)) if p in pattern]
    if not found:
        return None
    if len(found) > 1 or pattern.count(found[0][0]) > 1:
        raise SettingsError(f"mapping: pattern {quote(pattern)} holds more than one placeholder; "
                            "fix: use one {i} (joints 1..n) or one {i0} (joints 0..n-1)")
    return found[0]


@dataclass(frozen=True)
class ColumnMapping:
    """Which columns of a table are t, q and τ, and their units (see the module docstring).

    Parameters
    ----------
    t : str
        Name of the time column.
    q, tau : str or sequence of str
        A pattern with ``{i}`` (joints 1 … n) or ``{i0}`` (0 … n−1), or the column names in
        joint order (a single name without a placeholder is a one-joint list).
    units : dict, optional
        ``{"t": "ms", "q": "deg", "tau": "N.m"}``; missing roles are SI (s, rad, N·m).
    n : int, optional
        Number of joints for patterns; default: as many as the columns show.

    Raises
    ------
    SettingsError
        Unknown role or unit, empty names, n outside 1 … 64, more than one placeholder.
    """

    t: str = "t"
    q: str | tuple[str, ...] = "q{i}"
    tau: str | tuple[str, ...] = "tau{i}"
    units: Mapping[str, str] = field(default_factory=dict)
    n: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.t, str) or not self.t.strip():
            raise SettingsError(f"mapping: t must be one column name, got {quote(self.t)}; "
                                f"fix: e.g. {_EXAMPLE}")
        object.__setattr__(self, "t", self.t.strip())
        for role in ("q", "tau"):
            value = getattr(self, role)
            if isinstance(value, str):
                value = value.strip()
                if _placeholder(value) is None:
                    value = (value,)
            else:
                if isinstance(value, (bytes, Mapping)) or not isinstance(value, Sequence):
                    raise SettingsError(f"mapping: {role} must be a pattern or a list of column "
                                        f"names, got {type(value).__name__}; fix: e.g. {_EXAMPLE}")
                value = tuple(value)
                if not value or not all(isinstance(v, str) and v.strip() for v in value):
                    raise SettingsError(f"mapping: {role} lists an empty or non-text column name; "
                                        "fix: give every column's name")
                if len(value) > MAX_JOINTS:
                    raise SettingsError(f"mapping: {role} lists {len(value)} columns, more than "
                                        f"{MAX_JOINTS} joints; fix: map at most {MAX_JOINTS}")
                value = tuple(v.strip() for v in value)
            if isinstance(value, str) and not value:
                raise SettingsError(f"mapping: {role} is empty; fix: e.g. {_EXAMPLE}")
            object.__setattr__(self, role, value)
        if not isinstance(self.units, Mapping):
            raise SettingsError("mapping: units must be a dict like {'q': 'deg'}; fix: name a "
                                "unit per role t, q, tau")
        units = dict(self.units)
        for role, unit in units.items():
            if role not in UNITS:
                raise SettingsError(f"mapping: units for unknown role {quote(role)}; fix: give "
                                    "units for t, q or tau only")
            if unit not in UNITS[role]:
                raise SettingsError(f"mapping: unknown unit {quote(unit)} for {role}; fix: use one "
                                    f"of {', '.join(UNITS[role])}")
        object.__setattr__(self, "units", units)
        if self.n is not None and (isinstance(self.n, bool) or not isinstance(self.n, int)
                                   or not 1 <= self.n <= MAX_JOINTS):
            raise SettingsError(f"mapping: n = {quote(self.n)} is not a number of joints 1 … "
                                f"{MAX_JOINTS}; fix: give n as an integer or leave it out")

    # ----------------------------------------------------------------- construction
    @classmethod
    def parse(cls, text: str, *, source: str = "--columns") -> ColumnMapping:
        """A mapping from the text form ``t=time:ms,q=joint{i}_pos:deg,tau=...``."""
        def bad(problem: str) -> SettingsError:
            return SettingsError(f"{clean_source(source)}: {problem}; fix: write it like {_EXAMPLE}")

        if not isinstance(text, str) or len(text) > MAX_MAPPING_BYTES:
            raise bad("the mapping is not text or is too long")
        fields: dict[str, Any] = {}
        units: dict[str, str] = {}
        for entry in text.split(","):
            if not entry.strip():
                continue
            key, eq, value = entry.partition("=")
            key = key.strip()
            if not eq:
                raise bad(f"entry {quote(entry.strip())} has no '='")
            if key in fields:
                raise bad(f"{quote(key)} is given twice")
            if key == "n":
                if not value.strip().isdigit():
                    raise bad(f"n = {quote(value.strip())} is not a whole number")
                fields["n"] = int(value.strip())
                continue
            if key not in ROLES:
                raise bad(f"unknown role {quote(key)} (roles: t, q, tau, n)")
            columns, colon, unit = value.partition(":")
            if colon:
                units[key] = unit.strip()
            names = [name.strip() for name in columns.split("|")]
            if not all(names):
                raise bad(f"{key} has an empty column name")
            fields[key] = names[0] if len(names) == 1 else tuple(names)
        for role in ROLES:
            if role not in fields:
                raise bad(f"no {role}= entry")
        if isinstance(fields["t"], tuple):
            raise bad("t must name one column")
        return cls(units=units, **fields)

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], *, source: str = "<mapping>") -> ColumnMapping:
        """A mapping from a parsed JSON object (the file form; see the module docstring)."""
        allowed = {"t", "q", "tau", "units", "n"}
        unknown = [k for k in doc if k not in allowed]
        if unknown:
            raise SettingsError(f"{clean_source(source)}: unknown key {quote(unknown[0])}; fix: use "
                                "only the keys t, q, tau, units and n")
        missing = [k for k in ROLES if k not in doc]
        if missing:
            raise SettingsError(f"{clean_source(source)}: no {quote(missing[0])} key; fix: name the "
                                "columns of t, q and tau")
        units = doc.get("units") or {}
        if not isinstance(units, Mapping) or not all(isinstance(v, str) for v in units.values()):
            raise SettingsError(f"{clean_source(source)}: 'units' must be an object of unit names "
                                "like {\"q\": \"deg\"}; fix: write it so")
        try:
            return cls(t=doc["t"], q=doc["q"], tau=doc["tau"], units=units, n=doc.get("n"))
        except SettingsError as exc:
            raise SettingsError(str(exc).replace("mapping:", f"{clean_source(source)}:", 1)) from None

    @classmethod
    def from_file(cls, path: str | os.PathLike[str]) -> ColumnMapping:
        """A mapping from a JSON file (at most :data:`MAX_MAPPING_BYTES`)."""
        source = clean_source(path)
        try:
            with open(path, "rb") as f:
                raw = f.read(MAX_MAPPING_BYTES + 1)
        except OSError as exc:
            raise SettingsError(f"{source}: cannot read the mapping file ({exc.strerror or exc}); "
                                "fix: check the path") from None
        if len(raw) > MAX_MAPPING_BYTES:
            raise SettingsError(f"{source}: the mapping file is larger than {MAX_MAPPING_BYTES} "
                                "bytes; fix: keep it to the t, q, tau, units and n keys")
        doc = parse_json_object(raw, source=source, where="the mapping", error=SettingsError,
                                max_bytes=MAX_MAPPING_BYTES,
                                fix='write one JSON object like {"t": "time", "q": "joint{i}_pos", '
                                    '"tau": "joint{i}_effort"}')
        return cls.from_dict(doc, source=source)

    # ----------------------------------------------------------------------- use
    def factor(self, role: str) -> float:
        """The factor that turns `role`'s values into SI (s, rad, N·m)."""
        return UNITS[role][self.units.get(role, _SI[role])]

    def unit(self, role: str) -> str:
        """The unit of `role` in the log (SI if not given)."""
        return self.units.get(role, _SI[role])

    def with_q_unit(self, unit: str) -> ColumnMapping:
        """The same mapping with q in `unit` (``"deg"`` for ``degrees=True``)."""
        return ColumnMapping(t=self.t, q=self.q, tau=self.tau, units={**self.units, "q": unit}, n=self.n)

    def describe(self) -> dict[str, Any]:
        """JSON-ready form (the file form), as recorded in a dataset's meta."""
        out: dict[str, Any] = {role: getattr(self, role) if isinstance(getattr(self, role), str)
                               else list(getattr(self, role)) for role in ROLES}
        out["units"] = {role: self.unit(role) for role in ROLES}
        if self.n is not None:
            out["n"] = self.n
        return out

    def resolve(self, names: Sequence[str], *, source: str) -> ResolvedColumns:
        """Apply the mapping to a header: the indices of t, q and τ.

        Parameters
        ----------
        names : sequence of str
            The table's column names, in order.
        source : str
            The file, for messages.

        Raises
        ------
        DataError
            One line: a mapped column not in the table (listing the columns found), a
            pattern matching nothing, a gap in the joints (``joint3_pos`` missing), a
            mapped name found twice in the header, q and τ with different n, one column
            given two roles.
        """
        src = clean_source(source)
        where: dict[str, list[int]] = {}
        for j, name in enumerate(names):
            where.setdefault(name, []).append(j)
        found = shown_names(list(names))
        hint = ("give a mapping naming the log's columns, e.g. " + _EXAMPLE if self == DEFAULT_MAPPING
                else "correct the mapping to the log's column names")

        def index(name: str, role: str) -> int:
            if name not in where:
                raise DataError(f"{src}: the mapping's {role} column {quote(name)} is not in the log "
                                f"(columns found: {found}); fix: {hint}")
            if len(where[name]) > 1:
                a, b = where[name][:2]
                raise DataError(f"{src}: column {quote(name)} appears twice in the header (columns "
                                f"{a + 1} and {b + 1}); fix: rename one, or map the other")
            return where[name][0]

        def joints(role: str) -> list[str]:
            spec = getattr(self, role)
            if not isinstance(spec, str):
                return list(spec)
            holder, start = _placeholder(spec)  # type: ignore[misc]
            head, tail = spec.split(holder)
            digits = "0|[1-9][0-9]*" if start == 0 else "[1-9][0-9]*"
            rx = re.compile(re.escape(head) + f"({digits})" + re.escape(tail))
            ks = {int(m.group(1)): name for name in names if (m := rx.fullmatch(name))}
            if not ks:
                raise DataError(f"{src}: the mapping {role}={quote(spec)} matches no column (columns "
                                f"found: {found}); fix: {hint}")
            last = start + self.n - 1 if self.n is not None else max(ks)
            if last - start + 1 > MAX_JOINTS:
                raise DataError(f"{src}: the mapping {role}={quote(spec)} finds joint {last}, more "
                                f"than {MAX_JOINTS} joints; fix: give n= or list the columns")
            gaps = [k for k in range(start, last + 1) if k not in ks]
            if gaps:
                want = head + str(gaps[0]) + tail
                matched = shown_names([ks[k] for k in sorted(ks)])
                raise DataError(f"{src}: the mapping {role}={quote(spec)} has no column {quote(want)} "
                                f"for joint {gaps[0]} (found: {matched}); fix: add the column, or "
                                "list the columns explicitly (q=a|b|c) or give n=")
            return [ks[k] for k in range(start, last + 1)]

        t = index(self.t, "t")
        q_names, tau_names = joints("q"), joints("tau")
        if len(q_names) != len(tau_names):
            raise DataError(f"{src}: the mapping gives {len(q_names)} q columns but {len(tau_names)} "
                            "tau columns; fix: map one torque column per joint position column")
        q = tuple(index(name, "q") for name in q_names)
        tau = tuple(index(name, "tau") for name in tau_names)
        used: dict[int, str] = {}
        for role, cols in (("t", (t,)), ("q", q), ("tau", tau)):
            for j in cols:
                if j in used:
                    raise DataError(f"{src}: column {quote(names[j])} is mapped twice ({used[j]} and "
                                    f"{role}); fix: give each column one role")
                used[j] = role
        return ResolvedColumns(
            t=t, q=q, tau=tau,
            names={"t": (self.t,), "q": tuple(q_names), "tau": tuple(tau_names)},
            factors={role: self.factor(role) for role in ROLES})


#: robodyn's own CSV header: ``t,q1..qn,tau1..taun`` in SI.
DEFAULT_MAPPING = ColumnMapping()


def as_mapping(spec: ColumnMapping | Mapping[str, Any] | str | os.PathLike[str] | None) -> ColumnMapping:
    """A :class:`ColumnMapping` from what a caller gives.

    None is :data:`DEFAULT_MAPPING`; a dict is the file form; a string holding ``=`` is the
    text form; any other string or path is a JSON mapping file.
    """
    if spec is None:
        return DEFAULT_MAPPING
    if isinstance(spec, ColumnMapping):
        return spec
    if isinstance(spec, Mapping):
        return ColumnMapping.from_dict(spec)
    if isinstance(spec, str) and "=" in spec:
        return ColumnMapping.parse(spec)
    if isinstance(spec, (str, os.PathLike)):
        return ColumnMapping.from_file(Path(spec))
    raise SettingsError(f"mapping: expected text, a dict or a JSON file, got {type(spec).__name__}; "
                        f"fix: e.g. {_EXAMPLE}")

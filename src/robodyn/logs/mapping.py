"""Which columns of a log are t, q, τ (and q̇), and in which units: :class:`ColumnMapping`.

Units: the mapping converts to SI and radians: t to s, q to rad, τ to N·m, q̇ to rad/s.

A log from your own robot names its columns as its logger likes (``time``,
``joint1_pos``, ``joint1_effort``, ...). A mapping says which are which. Two forms:

**Text** (a command-line option)::

    t=time:ms,q=joint{i}_pos:deg,tau=joint{i}_effort
    t=stamp,q=a|b|c,tau=ea|eb|ec
    t=time,q=joint{i}_pos,tau=joint{i}_effort,n=6
    t=t,q={name}_position,qd={name}_velocity,tau={name}_effort

Entries are separated by ``,``; each is ``role=columns[:unit]`` with role ``t``, ``q``,
``tau`` or the optional ``qd`` (the measured velocity), or ``n=<joints>``. A log without a
time column leaves ``t`` out and gives the rows' period instead (``sample_period=`` of
:func:`robodyn.logs.load_log`, ``--sample-period``). Columns are
either one pattern holding ``{i}`` (joints numbered 1, 2, …, n), ``{i0}`` (numbered 0, 1,
…, n−1) or ``{name}`` (the joints' names: those given with ``joints=`` / ``--joints``,
in that order, or else every column the q pattern matches, in the header's order), or an
explicit list of names in joint order separated by ``|``. Spaces around names are ignored. In the text form a
column name cannot hold ``,`` ``|`` ``=`` or ``:``: use a mapping file for such names.

**JSON file** (``mapping.json``; JSON because robodyn already reads JSON from untrusted
files with size and depth limits, :func:`robodyn.io.meta.parse_json_object`)::

    {"t": "time", "q": "joint{i}_pos", "tau": ["e1", "e2", "e3"],
     "units": {"t": "ms", "q": "deg", "tau": "N.m"}, "n": 3}

Names in the file are literal (any characters); units only under ``"units"``. Unknown
keys are refused, so a typo (``"unit"``) does not pass silently.

Units (:data:`UNITS`): t ``s`` (default), ``ms``, ``us`` (or ``µs``), ``ns``; q ``rad``
(default), ``deg``; tau ``N.m`` (default; also ``Nm``, ``N·m``), ``mN.m``; qd ``rad/s``
(default), ``deg/s``.

Number of joints. A pattern matches the columns ``prefix<k>suffix`` for k = 1, 2, …
(without leading zeros); without ``n`` the joints are 1 … the largest k found, and every
k in between must be there (a gap is named: ``joint3_pos`` missing). With ``n`` the
joints are 1 … n and larger k are ignored. q and τ must have the same number of joints,
unless the joints whose effort is recorded are named (``effort_joints=``,
``--effort-joints``; :mod:`robodyn.logs.resolve`): τ is then read for those only.

The default, :data:`DEFAULT_MAPPING`, is robodyn's own header ``t,q{i},tau{i}`` in SI.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..checks import check_int
from ..errors import SettingsError
from ..io.meta import clean_source, parse_json_object, quote
from .resolve import MAX_JOINTS, NAME, ResolvedColumns, placeholder as _placeholder, resolve_columns, shown_names

__all__ = ["ColumnMapping", "ResolvedColumns", "DEFAULT_MAPPING", "UNITS", "ROLES",
           "as_mapping", "shown_names", "MAX_MAPPING_BYTES"]

#: The roles of a mapping (t may be left out where the rows' period is given instead).
ROLES = ("t", "q", "tau")
#: The roles a column may have (the measured velocity is optional).
OPTIONAL_ROLES = ("qd",)
#: Unit name -> factor to SI (s, rad, N·m), per role.
UNITS: dict[str, dict[str, float]] = {
    "t": {"s": 1.0, "ms": 1e-3, "us": 1e-6, "µs": 1e-6, "ns": 1e-9},
    "q": {"rad": 1.0, "deg": math.pi / 180.0},
    "tau": {"N.m": 1.0, "Nm": 1.0, "N·m": 1.0, "mN.m": 1e-3},
    "qd": {"rad/s": 1.0, "deg/s": math.pi / 180.0},
}
_SI = {"t": "s", "q": "rad", "tau": "N.m", "qd": "rad/s"}
#: Largest mapping file read, bytes.
MAX_MAPPING_BYTES = 64 * 1024
_EXAMPLE = "t=time,q=joint{i}_pos,tau=joint{i}_effort (units: t=time:ms, q=...:deg)"


@dataclass(frozen=True)
class ColumnMapping:
    """Which columns of a table are t, q and τ, and their units (see the module docstring).

    Parameters
    ----------
    t : str or None
        Name of the time column; None: the log has none (its rows' period is given to the
        reader instead).
    q, tau : str or sequence of str
        A pattern with ``{i}`` (joints 1 … n), ``{i0}`` (0 … n−1) or ``{name}`` (the joints'
        names), or the column names in joint order (a single name without a placeholder is
        a one-joint list).
    qd : str or sequence of str, optional
        The measured velocity's columns, as q's; default none.
    units : dict, optional
        ``{"t": "ms", "q": "deg", "tau": "N.m"}``; missing roles are SI (s, rad, N·m).
    n : int, optional
        Number of joints for patterns; default: as many as the columns show.

    Raises
    ------
    SettingsError
        Unknown role or unit, empty names, n outside 1 … 64, more than one placeholder.
    """

    t: str | None = "t"
    q: str | tuple[str, ...] = "q{i}"
    tau: str | tuple[str, ...] = "tau{i}"
    units: Mapping[str, str] = field(default_factory=dict)
    n: int | None = None
    qd: str | tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if self.t is not None:
            if not isinstance(self.t, str) or not self.t.strip():
                raise SettingsError(f"mapping: t must be one column name, got {quote(self.t)}; "
                                    f"fix: e.g. {_EXAMPLE}")
            object.__setattr__(self, "t", self.t.strip())
        for role in ("q", "tau", "qd"):
            value = getattr(self, role)
            if role == "qd" and value is None:
                continue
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
                                    "units for t, q, tau or qd only")
            if unit not in UNITS[role]:
                raise SettingsError(f"mapping: unknown unit {quote(unit)} for {role}; fix: use one "
                                    f"of {', '.join(UNITS[role])}")
        if self.t is None and "t" in units:
            raise SettingsError("mapping: a unit for t but no t column; fix: name the time column, or drop "
                                "its unit (a log without time takes the rows' period instead)")
        object.__setattr__(self, "units", units)
        if self.n is not None:
            check_int(self.n, f"mapping: n = {quote(self.n)} is not a number of joints 1 … "
                      f"{MAX_JOINTS}; fix: give n as an integer or leave it out", low=1, high=MAX_JOINTS,
                      numpy=False)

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
            if key not in ROLES + OPTIONAL_ROLES:
                raise bad(f"unknown role {quote(key)} (roles: t, q, tau, qd, n)")
            columns, colon, unit = value.partition(":")
            if colon:
                units[key] = unit.strip()
            names = [name.strip() for name in columns.split("|")]
            if not all(names):
                raise bad(f"{key} has an empty column name")
            fields[key] = names[0] if len(names) == 1 else tuple(names)
        for role in ("q", "tau"):
            if role not in fields:
                raise bad(f"no {role}= entry")
        if isinstance(fields.get("t"), tuple):
            raise bad("t must name one column")
        return cls(units=units, **{"t": None, **fields})

    @classmethod
    def from_dict(cls, doc: Mapping[str, Any], *, source: str = "<mapping>") -> ColumnMapping:
        """A mapping from a parsed JSON object (the file form; see the module docstring)."""
        allowed = {"t", "q", "tau", "qd", "units", "n"}
        unknown = [k for k in doc if k not in allowed]
        if unknown:
            raise SettingsError(f"{clean_source(source)}: unknown key {quote(unknown[0])}; fix: use "
                                "only the keys t, q, tau, qd, units and n")
        missing = [k for k in ("q", "tau") if k not in doc]
        if missing:
            raise SettingsError(f"{clean_source(source)}: no {quote(missing[0])} key; fix: name the "
                                "columns of t, q and tau")
        units = doc.get("units") or {}
        if not isinstance(units, Mapping) or not all(isinstance(v, str) for v in units.values()):
            raise SettingsError(f"{clean_source(source)}: 'units' must be an object of unit names "
                                "like {\"q\": \"deg\"}; fix: write it so")
        try:
            return cls(t=doc.get("t"), q=doc["q"], tau=doc["tau"], units=units, n=doc.get("n"), qd=doc.get("qd"))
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
        """The same mapping with q in `unit` (``"deg"`` for ``degrees=True``; a mapped q̇
        without a unit of its own is then in deg/s)."""
        units = {**self.units, "q": unit}
        if self.qd is not None and unit == "deg":
            units.setdefault("qd", "deg/s")
        return ColumnMapping(t=self.t, q=self.q, tau=self.tau, units=units, n=self.n, qd=self.qd)

    @property
    def names_joints(self) -> bool:
        """Whether a pattern holds ``{name}`` (the joints' names fill it in)."""
        return any(isinstance(spec, str) and NAME in spec for spec in (self.q, self.tau, self.qd))

    def describe(self) -> dict[str, Any]:
        """JSON-ready form (the file form), as recorded in a dataset's meta."""
        roles = ROLES + (("qd",) if self.qd is not None else ())
        columns = {role: getattr(self, role) for role in roles}  # t may be None: a log without time
        out: dict[str, Any] = {role: list(value) if isinstance(value, tuple) else value
                               for role, value in columns.items()}
        out["units"] = {role: self.unit(role) for role in roles if getattr(self, role) is not None}
        if self.n is not None:
            out["n"] = self.n
        return out

    def resolve(self, names: Sequence[str], *, source: str, joints: Sequence[str] | None = None,
                effort_joints: Sequence[str | int] | None = None) -> ResolvedColumns:
        """Apply the mapping to a header: the indices of t, q, τ (and q̇).

        Parameters
        ----------
        names : sequence of str
            The table's column names, in order.
        source : str
            The file, for messages.
        joints : sequence of str, optional
            The joints' names, in order, for ``{name}`` patterns (default: every column
            the q pattern matches).
        effort_joints : sequence of str or int, optional
            The joints (names, or 1-based numbers) whose effort is recorded; τ is read
            for those only (:mod:`robodyn.logs.resolve`).

        Raises
        ------
        DataError
            One line: a mapped column not in the table (listing the columns found), a
            pattern matching nothing, a gap in the joints (``joint3_pos`` missing), a
            mapped name found twice in the header, q and τ (or q̇) with different n, one
            column given two roles.
        SettingsError
            An effort joint that is not one of the log's joints.
        """
        factors = {role: self.factor(role) for role in ROLES + OPTIONAL_ROLES}
        return resolve_columns(self, names, source=source, factors=factors, default=self == DEFAULT_MAPPING,
                               joints=joints, effort_joints=effort_joints)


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

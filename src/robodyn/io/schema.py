"""Typed look-ups in parsed JSON from untrusted files, and the schemas of robodyn's metas.

:func:`get` reads one typed value by dotted path without ever raising ``KeyError``,
``TypeError`` or ``AttributeError``: every failure is one line in the exception class the
caller chose. :func:`validate_dataset_meta` and :func:`validate_model_meta` check the keys
robodyn knows in a dataset's and a model file's ``meta``.

Units: the keys read here are SI (``Tp`` and ``T`` in s).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Collection, Mapping, Sequence
from typing import Any

from robodyn.errors import DataError, ModelFileError

from .messages import fail as _fail
from .messages import quote

__all__ = ["DATASET_META_KEYS", "MAX_JOINTS", "get", "validate_dataset_meta", "validate_model_meta"]

_FIX_JSON = 'write it as one JSON object of standard JSON values, e.g. {"robot": {"name": "puma560"}}'


_EXPECTED = {str: "a string", int: "an integer", float: "a number", bool: "true or false",
             list: "a list", dict: "an object", "number-list": "a list of numbers",
             "int-list": "a list of integers"}


def _json_type(value: object) -> str:
    if value is None or isinstance(value, bool):
        return "null" if value is None else "boolean"
    for kind, name in ((int, "integer"), (float, "number"), (str, "string"), (list, "list"),
                       (dict, "object")):
        if isinstance(value, kind):
            return name
    return type(value).__name__


def _plain(value: object) -> str:
    """A number for a message: its repr, at most SHOWN_CHARS characters."""
    shown = quote(value)
    return shown[1:-1] if shown.startswith("'") else shown


def _got(value: object) -> str:
    name = _json_type(value)
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, (int, float, str)):
        return f"the {name} {quote(value) if isinstance(value, str) else _plain(value)}"
    return f"a{'n' if name[0] in 'aeiou' else ''} {name}"


def _dotted(root: str, keys: Sequence[str]) -> str:
    return root + "".join(f".{k}" if k.isidentifier() else f"[{quote(k)}]" for k in keys)


def _constraints(positive: bool, minimum: float | None, maximum: float | None) -> str:
    if minimum is not None and maximum is not None:
        return f" in {minimum!r}..{maximum!r}"
    if minimum is not None or maximum is not None:
        return f" ≥ {minimum!r}" if minimum is not None else f" ≤ {maximum!r}"
    return " > 0" if positive else ""


def _number(value: object, want_int: bool, finite: bool, positive: bool,
            minimum: float | None, maximum: float | None) -> tuple[int | float | None, str]:
    """`value` as an int or float, or None and the problem (never bool, never a string)."""
    ok = isinstance(value, int) if want_int else isinstance(value, (int, float))
    if not ok or isinstance(value, bool):
        return None, f"must be {'an integer' if want_int else 'a number'}, got {_got(value)}"
    shown = _plain(value)
    if finite and isinstance(value, float) and not math.isfinite(value):
        return None, f"is {shown}, not a finite number"
    if positive and not value > 0:  # type: ignore[operator]
        return None, f"is {shown}, not > 0"
    if minimum is not None and value < minimum:  # type: ignore[operator]
        return None, f"is {shown}, less than the minimum {minimum!r}"
    if maximum is not None and value > maximum:  # type: ignore[operator]
        return None, f"is {shown}, more than the maximum {maximum!r}"
    try:
        return (value if want_int else float(value)), ""  # type: ignore[arg-type]
    except OverflowError:  # an int beyond float range: not from parsed JSON, but possible
        return None, "is too large for a float"


def get(
    meta: object, path: str | Sequence[str], kind: type | str, *, source: str, error: type[Exception] = DataError,
    root: str = "meta", required: bool = False, default: Any = None, minimum: float | None = None,
    maximum: float | None = None, positive: bool = False, finite: bool = True,
    choices: Collection[object] | None = None, length: int | None = None, increasing: bool = False,
    fix: str | None = None,
) -> Any:
    """Read one typed value from a parsed JSON document; never KeyError/TypeError.

    Parameters
    ----------
    meta : object
        The document (normally a dict from :func:`parse_json_object`).
    path : str or sequence of str
        Dotted path (``"robot.name"``), or the keys themselves (for keys holding a dot).
    kind : {str, int, float, bool, list, dict, "number-list", "int-list"}
        Expected type. ``bool`` is never an integer or number, a string (``"nan"``) never
        a number; ``float`` accepts integers and returns a float; ``"number-list"``
        returns ``list[float]``, ``"int-list"`` ``list[int]``.
    source : str
        The file, for messages.
    error : exception class, default DataError
        What to raise.
    root : str, default "meta"
        Name of the document in messages (``meta.robot.name``).
    required : bool, default False
        Refuse a missing key or null; otherwise either gives `default`.
    minimum, maximum : float, optional
        Inclusive bounds on a number, or on each element of a list of numbers.
    positive : bool, default False
        Require > 0 (a number, or each element of a list of numbers).
    finite : bool, default True
        Refuse NaN and ±inf (parsed JSON cannot hold them; an in-memory dict can).
    choices : collection, optional
        The allowed values.
    length : int, optional
        Exact length of a list.
    increasing : bool, default False
        A list of numbers must be strictly increasing.
    fix : str, optional
        The fix to name; default ``"set <path> to <expected>"``.

    Returns
    -------
    object
        The value, or `default`.

    Raises
    ------
    error
        One line naming `source`, the dotted path and the expected type.
    """
    keys = path.split(".") if isinstance(path, str) else list(path)
    if kind not in _EXPECTED:
        raise ValueError(f"get(): unknown kind {kind!r}")  # a bug in robodyn, not the file's
    where = _dotted(root, keys)
    expected = _EXPECTED[kind] + _constraints(positive, minimum, maximum)
    expected += ", strictly increasing" if increasing else ""
    how = fix or f"set {where} to {expected}" + ("" if required else " (or remove it)")

    def refuse(problem: str) -> Exception:
        sep = "" if problem.startswith("[") else " "  # meta.q0[1] ...
        return _fail(error, source, f"{where}{sep}{problem}", how)

    node = _walk(meta, keys, root, required, refuse, lambda holder, problem: _fail(
        error, source, problem, fix or f"write {holder} as a JSON object"))
    if node is _ABSENT:
        return default
    value = _typed(node, kind, expected, (finite, positive, minimum, maximum), increasing, refuse)
    if length is not None and isinstance(value, list) and len(value) != length:
        raise refuse(f"has {len(value)} entries, expected {length}")
    if choices is not None and value not in list(choices):
        shown = quote(value) if isinstance(value, str) else _plain(value)
        raise refuse(f"is {shown}, not one of {', '.join(repr(c) for c in choices)}")
    return value


#: What :func:`_walk` returns for a key that is missing or null (``get`` gives its default).
_ABSENT = object()


def _walk(meta: object, keys: list[str], root: str, required: bool, refuse: Callable[[str], Exception],
          not_object: Callable[[str, str], Exception]) -> object:
    """The node at ``keys`` in the document, or :data:`_ABSENT` where a key is missing or
    null and not ``required``; a holder that is no object is refused by ``not_object``."""
    node: object = meta
    for depth, key in enumerate(keys):
        if not isinstance(node, Mapping):
            holder = _dotted(root, keys[:depth])
            raise not_object(holder, f"{holder} must be an object holding {quote(key)}, got {_got(node)}")
        if node.get(key) is None:
            if not required:
                return _ABSENT
            found = ", ".join(quote(k) for k in list(node)[:8]) + (", …" if len(node) > 8 else "")
            raise refuse("is null" if key in node else f"is missing (found: {found or 'none'})")
        node = node[key]
    return node


def _typed(value: Any, kind: type | str, expected: str, checks: tuple[bool, bool, float | None, float | None],
           increasing: bool, refuse: Callable[[str], Exception]) -> Any:
    """``value`` as ``kind`` (a number, a list of numbers, or the JSON type), checked."""
    if kind in ("number-list", "int-list"):
        if not isinstance(value, list):
            raise refuse(f"must be {expected}, got {_got(value)}")
        numbers: list[int | float] = []
        for i, item in enumerate(value):
            number, problem = _number(item, kind == "int-list", *checks)
            if number is None:
                raise refuse(f"[{i}] {problem}")
            if increasing and numbers and not number > numbers[-1]:
                raise refuse(f"is not strictly increasing at [{i}] "
                             f"({_plain(numbers[-1])} then {_plain(number)})")
            numbers.append(number)
        value = numbers
    elif kind in (int, float):
        number, problem = _number(value, kind is int, *checks)
        if number is None:
            raise refuse(problem if problem.startswith("is") else f"must be {expected}, got "
                         f"{_got(value)}")
        value = number
    elif isinstance(value, bool) != (kind is bool) or not isinstance(value, kind):  # type: ignore[arg-type]
        raise refuse(f"must be {expected}, got {_got(value)}")
    return value


# ---------------------------------------------------------------------- known documents

#: Dataset ``meta`` keys robodyn knows: path -> (kind, extra checks for :func:`get`).
#: ``robot``, ``controller`` and ``trajectory`` may also be a plain name (a string).
DATASET_META_KEYS: dict[str, tuple[type | str, dict[str, Any]]] = {
    "robot": (dict, {}), "robot.name": (str, {}),
    "controller": (dict, {}), "controller.kind": (str, {}),
    "trajectory": (dict, {}), "trajectory.kind": (str, {}),
    "Tp": (float, {"positive": True}), "T": (float, {"positive": True}),
    "seed": (int, {"minimum": 0}), "substeps": (int, {"minimum": 1}),
    "measurement": (dict, {}), "source": (str, {}), "preset": (str, {}),
    "controller_name": (str, {}), "robodyn_version": (str, {}),
    "episodes": ("int-list", {"minimum": 0, "increasing": True}),
    "effort_joints": ("int-list", {"minimum": 0, "increasing": True}),
}
_NAMED = ("robot", "controller", "trajectory")


def validate_dataset_meta(meta: object, source: str) -> dict[str, Any]:
    """Check the known keys of a dataset's ``meta``; unknown keys are allowed.

    Every key is optional; null counts as absent. Known keys and types: ``robot``
    (an object with a string ``name``, or the name alone), ``controller`` and
    ``trajectory`` (an object with a string ``kind``, or a name), ``Tp`` and ``T``
    (numbers > 0, s), ``seed`` (integer ≥ 0), ``substeps`` (integer ≥ 1), ``measurement``
    (object), ``source``, ``preset``, ``controller_name``, ``robodyn_version`` (strings),
    ``episodes`` (strictly increasing integers ≥ 0: the first sample of each episode),
    ``effort_joints`` (strictly increasing integers ≥ 0: the joints whose torque is recorded).

    Returns
    -------
    dict
        `meta`, unchanged.

    Raises
    ------
    DataError
        If `meta` is not an object or a known key has the wrong type or value.
    """
    if not isinstance(meta, dict):
        raise _fail(DataError, source, f"meta is {_got(meta)}, not an object",
                    'store meta as a JSON object, e.g. {"robot": {"name": "puma560"}}')
    for path, (kind, checks) in DATASET_META_KEYS.items():
        top = path.split(".")[0]
        if top in _NAMED and isinstance(meta.get(top), str):
            continue  # a plain name: nothing inside to check
        fix = (f"set meta.{top} to an object like {{\"{'name' if top == 'robot' else 'kind'}\": "
               f"...}} or to a name (string), or remove it") if path in _NAMED else None
        get(meta, path, kind, source=source, fix=fix, **checks)
    return meta


#: Largest number of joints a model file may declare.
MAX_JOINTS: int = 64


def validate_model_meta(
    meta: object,
    source: str,
    *,
    format_versions: Collection[int] | None = None,
    kinds: Collection[str] | None = None,
) -> dict[str, Any]:
    """Check the generic keys of a model file's ``meta`` (strict types, all required).

    ``format_version`` (integer ≥ 1), ``kind`` (string), ``n`` (integer 1 … 64), ``Tp``
    (finite number > 0, s), ``params`` and ``state`` (objects); ``robodyn_version``
    (string) is optional. The estimator-specific parts of ``params`` and ``state`` are
    for the estimator to check, with :func:`get`.

    Parameters
    ----------
    format_versions, kinds : collection, optional
        The supported format versions and model kinds; others are refused.

    Returns
    -------
    dict
        `meta`, unchanged.

    Raises
    ------
    ModelFileError
        If `meta` is not an object or a key is missing or of the wrong type or value.
    """
    retrain = "retrain the model with 'robodyn train', or give the model file it wrote"
    if not isinstance(meta, dict):
        raise _fail(ModelFileError, source, f"meta is {_got(meta)}, not an object", retrain)
    common = {"source": source, "error": ModelFileError, "required": True, "fix": retrain}
    version = get(meta, "format_version", int, minimum=1, **common)  # type: ignore[arg-type]
    if format_versions is not None and version not in format_versions:
        supported = ", ".join(str(v) for v in sorted(format_versions))
        raise _fail(ModelFileError, source, f"model format version {version} is not supported "
                    f"(this robodyn reads {supported})",
                    "upgrade robodyn if the file is newer, or retrain the model")
    get(meta, "kind", str, choices=kinds, **common)
    get(meta, "n", int, minimum=1, maximum=MAX_JOINTS, **common)
    get(meta, "Tp", float, positive=True, **common)
    get(meta, "params", dict, **common)
    get(meta, "state", dict, **common)
    get(meta, "robodyn_version", str, source=source, error=ModelFileError, fix=retrain)
    return meta

"""JSON documents from untrusted files: bounded parsing, typed look-ups, standard output.

A ``meta`` JSON string in a dataset or model file, a ``# meta:`` line of a CSV log or a
trajectory file may come from anyone. :func:`parse_json_object` reads one with a size
limit, a depth limit, no NaN/Infinity literals, no absurd numbers and no duplicated keys,
and :func:`get` reads typed values from the result without ever raising ``KeyError``,
``TypeError`` or ``AttributeError``: every failure is one line
``"<source>: <problem>; fix: <what to do>"`` in the exception class the caller chose
(:class:`~robodyn.errors.DataError` by default).

:func:`validate_dataset_meta` and :func:`validate_model_meta` check the keys robodyn knows
in a dataset's and a model file's ``meta``; :func:`dumps_json` writes the JSON robodyn
outputs (non-finite numbers as ``null``).

Units: the keys read here are SI (``Tp`` and ``T`` in s).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from robodyn.errors import DataError

__all__ = ["parse_json_object", "get", "validate_dataset_meta", "validate_model_meta",
           "dumps_json", "quote", "clean_source", "MAX_JSON_BYTES", "MAX_JSON_DEPTH",
           "MAX_INT_DIGITS"]

# typed look-ups and the schemas live in .schema, the message helpers in .messages; they are
# named here too, so that one import gives everything needed to read a JSON document
from .messages import clean_source, quote  # noqa: E402
from .messages import fail as _fail  # noqa: E402
from .schema import _json_type, get, validate_dataset_meta, validate_model_meta  # noqa: E402


#: Largest JSON document read by default, bytes (UTF-8).
MAX_JSON_BYTES: int = 1 << 20
#: Deepest nesting of objects and lists read by default (the top-level object is level 1).
MAX_JSON_DEPTH: int = 32
#: Most digits of a JSON integer (a 128-bit seed has 39); longer ones are refused.
MAX_INT_DIGITS: int = 64
#: Most characters of a JSON number with a fraction or exponent (``repr`` needs at most 24).
MAX_FLOAT_CHARS: int = 100
#: Most characters of file content ever echoed in a message.

_FIX_JSON = 'write it as one JSON object of standard JSON values, e.g. {"robot": {"name": "puma560"}}'


# ------------------------------------------------------------------------ message text


class _Refused(Exception):
    """A number or literal refused by a json.loads hook (never a ValueError: not JSON's)."""


def _parse_int(text: str) -> int:
    digits = len(text) - text.startswith("-")
    if digits > MAX_INT_DIGITS:
        raise _Refused(f"an integer with {digits} digits (at most {MAX_INT_DIGITS})")
    return int(text)


def _parse_float(text: str) -> float:
    if len(text) > MAX_FLOAT_CHARS:
        raise _Refused(f"a number written with {len(text)} characters (at most {MAX_FLOAT_CHARS})")
    value = float(text)
    if not math.isfinite(value):
        raise _Refused(f"the number {quote(text)}, which overflows to infinity")
    return value


def _parse_constant(name: str) -> float:
    raise _Refused(f"the literal {name}, which is not standard JSON")


def _object(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    obj = dict(pairs)
    if len(obj) != len(pairs):
        seen: set[str] = set()
        for key, _ in pairs:
            if key in seen:
                raise _Refused(f"the key {quote(key)} twice in one object (which one counts is ambiguous)")
            seen.add(key)
    return obj


def _depth_and_text_problem(doc: object, max_depth: int) -> str | None:
    """Walk `doc` without recursion: too deep, or a string that is not valid Unicode."""
    stack: list[tuple[object, int]] = [(doc, 1)]
    while stack:
        node, depth = stack.pop()
        if isinstance(node, dict):
            items: list[object] = list(node.keys()) + list(node.values())
        elif isinstance(node, list):
            items = node
        elif isinstance(node, str):
            try:
                node.encode("utf-8")
            except UnicodeEncodeError:
                return "a string with a lone surrogate escape (\\ud800-\\udfff), not valid Unicode"
            continue
        else:
            continue
        if depth > max_depth:
            return f"objects or lists nested more than {max_depth} levels deep"
        stack.extend((item, depth + 1) for item in items)
    return None


def parse_json_object(
    text_or_bytes: str | bytes | bytearray | memoryview, *, source: str, where: str,
    max_bytes: int = MAX_JSON_BYTES, max_depth: int = MAX_JSON_DEPTH, error: type[Exception] = DataError,
    fix: str = _FIX_JSON,
) -> dict[str, Any]:
    """Parse one JSON object from an untrusted file, within limits.

    Parameters
    ----------
    text_or_bytes : str or bytes-like
        The document; bytes must be UTF-8.
    source : str
        The file, for messages.
    where : str
        Where in the file the document is, for messages: ``"key 'meta'"``,
        ``"line 1 '# meta:'"``.
    max_bytes : int, default 1 MiB
        Largest document, bytes of UTF-8; checked before parsing.
    max_depth : int, default 32
        Deepest nesting of objects and lists; the top-level object is level 1.
    error : exception class, default DataError
        What to raise (e.g. :class:`~robodyn.errors.ModelFileError` for model files).
    fix : str
        The fix named in messages about the document as a whole.

    Returns
    -------
    dict
        The object, with str keys and values of type dict, list, str, int, finite float,
        bool or None.

    Raises
    ------
    error
        One line naming `source` and `where` if the document is too large, not UTF-8, not
        JSON, holds NaN/Infinity, an integer of more than 64 digits, a number that
        overflows, a duplicated key or a lone surrogate, nests too deeply, or is not an
        object.
    """
    def refuse(problem: str, how: str = fix) -> Exception:
        return _fail(error, source, f"{where} {problem}", how)

    text = _bounded_text(text_or_bytes, max_bytes, refuse)
    try:
        doc = json.loads(text, parse_int=_parse_int, parse_float=_parse_float,
                         parse_constant=_parse_constant, object_pairs_hook=_object)
    except _Refused as exc:
        raise refuse(f"holds {exc}", fix) from None
    except json.JSONDecodeError as exc:
        reason = exc.msg.removesuffix(" at")  # "Unterminated string starting at"
        raise refuse(f"is not valid JSON ({reason} at line {exc.lineno} column {exc.colno})") from None
    except RecursionError:
        raise refuse(f"holds objects or lists nested more than {max_depth} levels deep") from None
    except (ValueError, MemoryError) as exc:  # e.g. int() of a long literal: never shown raw
        raise refuse(f"cannot be parsed ({type(exc).__name__})") from None
    problem = _depth_and_text_problem(doc, max_depth)
    if problem is not None:
        raise refuse(f"holds {problem}")
    if not isinstance(doc, dict):
        raise refuse(f"is a JSON {_json_type(doc)}, not an object")
    return doc


def _bounded_text(text_or_bytes: object, max_bytes: int, refuse: Callable[..., Exception]) -> str:
    """The document as text: at most ``max_bytes`` bytes of UTF-8 (checked before decoding)."""
    if isinstance(text_or_bytes, str):
        size = len(text_or_bytes) if len(text_or_bytes) > max_bytes else len(
            text_or_bytes.encode("utf-8", "surrogatepass"))
    elif isinstance(text_or_bytes, (bytes, bytearray, memoryview)):
        size = memoryview(text_or_bytes).nbytes
    else:
        raise refuse(f"is {type(text_or_bytes).__name__}, not JSON text")
    if size > max_bytes:
        raise refuse(f"is {size} bytes long, more than the limit of {max_bytes} bytes",
                     "keep it small: settings and provenance, not data")
    if isinstance(text_or_bytes, str):
        text = text_or_bytes
    else:
        try:
            text = bytes(text_or_bytes).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise refuse(f"is not UTF-8 text (invalid byte at offset {exc.start})",
                         "write the JSON as UTF-8") from None
    return text


# ------------------------------------------------------------------------ typed look-ups

# ------------------------------------------------------------------------------ output


def _standard(obj: Any) -> Any:
    """`obj` with NumPy values made plain and non-finite floats made None (for JSON)."""
    if isinstance(obj, np.ndarray):
        obj = obj.tolist()
    elif isinstance(obj, np.generic):
        obj = obj.item()
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, Mapping):
        return {(k.item() if isinstance(k, np.generic) else k): _standard(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_standard(v) for v in obj]
    return obj


def dumps_json(obj: Any, **kwargs: Any) -> str:
    """Standard JSON for output files: NaN and ±inf written as ``null``.

    NumPy arrays and scalars anywhere in `obj` are converted (``.tolist()``,
    ``.item()``); the result is written with ``allow_nan=False``, so nothing outside
    standard JSON can slip through.

    Parameters
    ----------
    obj : object
        Dicts, lists, tuples, str, int, float, bool, None, NumPy arrays and scalars.
    **kwargs
        Passed to :func:`json.dumps` (``indent``, ``sort_keys``, ...); ``allow_nan``
        cannot be turned on.

    Returns
    -------
    str
    """
    if kwargs.pop("allow_nan", False):
        raise ValueError("dumps_json(): allow_nan=True would write non-standard JSON")
    return json.dumps(_standard(obj), allow_nan=False, **kwargs)

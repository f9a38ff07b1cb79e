"""Bounded, safe reading of ``.npz`` archives from untrusted files (sizes in bytes).

``numpy.load`` trusts its input: a 2 MB member declaring 2 GiB is inflated whole before its
shape is looked at, a header declaring 10¹⁰ samples allocates before the data turns out to
be missing, and anything that is not a zip is taken for a pickle. Here instead:

1. :func:`inspect_npz` reads the zip directory and only the ``.npy`` header of each member,
   never its data, and refuses what is not a plain archive of numeric or text arrays: not a
   zip (saying what the file looks like), non-``.npy``, duplicated, encrypted, overlapping
   or non-deflate entries, entries running past the archive, damaged headers, object arrays
   (pickled data: never loaded), structured dtypes, and declared sizes the entry cannot hold
   (entry size must be header + data, and at most 1032× the compressed size for deflate).
2. :func:`read_npz` also checks the declared shapes and dtypes against :class:`NpzLimits`
   and the caller's :class:`ExpectedArray` (symbolic sizes shared across members), and only
   then streams the wanted members with ``numpy.lib.format.read_array(allow_pickle=False)``:
   peak memory is about the size of the arrays returned; other members are never inflated.

Every refusal is one line ``"<source>: <problem>; fix: <what to do>"`` in the exception
class the caller chose (:class:`~robodyn.errors.DataError` by default); names from the file
are escaped and cut to 40 characters.
"""

from __future__ import annotations

import ast
import math
import os
import struct
import zipfile
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from typing import IO

import numpy as np
from numpy.lib import format as npy_format

from robodyn.checks import check_int
from robodyn.errors import DataError
from robodyn.io.meta import clean_source, quote

from .zipcheck import MAX_DEFLATE_RATIO, _FIX_SAVE, _GiB, _MiB, _Bad, _open_regular, _open_zip, _size

__all__ = ["MAX_DEFLATE_RATIO", "NpzMember", "NpzLimits", "ExpectedArray", "inspect_npz", "read_npz"]

#: Largest ``.npy`` header read, bytes (NumPy's own ``max_header_size`` default).
MAX_HEADER_BYTES = 10_000
#: Most dimensions of an array (NumPy 1.x's limit; 2.x allows 64).
MAX_NDIM = 32
_KIND_NAMES = {"b": "bool", "i": "int", "u": "unsigned int", "f": "float", "c": "complex",
               "U": "text", "S": "bytes", "M": "datetime", "m": "timedelta"}


@dataclass(frozen=True)
class NpzMember:
    """What one ``.npy`` member declares (from its header and the zip directory).

    ``name`` is the key (member name without ``.npy``, as ``numpy.load(...).files``);
    ``nbytes = prod(shape) * dtype.itemsize`` the declared data size; ``compressed_size``
    and ``file_size`` the zip directory's sizes; ``header_size`` the ``.npy`` magic and
    header. A sound member has ``file_size == header_size + nbytes``.
    """

    name: str
    shape: tuple[int, ...]
    dtype: np.dtype
    fortran_order: bool
    nbytes: int
    compressed_size: int
    file_size: int
    header_size: int = 0


@dataclass(frozen=True)
class NpzLimits:
    """Limits :func:`read_npz` checks before anything is allocated.

    ``max_array_bytes`` (2 GiB) and ``max_total_bytes`` (4 GiB) bound each array and their
    sum; ``max_members`` (64) the entries in the archive, read or not; ``max_ndim`` (8) the
    dimensions of an array; ``max_text_bytes`` (1 MiB) a text (``U``/``S``) array, where
    ``U`` takes 4 bytes per character; ``allowed_kinds`` ("biufcUS") the dtype kinds read
    at all. Object and structured dtypes are always refused.
    """

    max_array_bytes: int = 2 * _GiB
    max_total_bytes: int = 4 * _GiB
    max_members: int = 64
    max_ndim: int = 8
    max_text_bytes: int = _MiB
    allowed_kinds: str = "biufcUS"

    def __post_init__(self) -> None:
        for name in ("max_array_bytes", "max_total_bytes", "max_members", "max_ndim",
                     "max_text_bytes"):
            value = getattr(self, name)
            check_int(value, f"NpzLimits: {name} = {value!r} is not an integer ≥ 0; "
                      f"fix: give {name} in bytes (or a count) as an int", low=0, numpy=False)


@dataclass(frozen=True)
class ExpectedArray:
    """What :func:`read_npz` requires of one member, checked before reading.

    ``kinds``: allowed dtype kinds (``"f"`` float, ``"iuf"`` real numbers, ``"US"`` text).
    ``shape``: None for any shape, else one entry per dimension: an int (fixed size), None
    (any size) or a str, a symbol that must be the same size in every member using it, e.g.
    ``t: ("N",)``, ``q: ("N", "n")``, ``tau: ("N", "n")``; ``()`` is a 0-d array.
    ``required``: refuse the archive without it. ``what``: what it holds, for the fix
    (``"the joint torques, shape (N, n) in N·m"``).
    """

    kinds: str = "iuf"
    shape: tuple[int | str | None, ...] | None = None
    required: bool = True
    what: str = ""


def _shape_text(shape: tuple[int | str | None, ...]) -> str:
    dims = ["any" if d is None else str(d) for d in shape]
    text = "(" + ", ".join(dims) + ("," if len(dims) == 1 else "") + ")"
    return text if len(text) <= 60 else text[:57] + "…)"


def _kinds_text(kinds: str) -> str:
    named = {"f": "float", "iuf": "real numbers (int or float)", "U": "text", "US": "text"}
    return named.get(kinds) or " or ".join(dict.fromkeys(_KIND_NAMES.get(k, k) for k in kinds))


# --------------------------------------------------------------------------- the file



def _read_exact(fp: IO[bytes], n: int, what: str) -> bytes:
    data = b""
    while len(data) < n:
        chunk = fp.read(n - len(data))
        if not chunk:
            raise _Bad(f"ends inside its .npy {what}")
        data += chunk
    return data


def _parse_header(fp: IO[bytes]) -> tuple[tuple[int, ...], bool, np.dtype, int]:
    """Shape, fortran_order, dtype and header size of the .npy stream `fp` (header only)."""
    magic = _read_exact(fp, 8, "magic")
    if magic[:6] != b"\x93NUMPY":
        raise _Bad("does not start with the .npy magic bytes")
    version = (magic[6], magic[7])
    if version not in ((1, 0), (2, 0), (3, 0)):
        raise _Bad(f"uses .npy format version {version[0]}.{version[1]}, which NumPy does not write")
    length_format = "<H" if version == (1, 0) else "<I"
    length_size = struct.calcsize(length_format)
    (length,) = struct.unpack(length_format, _read_exact(fp, length_size, "header length"))
    if length > MAX_HEADER_BYTES:
        raise _Bad(f"declares a .npy header of {length} bytes (at most {MAX_HEADER_BYTES})")
    damaged = "has a damaged .npy header ({})"
    raw = _read_exact(fp, length, "header")
    try:
        header = ast.literal_eval(raw.decode("utf-8" if version == (3, 0) else "latin-1"))
    except (SyntaxError, ValueError, TypeError, MemoryError, RecursionError, UnicodeDecodeError):
        raise _Bad(damaged.format("not a Python dict literal")) from None
    if not isinstance(header, dict) or set(header) != {"descr", "fortran_order", "shape"}:
        raise _Bad(damaged.format("not the keys descr, fortran_order, shape"))
    shape, fortran_order = header["shape"], header["fortran_order"]
    if not (isinstance(shape, tuple) and all(type(d) is int and d >= 0 for d in shape)):
        raise _Bad(damaged.format("shape is not a tuple of sizes ≥ 0"))
    if len(shape) > MAX_NDIM:
        raise _Bad(f"declares {len(shape)} dimensions (at most {MAX_NDIM})")
    if not isinstance(fortran_order, bool):
        raise _Bad(damaged.format("fortran_order is not True or False"))
    try:
        dtype = npy_format.descr_to_dtype(header["descr"])
    except Exception:  # noqa: BLE001 - whatever NumPy raises, the descr is not a dtype
        raise _Bad(damaged.format("descr is not a dtype")) from None
    if dtype.hasobject:
        raise _Bad("holds Python objects (pickled data), which robodyn never loads from a "
                   "file: it could run code", "save numeric arrays (numpy.asarray(x, dtype=float))")
    if dtype.fields is not None or dtype.subdtype is not None or dtype.kind == "V":
        raise _Bad(f"has a structured dtype ({quote(str(dtype))}), not plain numbers or text",
                   _FIX_SAVE)
    if dtype.itemsize == 0:
        raise _Bad(f"has the zero-size dtype {dtype}", _FIX_SAVE)
    # Sizes of 0 aside, a dimension product above 2**62 bytes is beyond every machine.
    if math.prod(max(d, 1) for d in shape) * dtype.itemsize > 1 << 62:
        raise _Bad(f"declares the impossible shape {_shape_text(shape)}")
    return shape, fortran_order, dtype, 8 + length_size + length


def _inspect_open(zf: zipfile.ZipFile) -> dict[str, NpzMember]:
    members: dict[str, NpzMember] = {}
    for info in zf.infolist():
        key = info.filename[: -len(".npy")]
        try:
            with zf.open(info) as fp:
                shape, fortran, dtype, header_size = _parse_header(fp)
        except _Bad as exc:
            raise _Bad(f"key {quote(key)} {exc}", exc.fix) from None
        except (zipfile.BadZipFile, OSError, EOFError, zlib.error, ValueError,
                RuntimeError, NotImplementedError) as exc:
            raise _Bad(f"key {quote(key)} cannot be read ({type(exc).__name__})") from None
        members[key] = NpzMember(key, shape, dtype, fortran, math.prod(shape) * dtype.itemsize,
                                 info.compress_size, info.file_size, header_size)
    return members


def _check_holds(m: NpzMember) -> None:
    """The zip entry must hold exactly the header and the declared data."""
    held = m.file_size - m.header_size
    if held != m.nbytes:
        raise _Bad(f"key {quote(m.name)} declares shape {_shape_text(m.shape)} {m.dtype} = "
                   f"{_size(m.nbytes)}, but its zip entry holds {_size(max(held, 0))} of data")


def inspect_npz(
    path: str | os.PathLike[str],
    *,
    source: str | None = None,
    max_members: int = 64,
    error: type[Exception] = DataError,
) -> dict[str, NpzMember]:
    """Describe the members of an ``.npz`` archive from its zip directory and headers only.

    Parameters
    ----------
    path : str or os.PathLike
        The archive.
    source : str, optional
        Name for messages; default ``str(path)``.
    max_members : int, default 64
        Most entries accepted, checked before the zip directory is parsed.
    error : exception class, default DataError
        What to raise (e.g. :class:`~robodyn.errors.ModelFileError` for model files).

    Returns
    -------
    dict of str to NpzMember
        By key, in archive order.

    Raises
    ------
    error
        One line naming the file and the member: see the module docstring.
    """
    source = clean_source(path if source is None else source)
    try:
        with _open_regular(path) as fh, _open_zip(fh, max_members) as zf:
            members = _inspect_open(zf)
        for m in members.values():
            _check_holds(m)
    except _Bad as exc:
        raise error(f"{source}: {exc}; fix: {exc.fix}") from None
    return members


# ------------------------------------------------------------------------- reading


def _check_limits(m: NpzMember, limits: NpzLimits) -> None:
    if m.dtype.kind not in limits.allowed_kinds:
        raise _Bad(f"key {quote(m.name)} has dtype {m.dtype}, which robodyn does not read", _FIX_SAVE)
    if len(m.shape) > limits.max_ndim:
        raise _Bad(f"key {quote(m.name)} has {len(m.shape)} dimensions, more than the limit "
                   f"max_ndim = {limits.max_ndim}", "store it with fewer dimensions")
    name = "max_text_bytes" if m.dtype.kind in "US" else "max_array_bytes"
    if m.nbytes > getattr(limits, name):
        raise _Bad(f"key {quote(m.name)} declares shape {_shape_text(m.shape)} {m.dtype} = "
                   f"{_size(m.nbytes)}, more than the limit {name} = {_size(getattr(limits, name))}",
                   f"split the data into smaller files, or raise NpzLimits.{name} if you trust it")


def _check_expected(members: Mapping[str, NpzMember], expect: Mapping[str, ExpectedArray]) -> None:
    found = ", ".join(quote(k) for k in list(members)[:10]) + (", …" if len(members) > 10 else "")
    bound: dict[str, tuple[int, str]] = {}  # symbol -> (size, key that set it)
    for key, spec in expect.items():
        m, named = members.get(key), f"key {quote(key)}"
        fix = f"save {spec.what or 'an array of ' + _kinds_text(spec.kinds)} under the {named}"
        if m is None:
            if spec.required:
                raise _Bad(f"{named} is missing (found: {found or 'none'})", fix)
            continue
        shape = _shape_text(m.shape)
        if m.dtype.kind not in spec.kinds:
            raise _Bad(f"{named} has dtype {m.dtype} ({_KIND_NAMES.get(m.dtype.kind, '?')}), "
                       f"but must be {_kinds_text(spec.kinds)}", fix)
        if spec.shape is None:
            continue
        if len(m.shape) != len(spec.shape):
            raise _Bad(f"{named} has shape {shape} ({len(m.shape)}-D), but must be "
                       f"{_shape_text(spec.shape)} ({len(spec.shape)}-D)", fix)
        for axis, (size, want) in enumerate(zip(m.shape, spec.shape)):
            if isinstance(want, str) and bound.setdefault(want, (size, key))[0] != size:
                raise _Bad(f"{named} has shape {shape}: axis {axis} is {size}, but {want} = "
                           f"{bound[want][0]} from key {quote(bound[want][1])}",
                           f"{fix}, with {want} the same in every array")
            if isinstance(want, int) and size != want:
                raise _Bad(f"{named} has shape {shape}, but must be {_shape_text(spec.shape)}", fix)


def _read_member(zf: zipfile.ZipFile, m: NpzMember) -> np.ndarray:
    try:
        with zf.open(m.name + ".npy") as fp:
            array = npy_format.read_array(fp, allow_pickle=False,
                                             max_header_size=MAX_HEADER_BYTES)
            trailing = fp.read(1)  # reaches the end of the entry, where zipfile checks the CRC
    except MemoryError:
        raise _Bad(f"key {quote(m.name)} needs {_size(m.nbytes)} and there is not enough memory",
                   "free memory or split the data into smaller files") from None
    except (zipfile.BadZipFile, OSError, EOFError, zlib.error, ValueError,
            RuntimeError, NotImplementedError) as exc:
        raise _Bad(f"key {quote(m.name)} has damaged data ({type(exc).__name__})") from None
    if trailing or array.shape != m.shape or array.dtype != m.dtype:
        raise _Bad(f"key {quote(m.name)} changed while it was read",
                   "read the file when nothing is writing it")
    return array


def read_npz(
    path: str | os.PathLike[str],
    limits: NpzLimits = NpzLimits(),
    *,
    source: str | None = None,
    error: type[Exception] = DataError,
    expect: Mapping[str, ExpectedArray] | None = None,
) -> dict[str, np.ndarray]:
    """Read the arrays of an ``.npz`` archive once its headers show that they fit.

    Parameters
    ----------
    path : str or os.PathLike
        The archive.
    limits : NpzLimits
        Size, ndim, member-count and dtype-kind limits, checked before allocating.
    source : str, optional
        Name for messages; default ``str(path)``.
    error : exception class, default DataError
        What to raise.
    expect : mapping of str to ExpectedArray, optional
        The members wanted and what each must be; only these are read, the others are
        inspected but never inflated. Default: read every member.

    Returns
    -------
    dict of str to ndarray
        By key; dtypes, shapes and memory order as stored.

    Raises
    ------
    error
        One line naming the file and the key: what :func:`inspect_npz` refuses, a member
        over a limit, a required member missing (listing those found), a dtype kind or a
        shape not as expected, or data found damaged while reading.

    Examples
    --------
    >>> expect = {"t": ExpectedArray("iuf", ("N",)), "q": ExpectedArray("iuf", ("N", "n")),
    ...           "tau": ExpectedArray("iuf", ("N", "n")),
    ...           "meta": ExpectedArray("US", (), required=False)}
    >>> arrays = read_npz("log.npz", NpzLimits(), expect=expect)  # doctest: +SKIP
    """
    source = clean_source(path if source is None else source)
    try:
        with _open_regular(path) as fh, _open_zip(fh, limits.max_members) as zf:
            members = _inspect_open(zf)
            wanted = list(members) if expect is None else [k for k in expect if k in members]
            for key in wanted:
                _check_limits(members[key], limits)
            for m in members.values():
                _check_holds(m)
            _check_expected(members, expect or {})
            total = sum(members[key].nbytes for key in wanted)
            if total > limits.max_total_bytes:
                raise _Bad(f"the arrays to read declare {_size(total)} together, more than the "
                           f"limit max_total_bytes = {_size(limits.max_total_bytes)}",
                           "split the data into smaller files, or raise "
                           "NpzLimits.max_total_bytes if you trust it")
            return {key: _read_member(zf, members[key]) for key in wanted}
    except _Bad as exc:
        raise error(f"{source}: {exc}; fix: {exc.fix}") from None

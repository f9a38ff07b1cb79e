"""The zip layer of :mod:`robodyn.io.npz`: opening an untrusted archive and checking its
directory (entry counts, overlapping or absurd entries, compression methods) before any
member is read.
"""

from __future__ import annotations

import codecs
import os
import stat
import struct
import zipfile
from typing import IO

from .messages import quote

__all__ = ["MAX_DEFLATE_RATIO"]

_MiB = 1 << 20
_GiB = 1 << 30
#: Most deflate can expand: each 258-byte match costs at least 2 bits (RFC 1951).
MAX_DEFLATE_RATIO = 1032
_FIX_DAMAGED = "the file is damaged or was not written by NumPy: copy it again or re-export it"
_FIX_SAVE = "save plain numeric or text arrays with numpy.savez or numpy.savez_compressed"


class _Bad(Exception):
    """A refusal: the message without its source, and the fix (made one line by the caller)."""

    def __init__(self, problem: str, fix: str = _FIX_DAMAGED) -> None:
        super().__init__(problem)
        self.fix = fix


def _size(n: int) -> str:
    for unit, scale in (("GiB", _GiB), ("MiB", _MiB), ("KiB", 1024)):
        if n >= scale:
            return f"{n} bytes ({n / scale:.3g} {unit})"
    return f"{n} bytes"


def _open_regular(path: str | os.PathLike[str]) -> IO[bytes]:
    # O_NONBLOCK: opening a FIFO must not hang; regular files ignore the flag.
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise _Bad("no such file", "check the path") from None
    except OSError as exc:
        raise _Bad(f"cannot open the file ({exc.strerror or type(exc).__name__})",
                   "check the path and its permissions") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise _Bad("not a regular file", "give the path of an .npz file")
    return os.fdopen(fd, "rb")


def _looks_like(head: bytes) -> tuple[str, str]:
    """What a file that is not a zip looks like, and the fix (from its first bytes only)."""
    unpack, export = "decompress it ({}) if it holds an .npz", "export the arrays with numpy.savez"
    magics = [(b"\x1f\x8b", "a gzip file", unpack.format("gunzip")),
              (b"BZh", "a bzip2 file", unpack.format("bunzip2")),
              (b"\xfd7zXZ\x00", "an xz file", unpack.format("unxz")),
              (b"\x28\xb5\x2f\xfd", "a zstd file", unpack.format("unzstd")),
              (b"\x93NUMPY", "a single .npy array", "save the arrays together with numpy.savez"),
              (b"\x89HDF\r\n\x1a\n", "an HDF5 file", export), (b"PAR1", "a Parquet file", export),
              (b"PK", "a damaged zip archive", "copy the file again or re-export it")]
    for magic, what, fix in magics:
        if head.startswith(magic):
            return what, fix
    if len(head) > 1 and head[0] == 0x80 and 2 <= head[1] <= 5:
        return "a Python pickle", "robodyn never loads pickles (they can run code): " + _FIX_SAVE
    try:
        text = codecs.getincrementaldecoder("utf-8")().decode(head, final=False)
    except UnicodeDecodeError:
        text = ""
    if text and all(c.isprintable() or c in "\r\n\t" for c in text):
        kind = "JSON text" if text.lstrip()[:1] in "{[" else (
            "text (CSV?)" if "," in text.split("\n", 1)[0] else "text")
        return kind, "a CSV log must be named .csv; otherwise give the .npz written by numpy.savez"
    return "an unknown binary format", "give an .npz written by numpy.savez"


_EOCD = struct.Struct("<4s4H2LH")  # end of central directory record
_EOCD64_LOCATOR = struct.Struct("<4sLQL")
_EOCD64 = struct.Struct("<4sQ2H2L4Q")
_LOCAL = struct.Struct("<4s5H3L2H")  # local file header


def _declared_entries(fh: IO[bytes], size: int) -> int | None:
    """Entries the end-of-directory record declares (read before zipfile parses them)."""
    tail_len = min(size, _EOCD.size + 65535)
    fh.seek(size - tail_len)
    tail = fh.read(tail_len)
    at = tail.rfind(b"PK\x05\x06")
    if at < 0 or len(tail) - at < _EOCD.size:
        return None
    entries = _EOCD.unpack_from(tail, at)[4]
    if entries == 0xFFFF and at >= _EOCD64_LOCATOR.size:  # zip64: the count is elsewhere
        sig, _, offset, _ = _EOCD64_LOCATOR.unpack_from(tail, at - _EOCD64_LOCATOR.size)
        if sig == b"PK\x06\x07" and offset + _EOCD64.size <= size:
            fh.seek(offset)
            record = fh.read(_EOCD64.size)
            if record[:4] == b"PK\x06\x06":
                entries = _EOCD64.unpack(record)[7]
    return entries


def _check_entries(zf: zipfile.ZipFile, fh: IO[bytes]) -> None:
    """Refuse entries that are not plain .npy data laid out one after the other."""
    seen: set[str] = set()
    for info in zf.infolist():
        name = quote(info.filename)
        if not info.filename.endswith(".npy"):
            raise _Bad(f"member {name} is not a .npy array", _FIX_SAVE)
        if info.filename in seen:
            raise _Bad(f"member {name} appears twice")
        seen.add(info.filename)
        if info.flag_bits & 0x1:
            raise _Bad(f"member {name} is encrypted")
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise _Bad(f"member {name} uses zip compression method {info.compress_type}, "
                       "not stored or deflate as NumPy writes")
        if info.compress_type == zipfile.ZIP_STORED and info.file_size != info.compress_size:
            raise _Bad(f"member {name} is stored uncompressed but declares {info.file_size} "
                       f"bytes in {info.compress_size}")
        if info.file_size > MAX_DEFLATE_RATIO * info.compress_size + 1024:
            raise _Bad(f"member {name} declares {_size(info.file_size)} from "
                       f"{info.compress_size} compressed bytes, more than deflate can expand")
    previous_end, previous = 0, ""
    for info in sorted(zf.infolist(), key=lambda i: i.header_offset):
        name = quote(info.filename)
        fh.seek(info.header_offset)
        local = fh.read(_LOCAL.size)
        if len(local) < _LOCAL.size or local[:4] != b"PK\x03\x04":
            raise _Bad(f"member {name} has no local zip header where the directory points")
        name_len, extra_len = _LOCAL.unpack(local)[9:11]
        if info.header_offset < previous_end:
            raise _Bad(f"members {quote(previous)} and {name} overlap in the archive")
        previous_end = info.header_offset + _LOCAL.size + name_len + extra_len + info.compress_size
        previous = info.filename
        if previous_end > zf.start_dir:
            raise _Bad(f"member {name} declares {info.compress_size} bytes, more than the "
                       "archive holds for it")


def _open_zip(fh: IO[bytes], max_members: int) -> zipfile.ZipFile:
    size = os.fstat(fh.fileno()).st_size
    head = fh.read(512)
    if not head:
        raise _Bad("is empty (0 bytes), not an .npz archive", "give an .npz written by "
                   "numpy.savez (the file may have been cut off while copying)")
    if not head.startswith((b"PK\x03\x04", b"PK\x05\x06")):
        what, fix = _looks_like(head)
        raise _Bad(f"is {what}, not an .npz (zip) archive", fix)
    entries = _declared_entries(fh, size)
    if entries is None:
        raise _Bad("starts like a zip archive but its directory is missing (truncated?)",
                   "copy the file again or re-export it")
    too_many = "keep only the arrays that belong together in one file"
    if entries > max_members:  # before zipfile builds an object per entry
        raise _Bad(f"the archive lists {entries} members, more than the limit of {max_members}",
                   too_many)
    try:
        fh.seek(0)
        zf = zipfile.ZipFile(fh)
    except (zipfile.BadZipFile, OSError, ValueError, EOFError, NotImplementedError,
            struct.error, IndexError, KeyError, OverflowError) as exc:
        raise _Bad(f"starts like a zip archive but is damaged ({type(exc).__name__})",
                   "copy the file again or re-export it") from None
    try:
        if len(zf.infolist()) > max_members:
            raise _Bad(f"the archive lists {len(zf.infolist())} members, more than the limit "
                       f"of {max_members}", too_many)
        _check_entries(zf, fh)
    except _Bad:
        zf.close()
        raise
    return zf


# ---------------------------------------------------------------------- .npy headers

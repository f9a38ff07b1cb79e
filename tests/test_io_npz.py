"""Bounded, safe reading of .npz archives (robodyn.io.npz): a corpus of hostile files.

Every refusal must be one line naming the file and the member, with a fix, never advising
``allow_pickle`` and never echoing more than 40 characters of what the file holds. Sizes in
bytes; the bomb tests measure the bytes inflated and the peak memory (bytes) of the refusal
(work, not time: a loaded machine slows the clock, not the count).
"""

from __future__ import annotations

import gzip
import io
import json
import os
import struct
import subprocess
import sys
import tracemalloc
import warnings
import zipfile
import zlib
from pathlib import Path

import numpy as np
import pytest

from robodyn.errors import DataError, ModelFileError
from robodyn.io.npz import (
    ExpectedArray,
    NpzLimits,
    NpzMember,
    inspect_npz,
    read_npz,
)

EVIL = "EVIL" * 60  # attacker-controlled text: at most 40 characters of it may be echoed

DATASET = {
    "t": ExpectedArray("iuf", ("N",), what="the time stamps, shape (N,) in s"),
    "q": ExpectedArray("iuf", ("N", "n"), what="the joint positions, shape (N, n) in rad"),
    "tau": ExpectedArray("iuf", ("N", "n"), what="the joint torques, shape (N, n) in N·m"),
    "meta": ExpectedArray("US", (), required=False, what="meta as a JSON string"),
}
WEIGHTS = {"weights": ExpectedArray("f", ("n", "P"), what="the weights, shape (n, P)"),
           "meta": ExpectedArray("U", ())}


# ---------------------------------------------------------------------------- builders


def npy(array) -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array(buffer, np.asanyarray(array), allow_pickle=True)
    return buffer.getvalue()


def npy_header(shape, descr="<f8", fortran=False, version=(1, 0)) -> bytes:
    """The .npy magic and header alone (no data), as NumPy writes them."""
    buffer = io.BytesIO()
    d = {"descr": descr, "fortran_order": fortran, "shape": tuple(shape)}
    if version == (1, 0):
        np.lib.format.write_array_header_1_0(buffer, d)
    else:
        np.lib.format.write_array_header_2_0(buffer, d)
    return buffer.getvalue()


def raw_header(text: str, version=(1, 0)) -> bytes:
    """A .npy magic and a header holding any text (for damaged headers)."""
    body = text.encode("utf-8" if version == (3, 0) else "latin-1")
    length = struct.pack("<H" if version == (1, 0) else "<I", len(body))
    return b"\x93NUMPY" + bytes(version) + length + body


def write_zip(path: Path, members: dict[str, bytes], method=zipfile.ZIP_STORED) -> Path:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # duplicate names are part of the corpus
        with zipfile.ZipFile(path, "w", method) as zf:
            for name, data in members.items():
                zf.writestr(name.split("\0dup")[0], data)
    return path


def patch_directory(path: Path, entry: int, **fields) -> None:
    """Overwrite fields of central-directory entry number `entry` (0-based) in place."""
    offsets = {"flags": (8, "<H"), "method": (10, "<H"), "csize": (20, "<L"),
               "usize": (24, "<L"), "offset": (42, "<L")}
    data = bytearray(path.read_bytes())
    at = -1
    for _ in range(entry + 1):
        at = data.index(b"PK\x01\x02", at + 1)
    for name, value in fields.items():
        off, fmt = offsets[name]
        struct.pack_into(fmt, data, at + off, value)
    path.write_bytes(bytes(data))


def dataset_members(N=6, n=2) -> dict[str, bytes]:
    t = np.arange(N) * 0.01
    return {"t.npy": npy(t), "q.npy": npy(np.ones((N, n))), "tau.npy": npy(np.zeros((N, n)))}


def check_refusal(exc: Exception, source: str, *names: str, cls=DataError) -> str:
    """The shared contract of every refusal; returns the message."""
    msg = str(exc)
    assert type(exc) is cls, (type(exc), msg)
    assert "\n" not in msg and "\r" not in msg, msg
    assert msg.startswith(f"{source}: "), msg
    assert "; fix: " in msg, msg
    assert "allow_pickle" not in msg, msg
    assert EVIL[:44] not in msg and "EVIL" * 11 not in msg, msg
    for name in names:
        assert name in msg, (name, msg)
    return msg


# --------------------------------------------------------------- whole-file corpus

def _text(p):
    p.write_text("t,q1,tau1\n0,1,2\n")


def _json(p):
    p.write_text('{"t": [1, 2, 3]}')


def _gzip(p):
    p.write_bytes(gzip.compress(npy(np.ones(3))))


def _npy(p):
    p.write_bytes(npy(np.ones(3)))


def _pickle(p):
    import pickle

    p.write_bytes(pickle.dumps({"t": [1, 2]}))


def _truncated(p):
    buffer = io.BytesIO()
    np.savez(buffer, t=np.ones(100), q=np.ones((100, 2)))
    p.write_bytes(buffer.getvalue()[:-30])


def _half(p):
    buffer = io.BytesIO()
    np.savez(buffer, t=np.ones(100))
    p.write_bytes(buffer.getvalue()[: len(buffer.getvalue()) // 2])


def _binary(p):
    p.write_bytes(bytes(range(256)) * 4)


def _evil_text(p):
    p.write_text(EVIL)


WHOLE_FILE = {
    "empty": (lambda p: p.write_bytes(b""), "empty"),
    "text-csv": (_text, "text"),
    "json": (_json, "JSON text"),
    "gzip": (_gzip, "gzip"),
    "single-npy": (_npy, "single .npy"),
    "pickle": (_pickle, "pickle"),
    "truncated-zip": (_truncated, "zip"),
    "half-zip": (_half, "zip"),
    "random-binary": (_binary, "unknown binary"),
    "attacker-text": (_evil_text, "text"),
    "bzip2": (lambda p: p.write_bytes(b"BZh91AY&SY" + bytes(50)), "bzip2"),
    "hdf5": (lambda p: p.write_bytes(b"\x89HDF\r\n\x1a\n" + bytes(50)), "HDF5"),
    "pk-garbage": (lambda p: p.write_bytes(b"PK\x03\x04" + bytes(100)), "zip"),
}


@pytest.mark.parametrize("case", sorted(WHOLE_FILE))
@pytest.mark.parametrize("reader", ["inspect", "read"])
def test_not_an_npz_is_refused_saying_what_it_looks_like(tmp_path, case, reader):
    make, says = WHOLE_FILE[case]
    path = tmp_path / "log.npz"
    make(path)
    with pytest.raises(DataError) as info:
        inspect_npz(path) if reader == "inspect" else read_npz(path, NpzLimits())
    msg = check_refusal(info.value, str(path))
    assert says in msg
    assert "pickled" not in msg or case == "pickle"


def test_missing_file_directory_and_fifo(tmp_path):
    for path in (tmp_path / "nope.npz", tmp_path):
        with pytest.raises(DataError) as info:
            read_npz(path)
        check_refusal(info.value, str(path))
    if hasattr(os, "mkfifo"):
        fifo = tmp_path / "pipe.npz"
        os.mkfifo(fifo)
        with pytest.raises(DataError, match="not a regular file"):
            read_npz(fifo)  # must not block waiting for a writer


# ------------------------------------------------------------------ member corpus

def _members(extra: dict[str, bytes]) -> dict[str, bytes]:
    return {**dataset_members(), **extra}


MEMBER_CASES = {
    # name: (members, key named in the message, words in the message)
    "not-npy": ({**dataset_members(), "readme.txt": b"hello"}, "readme.txt", "not a .npy"),
    "evil-name": ({**dataset_members(), EVIL + ".txt": b"x"}, "EVILEVIL", "not a .npy"),
    "newline-name": ({**dataset_members(), "a\nb.npy": npy(object())}, "a\\nb", "pickled"),
    "object-array": (_members({"o.npy": npy(np.array([1, "a"], dtype=object))}), "'o'", "pickled"),
    "object-in-q": ({**dataset_members(), "q.npy": npy(np.array([None] * 6, dtype=object))},
                    "'q'", "could run code"),
    "structured": (_members({"s.npy": npy(np.zeros(3, dtype=[("a", "<f8"), ("b", "<i4")]))}),
                   "'s'", "structured"),
    "subarray": (_members({"s.npy": raw_header("{'descr': ('<f8', (2,)), 'fortran_order': False, "
                                                "'shape': (3,), }")}), "'s'", "structured"),
    "void": (_members({"v.npy": npy(np.zeros(3, dtype="V8"))}), "'v'", "structured"),
    "zero-size-dtype": (_members({"z.npy": raw_header("{'descr': '<U0', 'fortran_order': False, "
                                                      "'shape': (10000000000000,), }")}),
                        "'z'", "zero-size"),
    "no-magic": (_members({"x.npy": b"NOTNUMPY" + bytes(100)}), "'x'", "magic"),
    "bad-version": (_members({"x.npy": b"\x93NUMPY\x09\x00" + bytes(100)}), "'x'", "version 9.0"),
    "header-too-long": (_members({"x.npy": b"\x93NUMPY\x02\x00" + struct.pack("<I", 10**9)}),
                        "'x'", "header of 1000000000 bytes"),
    "header-not-literal": (_members({"x.npy": raw_header("__import__('os').system('true')")}),
                           "'x'", "damaged .npy header"),
    "header-evil": (_members({"x.npy": raw_header(EVIL)}), "'x'", "damaged .npy header"),
    "header-not-dict": (_members({"x.npy": raw_header("[1, 2, 3]")}), "'x'", "damaged"),
    "header-wrong-keys": (_members({"x.npy": raw_header("{'descr': '<f8', 'shape': (3,)}")}),
                          "'x'", "keys"),
    "header-negative-shape": (_members({"x.npy": raw_header(
        "{'descr': '<f8', 'fortran_order': False, 'shape': (-1,), }")}), "'x'", "shape"),
    "header-bool-shape": (_members({"x.npy": raw_header(
        "{'descr': '<f8', 'fortran_order': False, 'shape': (True,), }")}), "'x'", "shape"),
    "header-bad-fortran": (_members({"x.npy": raw_header(
        "{'descr': '<f8', 'fortran_order': 1, 'shape': (3,), }")}), "'x'", "fortran_order"),
    "header-bad-descr": (_members({"x.npy": raw_header(
        "{'descr': 'not-a-dtype', 'fortran_order': False, 'shape': (3,), }")}), "'x'", "descr"),
    "header-huge-int": (_members({"x.npy": raw_header(
        "{'descr': '<f8', 'fortran_order': False, 'shape': (" + "9" * 5000 + ",), }")}),
                        "'x'", "damaged"),
    "header-deep": (_members({"x.npy": raw_header("(" * 3000 + ")" * 3000)}), "'x'", "damaged"),
    "too-many-dims": (_members({"x.npy": npy_header((1,) * 40)}), "'x'", "40 dimensions"),
    "impossible-shape": (_members({"x.npy": npy_header((0, 2**40, 2**40))}), "'x'", "impossible"),
    "header-only": (_members({"x.npy": npy_header((10**6,))}), "'x'", "holds 0 bytes"),
    "short-data": (_members({"x.npy": npy_header((1000,)) + bytes(80)}), "'x'", "holds 80 bytes"),
    "trailing-data": (_members({"x.npy": npy(np.ones(3)) + b"hidden"}), "'x'", "holds 30 bytes"),
    "truncated-header": (_members({"x.npy": npy_header((3,))[:20]}), "'x'", "ends inside"),
    "empty-member": (_members({"x.npy": b""}), "'x'", "ends inside"),
    "duplicate": ({**dataset_members(), "t.npy\0dup": npy(np.ones(2))}, "'t.npy'", "twice"),
}


@pytest.mark.parametrize("case", sorted(MEMBER_CASES))
@pytest.mark.parametrize("method", [zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED])
def test_hostile_member_is_refused_before_reading(tmp_path, case, method):
    members, name, words = MEMBER_CASES[case]
    path = write_zip(tmp_path / "log.npz", members, method)
    for call in (lambda: inspect_npz(path), lambda: read_npz(path, expect=DATASET),
                 lambda: read_npz(path, error=ModelFileError)):
        with pytest.raises((DataError, ModelFileError)) as info:
            call()
        cls = ModelFileError if isinstance(info.value, ModelFileError) else DataError
        msg = check_refusal(info.value, str(path), name, cls=cls)
        assert words in msg


def test_pickled_member_message_is_the_safe_advice(tmp_path):
    path = tmp_path / "m.npz"
    np.savez(path, weights=np.array([{"a": 1}], dtype=object))
    with pytest.raises(ModelFileError) as info:
        read_npz(path, error=ModelFileError)
    msg = check_refusal(info.value, str(path), "'weights'", cls=ModelFileError)
    assert "holds Python objects (pickled data), which robodyn never loads from a file: it could " \
           "run code; fix: save numeric arrays" in msg


# ------------------------------------------------------------ zip-directory corpus


def _two_member_zip(tmp_path, method=zipfile.ZIP_STORED) -> Path:
    return write_zip(tmp_path / "log.npz", dataset_members(), method)


def test_overlapping_entries(tmp_path):
    path = _two_member_zip(tmp_path)
    patch_directory(path, 1, offset=0)  # 'q' points at the bytes of 't'
    with pytest.raises(DataError) as info:
        inspect_npz(path)
    assert "overlap" in check_refusal(info.value, str(path), "'t.npy'", "'q.npy'")


@pytest.mark.parametrize("method", [zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED])
def test_entry_larger_than_the_archive(tmp_path, method):
    path = _two_member_zip(tmp_path, method)
    patch_directory(path, 2, csize=10**8, usize=10**8)
    with pytest.raises(DataError) as info:
        read_npz(path, expect=DATASET)
    assert "more than the archive holds" in check_refusal(info.value, str(path), "'tau.npy'")


def test_stored_entry_with_inconsistent_sizes(tmp_path):
    path = _two_member_zip(tmp_path)
    patch_directory(path, 0, usize=10**9)
    with pytest.raises(DataError) as info:
        inspect_npz(path)
    assert "stored uncompressed" in check_refusal(info.value, str(path), "'t.npy'")


def test_deflated_entry_declaring_more_than_deflate_can_expand(tmp_path):
    path = _two_member_zip(tmp_path, zipfile.ZIP_DEFLATED)
    patch_directory(path, 0, usize=4 * 10**9)
    with pytest.raises(DataError) as info:
        inspect_npz(path)
    assert "more than deflate can expand" in check_refusal(info.value, str(path), "'t.npy'")


def test_encrypted_and_other_compression_methods(tmp_path):
    path = _two_member_zip(tmp_path)
    patch_directory(path, 0, flags=1)
    with pytest.raises(DataError) as info:
        inspect_npz(path)
    assert "encrypted" in check_refusal(info.value, str(path), "'t.npy'")
    path = write_zip(tmp_path / "bz.npz", dataset_members(), zipfile.ZIP_BZIP2)
    with pytest.raises(DataError) as info:
        inspect_npz(path)
    assert "compression method 12" in check_refusal(info.value, str(path), "'t.npy'")


def test_too_many_members_refused_before_the_directory_is_parsed(tmp_path):
    members = {f"a{i}.npy": npy(np.zeros(1)) for i in range(65)}
    path = write_zip(tmp_path / "many.npz", members)
    with pytest.raises(DataError) as info:
        inspect_npz(path)
    assert "65 members" in check_refusal(info.value, str(path))
    with pytest.raises(DataError, match="65 members, more than the limit of 8"):
        read_npz(path, NpzLimits(max_members=8))
    assert len(inspect_npz(path, max_members=100)) == 65


def with_zip64_end_record(path: Path) -> None:
    """Rewrite the end of a small zip the zip64 way: the classic record says 0xFFFF entries."""
    data = path.read_bytes()
    at = data.rindex(b"PK\x05\x06")
    entries, cd_size, cd_offset = struct.unpack_from("<HLL", data, at + 10)
    record = struct.pack("<4sQ2H2L4Q", b"PK\x06\x06", 44, 45, 45, 0, 0, entries, entries,
                         cd_size, cd_offset)
    locator = struct.pack("<4sLQL", b"PK\x06\x07", 0, at, 1)
    eocd = struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, 0xFFFF, 0xFFFF, cd_size, cd_offset, 0)
    path.write_bytes(data[:at] + record + locator + eocd)


def test_zip64_end_record_is_counted(tmp_path):
    good = write_zip(tmp_path / "good.npz", dataset_members())
    with_zip64_end_record(good)
    assert sorted(read_npz(good, expect=DATASET)) == ["q", "t", "tau"]
    many = write_zip(tmp_path / "many.npz", {f"a{i}.npy": npy(np.zeros(1)) for i in range(65)})
    with_zip64_end_record(many)
    with pytest.raises(DataError) as info:
        inspect_npz(many)
    assert "lists 65 members" in check_refusal(info.value, str(many))


def test_crc_mismatch_is_found_on_reading(tmp_path):
    path = write_zip(tmp_path / "log.npz", dataset_members(N=1000))
    data = bytearray(path.read_bytes())
    data[data.index(npy(np.ones((1000, 2)))) + 15000] ^= 0xFF  # flip a data byte of 'q'
    path.write_bytes(bytes(data))
    assert inspect_npz(path)["q"].shape == (1000, 2)  # headers are fine
    with pytest.raises(DataError) as info:
        read_npz(path)
    assert "damaged data" in check_refusal(info.value, str(path), "'q'")


# ------------------------------------------------------------------ expectations


def test_missing_keys_list_what_was_found(tmp_path):
    members = {"t.npy": npy(np.ones(4)), EVIL + ".npy": npy(np.ones(4))}
    path = write_zip(tmp_path / "log.npz", members)
    with pytest.raises(DataError) as info:
        read_npz(path, expect=DATASET)
    msg = check_refusal(info.value, str(path), "'q'", "'t'", "EVILEVIL…")
    assert "missing" in msg and "joint positions" in msg


@pytest.mark.parametrize("dtype", [np.complex128, np.bool_, "<U3", "S3", "<M8[s]"])
def test_non_float_weights_are_refused_not_cast(tmp_path, dtype):
    path = tmp_path / "m.npz"
    np.savez(path, weights=np.zeros((2, 3), dtype=dtype), meta=np.array("{}"))
    with pytest.raises(ModelFileError) as info:
        read_npz(path, error=ModelFileError, expect=WEIGHTS)
    msg = check_refusal(info.value, str(path), "'weights'", cls=ModelFileError)
    assert "must be float" in msg or "does not read" in msg


@pytest.mark.parametrize("key", ["t", "q", "tau"])
def test_text_where_numbers_are_expected(tmp_path, key):
    arrays = {"t": np.arange(4.0), "q": np.ones((4, 2)), "tau": np.ones((4, 2))}
    arrays[key] = arrays[key].astype(str)
    path = tmp_path / "log.npz"
    np.savez(path, **arrays)
    with pytest.raises(DataError) as info:
        read_npz(path, expect=DATASET)
    assert "real numbers" in check_refusal(info.value, str(path), f"'{key}'")


SHAPES = {
    "q-rows": ({"q": np.ones((5, 2))}, "'q'", "N = 6 from key 't'"),
    "tau-joints": ({"tau": np.ones((6, 3))}, "'tau'", "n = 2 from key 'q'"),
    "t-2d": ({"t": np.ones((6, 1))}, "'t'", "(N,) (1-D)"),
    "q-1d": ({"q": np.ones(6)}, "'q'", "(N, n) (2-D)"),
    "t-0d": ({"t": np.float64(1.0)}, "'t'", "(0-D)"),
    "meta-1d": ({"meta": np.array(["{}", "{}"])}, "'meta'", "must be ()"),
    "meta-float": ({"meta": np.float64(1.0)}, "'meta'", "must be text"),
}


@pytest.mark.parametrize("case", sorted(SHAPES))
def test_shapes_are_checked_across_members_before_reading(tmp_path, case):
    change, name, words = SHAPES[case]
    arrays = {"t": np.arange(6.0), "q": np.ones((6, 2)), "tau": np.ones((6, 2)), **change}
    path = tmp_path / "log.npz"
    np.savez(path, **arrays)
    with pytest.raises(DataError) as info:
        read_npz(path, expect=DATASET)
    assert words in check_refusal(info.value, str(path), name)


@pytest.mark.parametrize(
    "limits, arrays, words",
    [
        (NpzLimits(max_array_bytes=100), {"t": np.ones(20)}, "max_array_bytes"),
        (NpzLimits(max_total_bytes=100), {"t": np.ones(10), "q": np.ones(10)}, "max_total_bytes"),
        (NpzLimits(max_ndim=2), {"t": np.ones((1, 1, 1))}, "max_ndim = 2"),
        (NpzLimits(max_text_bytes=64), {"meta": np.array("x" * 100)}, "max_text_bytes"),
        (NpzLimits(allowed_kinds="f"), {"t": np.ones(3, dtype=int)}, "does not read"),
    ],
)
def test_limits(tmp_path, limits, arrays, words):
    path = tmp_path / "log.npz"
    np.savez(path, **arrays)
    with pytest.raises(DataError) as info:
        read_npz(path, limits)
    check_refusal(info.value, str(path))
    assert words in str(info.value)


def test_limits_are_validated():
    from robodyn.errors import SettingsError

    with pytest.raises(SettingsError, match="max_array_bytes"):
        NpzLimits(max_array_bytes=-1)


# ---------------------------------------------------------------------- good path

GOOD = {
    "float64": np.linspace(0, 1, 7),
    "float32-2d": np.arange(12, dtype=np.float32).reshape(3, 4),
    "int64": np.arange(5),
    "uint8": np.arange(5, dtype=np.uint8),
    "bool": np.array([True, False]),
    "complex": np.array([1 + 2j]),
    "big-endian": np.arange(4, dtype=">f8"),
    "fortran": np.asfortranarray(np.arange(12.0).reshape(3, 4)),
    "zero-d": np.float64(3.5),
    "empty": np.zeros((0, 3)),
    "three-d": np.arange(24.0).reshape(2, 3, 4),
    "text": np.array('{"robot": {"name": "puma560"}}'),
    "bytes": np.array([b"ab", b"c"]),
}


@pytest.mark.parametrize("save", [np.savez, np.savez_compressed])
def test_round_trip_preserves_values_dtypes_and_order(tmp_path, save):
    path = tmp_path / "good.npz"
    save(path, **{k.replace("-", "_"): v for k, v in GOOD.items()})
    out = read_npz(path)
    members = inspect_npz(path)
    assert list(out) == [k.replace("-", "_") for k in GOOD]
    for key, want in GOOD.items():
        got = out[key.replace("-", "_")]
        assert got.dtype == np.asarray(want).dtype and got.shape == np.shape(want), key
        np.testing.assert_array_equal(got, want)
        m = members[key.replace("-", "_")]
        assert isinstance(m, NpzMember) and m.nbytes == np.asarray(want).nbytes
        assert m.file_size == m.header_size + m.nbytes
    assert out["fortran"].flags.f_contiguous and members["fortran"].fortran_order


def test_dataset_expectations_pass_and_extra_members_are_not_read(tmp_path):
    path = tmp_path / "log.npz"
    np.savez_compressed(path, t=np.arange(6.0), q=np.ones((6, 2)), tau=np.ones((6, 2)),
                        meta=np.array(json.dumps({"Tp": 0.01})), extra=np.ones((1000, 1000)))
    out = read_npz(path, expect=DATASET)
    assert sorted(out) == ["meta", "q", "t", "tau"]
    assert str(out["meta"][()]) == '{"Tp": 0.01}'


@pytest.mark.parametrize("version", [(2, 0), (3, 0)])
def test_npy_format_versions_2_and_3(tmp_path, version):
    data = np.arange(6.0)
    if version == (2, 0):
        member = npy_header(data.shape, version=(2, 0)) + data.tobytes()
    else:
        text = "{'descr': '<f8', 'fortran_order': False, 'shape': (6,), }"
        text += " " * (-(12 + len(text) + 1) % 64) + "\n"
        member = raw_header(text, (3, 0)) + data.tobytes()
    path = write_zip(tmp_path / "v.npz", {"t.npy": member})
    np.testing.assert_array_equal(read_npz(path)["t"], data)


# ---------------------------------------------------- the bomb: bounded memory and work

BOMB_SHAPE = (2**27 + 2**19, 2)  # float64: 2 GiB + 8 MiB declared


def _local_and_central(name: bytes, method: int, crc: int, csize: int, usize: int, offset: int):
    local = struct.pack("<4s5H3L2H", b"PK\x03\x04", 20, 0, method, 0, 0x21, crc, csize, usize,
                        len(name), 0) + name
    central = struct.pack("<4s6H3L5H2L", b"PK\x01\x02", 20, 20, 0, method, 0, 0x21, crc, csize,
                          usize, len(name), 0, 0, 0, 0, 0, offset) + name
    return local, central


def write_bomb(path: Path, crc: int | None = None) -> Path:
    """A real, valid .npz: t (100,) and q declaring 2 GiB + 8 MiB of zeros in ~2.2 MB."""
    header = npy_header(BOMB_SHAPE)
    zeros = bytes(1 << 20)
    comp = zlib.compressobj(9, zlib.DEFLATED, -15)
    head = comp.compress(header) + comp.flush(zlib.Z_FULL_FLUSH)
    block = comp.compress(zeros) + comp.flush(zlib.Z_FULL_FLUSH)  # the same bytes for every MiB
    n_blocks = (BOMB_SHAPE[0] * BOMB_SHAPE[1] * 8) >> 20
    stream = head + block * n_blocks + comp.flush()
    usize = len(header) + (n_blocks << 20)
    if crc is None:
        crc = zlib.crc32(header)
        for _ in range(n_blocks):
            crc = zlib.crc32(zeros, crc)
    t_member = npy(np.arange(100.0))
    out, central = b"", b""
    for name, method, c, data, size in (
        (b"t.npy", 0, zlib.crc32(t_member), t_member, len(t_member)),
        (b"q.npy", 8, crc, stream, usize),
    ):
        local, entry = _local_and_central(name, method, c, len(data), size, len(out))
        out += local + data
        central += entry
    eocd = struct.pack("<4s4H2LH", b"PK\x05\x06", 0, 0, 2, 2, len(central), len(out), 0)
    path.write_bytes(out + central + eocd)
    return path


@pytest.fixture(scope="module")
def bomb(tmp_path_factory) -> Path:
    return write_bomb(tmp_path_factory.mktemp("bomb") / "bomb.npz")


def test_the_bomb_is_a_real_archive(bomb):
    assert bomb.stat().st_size < 2.5e6
    with zipfile.ZipFile(bomb) as zf:
        info = zf.getinfo("q.npy")
        assert info.file_size > 2 * 2**30
        with zf.open(info) as fp:  # its stream really inflates to the header and zeros
            assert np.lib.format.read_magic(fp) == (1, 0)
            assert np.lib.format.read_array_header_1_0(fp)[0] == BOMB_SHAPE
            assert fp.read(1 << 20) == bytes(1 << 20)
    m = inspect_npz(bomb)["q"]
    assert m.nbytes == 2 * 2**30 + 8 * 2**20 and m.compressed_size < 2.5e6


class _CountingInflater:
    """A zlib decompressor that counts the bytes it inflates (the work a bomb makes costly)."""

    def __init__(self, inner, counter: list[int]):
        self._inner, self._counter = inner, counter

    def decompress(self, *args, **kwargs):
        out = self._inner.decompress(*args, **kwargs)
        self._counter[0] += len(out)
        return out

    def flush(self, *args, **kwargs):
        out = self._inner.flush(*args, **kwargs)
        self._counter[0] += len(out)
        return out

    def __getattr__(self, name):  # eof, unconsumed_tail, unused_data
        return getattr(self._inner, name)


@pytest.fixture
def inflated(monkeypatch) -> list[int]:
    """[bytes inflated by zipfile so far]: zipfile asks zlib for a decompressor per member."""
    counter = [0]
    real = zlib.decompressobj
    monkeypatch.setattr(zlib, "decompressobj", lambda *a, **k: _CountingInflater(real(*a, **k), counter))
    return counter


def test_the_inflation_counter_sees_zipfile_reads(bomb, inflated):
    with zipfile.ZipFile(bomb) as zf, zf.open("q.npy") as fp:
        fp.read(1 << 20)
    assert 1 << 20 <= inflated[0] < 2 << 20  # so the bounds below mean something


def _peak_during(call) -> tuple[int, Exception]:
    tracemalloc.start()
    try:
        call()
    except Exception as exc:  # noqa: BLE001 - returned to the test
        caught = exc
    else:
        raise AssertionError("not refused")
    finally:
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    return peak, caught


def test_tracemalloc_sees_numpy_allocations():
    tracemalloc.start()
    a = np.ones(10**6)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak >= a.nbytes  # so the bounds below mean something


@pytest.mark.parametrize(
    "limits, expect, words",
    [
        (NpzLimits(), None, "more than the limit max_array_bytes"),
        (NpzLimits(max_array_bytes=2**33, max_total_bytes=2**34), DATASET, "N = 100 from key 't'"),
    ],
)
def test_bomb_refused_fast_with_bounded_memory(bomb, limits, expect, words, inflated):
    # fast = little work, whatever the machine's load: at most 1 MiB inflated of the 2 GiB
    # the member declares (measured: 4 KiB, its header and a first block), and at most 8 MiB allocated
    peak, exc = _peak_during(lambda: read_npz(bomb, limits, expect=expect))
    msg = check_refusal(exc, str(bomb), "'q'")
    assert words in msg
    assert inflated[0] <= 1 << 20, inflated[0]
    assert peak < 8 * 2**20, peak  # declared: 2 GiB + 8 MiB


def test_bomb_under_an_unknown_key_is_never_inflated(bomb, inflated):
    expect = {"t": ExpectedArray("f", ("N",))}
    tracemalloc.start()
    out = read_npz(bomb, expect=expect)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert list(out) == ["t"] and peak < 8 * 2**20
    assert inflated[0] <= 1 << 20, inflated[0]  # t's 100 samples and the headers, not q's zeros


def test_bomb_peak_rss_in_a_fresh_process(bomb):
    code = (
        "import resource, sys\n"
        "from robodyn.io.npz import read_npz, NpzLimits\n"
        "before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "try:\n"
        "    read_npz(sys.argv[1], NpzLimits())\n"
        "except ValueError as exc:\n"
        "    print(type(exc).__name__)\n"
        "after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss\n"
        "print(before, after)\n"
    )
    pytest.importorskip("resource")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    out = subprocess.run([sys.executable, "-c", code, str(bomb)], capture_output=True,
                         text=True, env=env, timeout=600, check=True).stdout.split()  # timeout: a hang guard only
    assert out[0] == "DataError"
    grown_kib = int(out[2]) - int(out[1])
    assert grown_kib < 64 * 1024, grown_kib  # < 64 MiB of RSS for a 2 GiB declaration


def test_header_claiming_1e10_samples_names_member_and_limit(tmp_path, inflated):
    path = write_zip(tmp_path / "log.npz", {"t.npy": npy_header((10**10,)),
                                            "q.npy": npy(np.ones((3, 1)))})
    peak, exc = _peak_during(lambda: read_npz(path, expect=DATASET))
    msg = check_refusal(exc, str(path), "'t'", "10000000000", "max_array_bytes")
    assert peak < 2**20 and inflated[0] <= 1 << 20  # refused from the header: little work, little memory
    with pytest.raises(DataError) as info:  # inspection alone: the entry cannot hold it
        inspect_npz(path)
    assert "holds 0 bytes" in check_refusal(info.value, str(path), "'t'")
    assert msg

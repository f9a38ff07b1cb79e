"""Tests of robodyn.data (Dataset, files, validation, γ), robodyn.io.atomic and robodyn.errors.

Units: t in s, q in rad, tau in N·m, γ in rad/s².
"""

from __future__ import annotations

import json
import os
import stat
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

import robodyn.data as data_mod
from robodyn.data import (
    UNIFORM_ATOL,
    UNIFORM_RTOL,
    Dataset,
    check_output_path,
    load_dataset,
    validate_arrays,
)
from robodyn.errors import (
    DataError,
    ModelFileError,
    OutputError,
    RobodynError,
    UsageError,
)
from robodyn.io.atomic import atomic_path, atomic_write, check_writable

TP = 0.01  # s
N = 10
N_JOINTS = 2


def arrays(n_samples: int = N, n: int = N_JOINTS) -> dict[str, np.ndarray]:
    """A valid (t, q, tau) with awkward floats, as a dict of fresh arrays."""
    rng = np.random.default_rng(1)
    t = np.arange(n_samples) * TP
    q = rng.normal(size=(n_samples, n)) * np.array([1.0, 1e-12, 1e12][:n] + [1.0] * max(0, n - 3))
    tau = rng.normal(size=(n_samples, n)) * 37.0
    q[0, 0] = 1.0 / 3.0
    tau[1, -1] = -0.0
    return {"t": t, "q": q, "tau": tau}


META = {
    "robot": "puma560",
    "controller": {"kind": "sliding-mode", "gains": [1.5, 2.0, 1e-300]},
    "Tp": TP,
    "seed": 7,
    "ok": True,
    "none": None,
    "text": "ünïcode, \"quotes\"\nand a newline",
}


def assert_one_line_message(exc: BaseException, *tokens: str) -> None:
    msg = str(exc)
    assert "\n" not in msg, msg
    assert "fix:" in msg, msg
    for token in tokens:
        assert token in msg, f"{token!r} not in {msg!r}"


# ------------------------------------------------------------------------- exceptions


def test_exception_hierarchy() -> None:
    for cls in (DataError, ModelFileError, UsageError):
        assert issubclass(cls, RobodynError) and issubclass(cls, ValueError)
    assert issubclass(OutputError, RobodynError) and issubclass(OutputError, OSError)
    assert issubclass(RobodynError, Exception)
    assert str(OutputError("one line")) == "one line"


# ----------------------------------------------------------------------------- Dataset


def test_dataset_properties_dtype_and_read_only() -> None:
    a = arrays()
    t_int = np.arange(5)  # integer time stamps, Tp = 1 s
    ds = Dataset(t_int, np.zeros((5, 3), dtype=np.int32), np.ones((5, 3)), {"k": 1})
    assert (ds.N, ds.n_samples, ds.n) == (5, 5, 3)
    assert ds.Tp == 1.0
    for arr in (ds.t, ds.q, ds.tau):
        assert arr.dtype == np.float64
        assert not arr.flags.writeable
        with pytest.raises(ValueError):
            arr[0] = 1.0
    with pytest.raises(AttributeError):
        ds.t = a["t"]  # type: ignore[misc]

    ds2 = Dataset(a["t"], a["q"], a["tau"])
    assert ds2.meta == {}
    assert ds2.Tp == pytest.approx(TP, rel=1e-12)
    a["q"][0, 0] = 99.0  # the Dataset holds a copy
    assert ds2.q[0, 0] == 1.0 / 3.0
    assert "N=10" in repr(ds2) and "n=2" in repr(ds2)


def test_slice_keeps_values_and_meta() -> None:
    a = arrays()
    ds = Dataset(a["t"], a["q"], a["tau"], META)
    part = ds.slice(2, 7)
    assert part.N == 5
    assert np.array_equal(part.t, a["t"][2:7])
    assert np.array_equal(part.q, a["q"][2:7])
    assert np.array_equal(part.tau, a["tau"][2:7])
    assert part.meta == META and part.meta is not ds.meta
    assert ds.slice(None, -1).N == N - 1
    with pytest.raises(DataError) as info:
        ds.slice(3, 5)
    assert_one_line_message(info.value, "Dataset.slice(3, 5)", "only 2 samples")


def test_meta_must_be_a_dict() -> None:
    a = arrays()
    with pytest.raises(DataError) as info:
        Dataset(a["t"], a["q"], a["tau"], ["not", "a", "dict"])  # type: ignore[arg-type]
    assert_one_line_message(info.value, "<array>", "meta must be a dict")


# --------------------------------------------------------------------------------- γ


def test_gamma_of_sine_matches_closed_form_within_discretisation_bound() -> None:
    tp = 0.01
    t = np.arange(501) * tp
    omega = np.array([1.0, 3.0, 7.0])  # rad/s
    q = np.sin(np.outer(t, omega))
    ds = Dataset(t, q, np.zeros_like(q))
    gamma = ds.gamma()
    assert gamma.shape == (499, 3)

    tk = t[1:-1, None]
    sin_k = np.sin(omega * tk)
    # Exact for the second difference of a sine: γ = -(4/Tp²) sin²(ωTp/2) sin(ωt).
    exact = -(4.0 / tp**2) * np.sin(omega * tp / 2.0) ** 2 * sin_k
    np.testing.assert_allclose(gamma, exact, rtol=0, atol=1e-9)
    # Against q̈ = -ω² sin(ωt): error ≤ ω⁴ Tp² / 12 |sin(ωt)| (Taylor), plus round-off.
    err = np.abs(gamma + omega**2 * sin_k)
    bound = omega**4 * tp**2 / 12.0
    assert np.all(err <= bound * np.abs(sin_k) + 1e-9)
    # ...and the O(Tp²) error is really there (a γ shifted by one sample would be ~ω³Tp off).
    assert np.all(err.max(axis=0) >= 0.9 * bound)


def test_gamma_of_quadratic_is_exactly_twice_the_curvature() -> None:
    tp = 0.01
    t = 0.5 + np.arange(101) * tp
    a = np.array([0.5, -3.0, 12.0])  # rad/s²·(1/2)
    q = a * t[:, None] ** 2 + np.array([1.0, -2.0, 0.0]) * t[:, None] + 0.25
    gamma = Dataset(t, q, np.zeros_like(q)).gamma()
    assert gamma.shape == (99, 3)
    np.testing.assert_allclose(gamma, np.broadcast_to(2.0 * a, gamma.shape), rtol=0, atol=1e-9)


def test_gamma_alignment_on_integers() -> None:
    t = np.arange(6.0)
    q = np.column_stack([t**2, t**3])
    gamma = Dataset(t, q, np.zeros_like(q)).gamma()
    # k = 1..4: second difference of t² is 2, of t³ is 6k.
    assert np.array_equal(gamma, np.column_stack([np.full(4, 2.0), 6.0 * np.arange(1, 5)]))


# ------------------------------------------------------------------------ round trips


@pytest.mark.parametrize("ext", [".npz", ".csv"])
def test_round_trip_exact_with_meta(tmp_path: Path, ext: str) -> None:
    a = arrays(n=3)
    ds = Dataset(a["t"], a["q"], a["tau"], META)
    path = tmp_path / f"log{ext}"
    ds.save(path)
    back = load_dataset(path)
    for key in ("t", "q", "tau"):
        assert np.array_equal(getattr(back, key), getattr(ds, key)), key
    assert np.signbit(back.tau[1, -1])  # -0.0 survives
    assert back.meta == META
    assert sorted(os.listdir(tmp_path)) == [f"log{ext}"]  # no temp file, no ".npz.npz"


def test_npz_layout(tmp_path: Path) -> None:
    a = arrays()
    path = tmp_path / "d.npz"
    Dataset(a["t"], a["q"], a["tau"], {"robot": "planar2"}).save(path)
    with np.load(path, allow_pickle=False) as z:
        assert sorted(z.files) == ["meta", "q", "t", "tau"]
        assert z["meta"].shape == () and z["meta"].dtype.kind == "U"
        assert json.loads(str(z["meta"])) == {"robot": "planar2"}
        assert z["q"].shape == (N, 2) and z["t"].dtype == np.float64
    # meta is optional on reading
    np.savez(tmp_path / "plain.npz", **a)
    assert load_dataset(tmp_path / "plain.npz").meta == {}


def test_csv_layout(tmp_path: Path) -> None:
    a = arrays()
    path = tmp_path / "d.csv"
    Dataset(a["t"], a["q"], a["tau"], {"robot": "planar2"}).to_csv(path)
    lines = path.read_text(encoding="utf-8").split("\n")
    assert lines[0] == '# meta: {"robot": "planar2"}'
    assert lines[1] == "t,q1,q2,tau1,tau2"
    assert len(lines) == 2 + N + 1 and lines[-1] == ""
    assert lines[2].split(",")[1] == "%.17g" % (1.0 / 3.0)


def test_csv_by_hand_comments_blank_lines_crlf(tmp_path: Path) -> None:
    path = tmp_path / "hand.csv"
    path.write_bytes(
        b"# recorded on the bench\r\n\r\nt,q1,tau1\r\n0,0.5,1\r\n# a comment\r\n0.1,0.25,2\r\n0.2,0,3\r\n\r\n"
    )
    ds = load_dataset(path)
    assert ds.meta == {}
    assert np.array_equal(ds.t, [0.0, 0.1, 0.2])
    assert np.array_equal(ds.q[:, 0], [0.5, 0.25, 0.0])
    assert np.array_equal(ds.tau[:, 0], [1.0, 2.0, 3.0])


def test_csv_degrees_converts_q_only(tmp_path: Path) -> None:
    a = arrays()
    q_deg = np.array([[10.0, -45.0]] * N) + np.arange(N)[:, None] * 1.7
    path = tmp_path / "deg.csv"
    Dataset(a["t"], q_deg, a["tau"], META).save(path)
    ds = load_dataset(path, degrees=True)
    assert np.array_equal(ds.q, np.deg2rad(q_deg))
    assert np.array_equal(ds.tau, a["tau"])
    assert np.array_equal(ds.t, a["t"])
    assert ds.meta == META


def test_degrees_with_npz_is_a_usage_error(tmp_path: Path) -> None:
    a = arrays()
    path = tmp_path / "rad.npz"
    Dataset(a["t"], a["q"], a["tau"]).save(path)
    with pytest.raises(UsageError) as info:
        load_dataset(path, degrees=True)
    assert_one_line_message(info.value, str(path), "degrees")


# --------------------------------------------------------------------------- validation


def _drop(key: str) -> Callable[[dict], dict]:
    return lambda a: {k: v for k, v in a.items() if k != key}


def _set(key: str, fn: Callable[[np.ndarray], np.ndarray]) -> Callable[[dict], dict]:
    return lambda a: {**a, key: fn(a[key])}


def _at(index: tuple, value: float) -> Callable[[np.ndarray], np.ndarray]:
    def put(x: np.ndarray) -> np.ndarray:
        x = x.copy()
        x[index] = value
        return x

    return put


def _shift_after(k: int, dt: float) -> Callable[[np.ndarray], np.ndarray]:
    def shift(t: np.ndarray) -> np.ndarray:
        t = t.copy()
        t[k:] += dt
        return t

    return shift


def _jitter(k: int, dt: float) -> Callable[[np.ndarray], np.ndarray]:
    return _at((k,), k * TP + dt)


ARRAY_CASES = {
    # id: (transform of the valid arrays, tokens the message must contain)
    "t_2d": (_set("t", lambda t: t[:, None]), ["'t'", "1-D", "(10, 1)"]),
    "q_1d": (_set("q", lambda q: q[:, 0]), ["'q'", "2-D", "(10,)"]),
    "tau_3d": (_set("tau", lambda x: x[:, :, None]), ["'tau'", "2-D", "(10, 2, 1)"]),
    "n_zero": (lambda a: {**a, "q": a["q"][:, :0], "tau": a["tau"][:, :0]}, ["'q'", "n = 0"]),
    "n_mismatch": (_set("tau", lambda x: x[:, :1]), ["n mismatch", "'q' has 2", "'tau' has 1"]),
    "length_mismatch": (_set("q", lambda q: q[:-1]), ["length mismatch", "'t' has 10", "'q' has 9"]),
    "too_few": (lambda a: {k: v[:2] for k, v in a.items()}, ["only 2 samples", "at least 3"]),
    "nan_q": (_set("q", _at((5, 1), np.nan)), ["'q'", "nan", "sample 5", "'q2'"]),
    "inf_tau": (_set("tau", _at((7, 0), -np.inf)), ["'tau'", "-inf", "sample 7", "'tau1'"]),
    "nan_t": (_set("t", _at((3,), np.nan)), ["'t'", "nan", "sample 3"]),
    "t_decreasing": (_set("t", _at((4,), 0.0)), ["'t'", "strictly increasing", "sample 4"]),
    "t_repeated": (_set("t", _at((6,), 5 * TP)), ["'t'", "strictly increasing", "sample 6"]),
    "t_gap": (_set("t", _shift_after(6, 0.5 * TP)), ["'t'", "not uniform", "sample 6", "1e-06*Tp + 1e-09 s"]),
    # tolerance at Tp = 0.01 s: 1e-6 * 0.01 + 1e-9 = 1.1e-8 s; 2e-8 s of jitter is refused
    "t_jitter": (_set("t", _jitter(6, 2e-8)), ["'t'", "not uniform", "sample 6"]),
    "t_text": (_set("t", lambda t: t.astype(str)), ["'t'", "dtype"]),
}


#: In a file, shape mismatches are found from the .npy headers, before any array is read.
NPZ_HEADER_TOKENS = {
    "n_mismatch": ["with n the same", "key 'tau' has shape (10, 1)", "from key 'q'"],
    "length_mismatch": ["with N the same", "key 'q' has shape (9, 2)", "from key 't'"],
}


@pytest.mark.parametrize("case", sorted(ARRAY_CASES))
def test_npz_validation_failures(tmp_path: Path, case: str) -> None:
    transform, tokens = ARRAY_CASES[case]
    tokens = NPZ_HEADER_TOKENS.get(case, tokens)
    path = tmp_path / f"bad_{case}.npz"
    np.savez(path, **transform(arrays()))
    with pytest.raises(DataError) as info:
        load_dataset(path)
    assert_one_line_message(info.value, str(path), *tokens)


@pytest.mark.parametrize("case", sorted(ARRAY_CASES))
def test_array_validation_failures(case: str) -> None:
    transform, tokens = ARRAY_CASES[case]
    a = transform(arrays())
    with pytest.raises(DataError) as info:
        Dataset(a["t"], a["q"], a["tau"])
    assert_one_line_message(info.value, "<array>", *tokens)
    with pytest.raises(DataError) as info:
        validate_arrays(a["t"], a["q"], a["tau"], source="robot.log")
    assert_one_line_message(info.value, "robot.log", *tokens)


def test_uniform_tolerance_accepts_small_jitter() -> None:
    assert (UNIFORM_RTOL, UNIFORM_ATOL) == (1e-6, 1e-9)
    a = arrays()
    # 5e-9 s of jitter moves two steps by 5e-9 s < 1.1e-8 s: accepted
    t = _jitter(6, 5e-9)(a["t"])
    validate_arrays(t, a["q"], a["tau"], source="<array>")
    assert Dataset(t, a["q"], a["tau"]).N == N


NPZ_ONLY_CASES = {
    "missing_t": (_drop("t"), ["key 't' is missing", "'q'", "'tau'"]),
    "missing_q": (_drop("q"), ["key 'q' is missing"]),
    "missing_tau": (_drop("tau"), ["key 'tau' is missing", "N·m"]),
    "object_q": (_set("q", lambda q: np.array(list(q), dtype=object)), ["key 'q'", "pickled data"]),
    "meta_not_json": (lambda a: {**a, "meta": np.array("{robot: puma}")}, ["key 'meta'", "not valid JSON"]),
    "meta_list": (lambda a: {**a, "meta": np.array("[1, 2]")}, ["key 'meta'", "not an object"]),
    "meta_array": (lambda a: {**a, "meta": np.array(["{}", "{}"])}, ["key 'meta'", "0-D"]),
    "meta_number": (lambda a: {**a, "meta": np.array(3.0)}, ["key 'meta'", "must be text"]),
}


@pytest.mark.parametrize("case", sorted(NPZ_ONLY_CASES))
def test_npz_file_failures(tmp_path: Path, case: str) -> None:
    transform, tokens = NPZ_ONLY_CASES[case]
    path = tmp_path / f"bad_{case}.npz"
    np.savez(path, **transform(arrays()))
    with pytest.raises(DataError) as info:
        load_dataset(path)
    assert_one_line_message(info.value, str(path), *tokens)


def test_npz_not_an_archive(tmp_path: Path) -> None:
    path = tmp_path / "junk.npz"
    path.write_bytes(b"hello, not a zip")
    with pytest.raises(DataError) as info:
        load_dataset(path)
    assert_one_line_message(info.value, str(path), "not an .npz")
    np.save(tmp_path / "single.npy", np.zeros(3))
    os.replace(tmp_path / "single.npy", tmp_path / "single.npz")
    with pytest.raises(DataError) as info:
        load_dataset(tmp_path / "single.npz")
    assert_one_line_message(info.value, "single.npz", ".npy")


GOOD_ROWS = "".join(f"{k * TP!r},{0.1 * k},{-0.2 * k},{k},{2 * k}\n" for k in range(5))

CSV_CASES = {
    # id: (file text, tokens the message must contain)
    "missing_tau2": ("t,q1,q2,tau1\n0,1,2,3\n", ["q1..q2", "tau1..tau1", "'tau2'"]),
    "missing_q2": ("t,q1,tau1,tau2\n0,1,2,3\n", ["q1..q1", "'q2'"]),
    "q_gap": ("t,q1,q3,tau1,tau2\n", ["missing column 'q2'"]),
    "duplicated": ("t,q1,q1,tau1,tau2\n", ["duplicated column 'q1'", "columns 2 and 3"]),
    "wrong_order": ("t,tau1,q1\n0,1,2\n", ["column 2 is 'tau1' but must be 'q1'"]),
    "t_last": ("q1,q2,tau1,tau2,t\n", ["column 1 is 'q1' but must be 't'"]),
    "unknown": ("t,q1,x,tau1\n", ["unknown column 'x'", "column 3"]),
    "missing_t": ("q1,tau1\n", ["missing column 't'"]),
    "no_joints": ("t\n0\n0.1\n0.2\n", ["missing column 'q1'"]),
    "empty_name": ("t,q1,,tau1\n", ["column 3 has an empty name"]),
    "non_numeric": (
        "t,q1,q2,tau1,tau2\n" + GOOD_ROWS.replace("0.30000000000000004,-0.6", "abc,-0.6"),
        ["line 5 (sample 3)", "column 'q1'", "'abc'"],
    ),
    "empty_cell": (
        "t,q1,q2,tau1,tau2\n" + GOOD_ROWS.replace(",4,8\n", ",,8\n"),
        ["line 6 (sample 4)", "column 'tau1'", "empty cell"],
    ),
    "short_row": (
        "t,q1,q2,tau1,tau2\n" + GOOD_ROWS.replace(",2,4\n", ",2\n"),
        ["line 4 (sample 2)", "4 cells", "5 columns"],
    ),
    "long_rows": ("t,q1,tau1\n0,1,2,3\n0.1,1,2,3\n0.2,1,2,3\n", ["line 2 (sample 0)", "4 cells"]),
    "nan_cell": (
        "t,q1,q2,tau1,tau2\n" + GOOD_ROWS.replace(",-0.8,4,", ",nan,4,"),
        ["'q'", "sample 4", "'q2'"],
    ),
    "non_uniform": ("t,q1,tau1\n0,0,0\n0.1,0,0\n0.2,0,0\n0.35,0,0\n", ["not uniform", "sample 3"]),
    "empty_file": ("", ["no header"]),
    "comments_only": ("# meta: {}\n# nothing else\n", ["no header"]),
    "header_only": ("t,q1,tau1\n", ["only 0 samples"]),
    "bad_meta": ("# meta: {oops}\nt,q1,tau1\n", ["meta (line 1)", "not valid JSON"]),
    "meta_not_object": ("# meta: [1]\nt,q1,tau1\n", ["meta (line 1)", "not an object"]),
    "two_meta": ("# meta: {}\n# meta: {}\nt,q1,tau1\n", ["second '# meta:' line", "lines 1 and 2"]),
}


@pytest.mark.parametrize("case", sorted(CSV_CASES))
def test_csv_validation_failures(tmp_path: Path, case: str) -> None:
    text, tokens = CSV_CASES[case]
    path = tmp_path / f"bad_{case}.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(DataError) as info:
        load_dataset(path)
    assert_one_line_message(info.value, str(path), *tokens)


def test_csv_good_rows_fixture_is_valid(tmp_path: Path) -> None:
    path = tmp_path / "good.csv"
    path.write_text("t,q1,q2,tau1,tau2\n" + GOOD_ROWS, encoding="utf-8")
    ds = load_dataset(path)
    assert ds.N == 5 and ds.n == 2 and ds.q[3, 0] == 0.30000000000000004


@pytest.mark.parametrize("name", ["log.txt", "log", "log.npy"])
def test_unknown_extension(tmp_path: Path, name: str) -> None:
    a = arrays()
    ds = Dataset(a["t"], a["q"], a["tau"])
    path = tmp_path / name
    for call in (lambda: ds.save(path), lambda: load_dataset(path), lambda: check_output_path(path)):
        with pytest.raises(DataError) as info:
            call()
        assert_one_line_message(info.value, str(path), ".npz or .csv")
    assert os.listdir(tmp_path) == []


def test_missing_input_file(tmp_path: Path) -> None:
    path = tmp_path / "absent.csv"
    with pytest.raises(DataError) as info:
        load_dataset(path)
    assert_one_line_message(info.value, str(path), "no such file")


# -------------------------------------------------------------------------------- meta


@pytest.mark.parametrize("ext", [".npz", ".csv"])
@pytest.mark.parametrize(
    ("meta", "token"),
    [
        ({"q0": np.zeros(2)}, "ndarray"),
        ({"seed": np.int64(3)}, "int64"),
        ({"Tp": float("nan")}, "JSON-serialisable"),
        ({"gains": {1: 2.0}}, "meta key 1"),
    ],
    ids=["ndarray", "numpy_int", "nan", "int_key"],
)
def test_meta_not_json_writes_nothing(tmp_path: Path, ext: str, meta: dict, token: str) -> None:
    a = arrays()
    ds = Dataset(a["t"], a["q"], a["tau"], meta)
    path = tmp_path / f"out{ext}"
    with pytest.raises(DataError) as info:
        ds.save(path)
    assert_one_line_message(info.value, str(path), "meta", token)
    assert os.listdir(tmp_path) == []
    path.write_bytes(b"old")
    with pytest.raises(DataError):
        ds.save(path)
    assert path.read_bytes() == b"old" and os.listdir(tmp_path) == [path.name]


# ---------------------------------------------------------------------- atomic writes


def test_atomic_write_creates_file_with_umask_permissions(tmp_path: Path) -> None:
    target = tmp_path / "f.bin"
    assert atomic_write(target, lambda f: f.write(b"abc")) == target
    assert target.read_bytes() == b"abc"
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(target.stat().st_mode) == 0o666 & ~umask
    atomic_write(target, lambda f: f.write("é\n"), text=True)
    assert target.read_bytes() == "é\n".encode()
    assert os.listdir(tmp_path) == ["f.bin"]


@pytest.mark.parametrize("error", [RuntimeError("boom"), OSError(28, "No space left on device")])
def test_atomic_write_failure_keeps_old_bytes_and_leaves_nothing(tmp_path: Path, error: Exception) -> None:
    target = tmp_path / "keep.npz"
    target.write_bytes(b"old bytes")

    def half_write(f) -> None:
        f.write(b"new partial")
        f.flush()
        raise error

    expected = OutputError if isinstance(error, OSError) else RuntimeError
    with pytest.raises(expected) as info:
        atomic_write(target, half_write)
    assert target.read_bytes() == b"old bytes"
    assert os.listdir(tmp_path) == ["keep.npz"]
    if expected is OutputError:
        assert_one_line_message(info.value, str(target), "No space left")


def test_dataset_save_failure_mid_write_keeps_old_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    a = arrays()
    ds = Dataset(a["t"], a["q"], a["tau"])
    target = tmp_path / "d.npz"
    ds.save(target)
    old = target.read_bytes()

    def broken_savez(f, **kw) -> None:
        f.write(b"PK\x03\x04 half a zip")
        raise KeyboardInterrupt

    monkeypatch.setattr(data_mod.np, "savez", broken_savez)
    with pytest.raises(KeyboardInterrupt):
        ds.save(target)
    assert target.read_bytes() == old and os.listdir(tmp_path) == ["d.npz"]


def test_atomic_path(tmp_path: Path) -> None:
    target = tmp_path / "m.npz"
    with atomic_path(target) as tmp:
        assert tmp.parent == tmp_path and tmp.suffix == ".npz" and tmp != target
        np.savez(tmp, w=np.arange(3))  # a file-name writer: the suffix stops ".npz.npz"
    with np.load(target) as z:
        assert np.array_equal(z["w"], np.arange(3))
    old = target.read_bytes()
    with pytest.raises(ValueError, match="boom"):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"partial")
            raise ValueError("boom")
    assert target.read_bytes() == old and os.listdir(tmp_path) == ["m.npz"]


def test_missing_directory_is_a_one_line_output_error(tmp_path: Path) -> None:
    target = tmp_path / "no" / "such" / "dir" / "out.npz"
    a = arrays()
    calls = [
        lambda: check_writable(target),
        lambda: check_output_path(target),
        lambda: atomic_write(target, lambda f: f.write(b"x")),
        lambda: Dataset(a["t"], a["q"], a["tau"]).save(target),
    ]
    for call in calls:
        with pytest.raises(OutputError) as info:
            call()
        assert isinstance(info.value, RobodynError) and isinstance(info.value, OSError)
        assert_one_line_message(info.value, str(target), "does not exist", "mkdir -p")
    assert os.listdir(tmp_path) == []


def test_target_is_a_directory(tmp_path: Path) -> None:
    with pytest.raises(OutputError) as info:
        check_writable(tmp_path)
    assert_one_line_message(info.value, str(tmp_path), "is a directory")


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="root ignores permissions")
def test_read_only_directory(tmp_path: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(0o500)
    try:
        with pytest.raises(OutputError) as info:
            check_writable(locked / "out.csv")
        assert_one_line_message(info.value, str(locked / "out.csv"), "not writable")
    finally:
        locked.chmod(0o700)

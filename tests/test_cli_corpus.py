"""Hostile and broken files through the real command line: every case ends with exit 2 and
one line naming the problem and the fix, no traceback, no output file written or changed,
no temporary file left.

The archive-level corpus of ``test_io_npz.py`` (whole files that are not archives, hostile
members) is reused here as dataset files and as model files; CSV, meta and model-state cases
are added.
"""

from __future__ import annotations

import io
import json
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

import robodyn as rd
from robodyn.cli import main
from robodyn.trajectories import CosineTrajectory

sys.path.insert(0, str(Path(__file__).parent))
from test_io_npz import MEMBER_CASES, WHOLE_FILE, write_zip  # noqa: E402

SENTINEL = b"do not touch\n"


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    folder = tmp_path_factory.mktemp("corpus")
    robot = rd.robots.planar2()
    trajectory = CosineTrajectory(q_min=(-1.0, -1.5), q_max=(1.0, 1.5), omega=(1.3, 2.1), phi=(0.0, 0.5))
    data = rd.simulate(robot, trajectory, rd.SlidingMode(robot, switching="saturation"), T=1.0, progress=False)
    data.save(folder / "data.npz")
    rd.IIM(epochs=2, progress=False).fit(data).save(folder / "model.npz")
    return folder, data


def _contract(capsys, argv, outputs: list[Path]) -> str:
    for out in outputs:
        out.write_bytes(SENTINEL)
    code = main([str(a) for a in argv])
    _, err = capsys.readouterr()
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("robodyn: error: ") and "Traceback" not in err, err
    assert "fix" in err, err
    assert "allow_pickle" not in err
    for out in outputs:
        assert out.read_bytes() == SENTINEL, out
    folder = outputs[0].parent
    assert not [p for p in folder.iterdir() if ".tmp" in p.name]
    return err


def _as_data_verbs(good_folder: Path, bad: Path, out: Path) -> list[list]:
    model = good_folder / "model.npz"
    return [
        ["train", "--model", "niim", "--data", bad, "--epochs", "1", "--out", out.with_suffix(".npz")],
        ["evaluate", "--model", model, "--data", bad, "--json", out.with_suffix(".json")],
        ["predict", "--model", model, "--data", bad, "--out", out.with_suffix(".csv")],
    ]


@pytest.mark.parametrize("case", sorted(WHOLE_FILE))
def test_files_that_are_not_archives(good, tmp_path, capsys, case):
    write, _ = WHOLE_FILE[case]
    bad = tmp_path / "bad.npz"
    write(bad)
    for argv in _as_data_verbs(good[0], bad, tmp_path / "out"):
        _contract(capsys, argv, [Path(argv[-1])])
    _contract(capsys, ["evaluate", "--model", bad, "--data", good[0] / "data.npz", "--json", tmp_path / "s.json"],
              [tmp_path / "s.json"])


@pytest.mark.parametrize("case", sorted(MEMBER_CASES))
def test_archives_with_hostile_members(good, tmp_path, capsys, case):
    members, _, _ = MEMBER_CASES[case]
    bad = write_zip(tmp_path / "bad.npz", members)
    for argv in _as_data_verbs(good[0], bad, tmp_path / "out"):
        _contract(capsys, argv, [Path(argv[-1])])
    _contract(capsys, ["predict", "--model", bad, "--data", good[0] / "data.npz", "--out", tmp_path / "p.csv"],
              [tmp_path / "p.csv"])


def _npz(path: Path, **arrays) -> Path:
    np.savez(path, **arrays)
    return path


def _dataset_arrays(data, **changes):
    arrays = {"t": data.t, "q": data.q, "tau": data.tau}
    arrays.update(changes)
    return {k: v for k, v in arrays.items() if v is not None}


META_CASES = {
    "deep": "[" * 100000 + "]" * 100000,
    "list": "[1, 2]",
    "string": '"puma560"',
    "nan": '{"Tp": NaN}',
    "big-int": '{"seed": ' + "9" * 5000 + "}",
    "robot-number": '{"robot": 7}',
    "Tp-string": '{"Tp": "0.01"}',
    "Tp-negative": '{"Tp": -1}',
    "seed-bool": '{"seed": true}',
    "episodes-decreasing": '{"episodes": [0, 10, 5]}',
    "duplicate-key": '{"seed": 1, "seed": 2}',
    "huge": '{"x": "' + "a" * (2 * 2**20) + '"}',
}


@pytest.mark.parametrize("case", sorted(META_CASES))
def test_dataset_meta_that_is_not_what_robodyn_reads(good, tmp_path, capsys, case):
    folder, data = good
    bad = _npz(tmp_path / "bad.npz", **_dataset_arrays(data), meta=np.array(META_CASES[case]))
    for argv in _as_data_verbs(folder, bad, tmp_path / "out"):
        _contract(capsys, argv, [Path(argv[-1])])


ARRAY_CASES = {
    "nan-in-q": lambda d: dict(q=np.where(np.arange(d.N)[:, None] == 5, np.nan, d.q)),
    "inf-in-tau": lambda d: dict(tau=np.where(np.arange(d.N)[:, None] == 7, np.inf, d.tau)),
    "complex-q": lambda d: dict(q=d.q.astype(complex)),
    "text-t": lambda d: dict(t=d.t.astype(str)),
    "bool-tau": lambda d: dict(tau=d.tau > 0),
    "two-samples": lambda d: dict(t=d.t[:2], q=d.q[:2], tau=d.tau[:2]),
    "t-3d": lambda d: dict(t=d.t[:, None, None]),
    "decreasing-t": lambda d: dict(t=d.t[::-1]),
    "jitter": lambda d: dict(t=d.t + np.where(np.arange(d.N) == 9, 1e-4, 0.0)),
    "no-joints": lambda d: dict(q=np.zeros((d.N, 0)), tau=np.zeros((d.N, 0))),
    "three-joints": lambda d: dict(q=np.hstack([d.q, d.q[:, :1]]), tau=np.hstack([d.tau, d.tau[:, :1]])),
    "missing-tau": lambda d: dict(tau=None),
    "other-Tp": lambda d: dict(t=2 * d.t),
}


@pytest.mark.parametrize("case", sorted(ARRAY_CASES))
def test_dataset_arrays_the_model_or_robodyn_cannot_use(good, tmp_path, capsys, case):
    folder, data = good
    bad = _npz(tmp_path / "bad.npz", **_dataset_arrays(data, **ARRAY_CASES[case](data)))
    model = folder / "model.npz"
    _contract(capsys, ["evaluate", "--model", model, "--data", bad, "--json", tmp_path / "s.json"],
              [tmp_path / "s.json"])
    _contract(capsys, ["predict", "--model", model, "--data", bad, "--out", tmp_path / "p.csv"],
              [tmp_path / "p.csv"])


CSV_CASES = {
    "foreign-header": "time,joint1_pos,joint2_pos,joint1_effort,joint2_effort\n0,0,0,0,0\n0.01,0,0,0,0\n0.02,0,0,0,0\n",
    "text-cell": "t,q1,q2,tau1,tau2\n0,0,0,0,0\n0.01,abc,0,0,0\n0.02,0,0,0,0\n",
    "short-row": "t,q1,q2,tau1,tau2\n0,0,0,0,0\n0.01,0,0\n0.02,0,0,0,0\n",
    "only-header": "t,q1,q2,tau1,tau2\n",
    "empty": "",
    "binary": "\x00\x01\x02garbage\xff",
    "deep-meta": "# meta: " + "{\"a\":" * 50000 + "1" + "}" * 50000 + "\nt,q1,tau1\n0,0,0\n0.01,0,0\n0.02,0,0\n",
    "meta-wrong-type": '# meta: {"Tp": "fast"}\nt,q1,tau1\n0,0,0\n0.01,0,0\n0.02,0,0\n',
    "password-file": "root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1:daemon:/usr/sbin:/usr/sbin/nologin\n",
    "nan-cell": "t,q1,tau1\n0,0,0\n0.01,nan,0\n0.02,0,0\n",
}


@pytest.mark.parametrize("case", sorted(CSV_CASES))
def test_csv_files_that_are_not_datasets(good, tmp_path, capsys, case):
    bad = tmp_path / "bad.csv"
    text = CSV_CASES[case]
    bad.write_bytes(text.encode("utf-8", "surrogateescape") if case != "binary" else text.encode("latin-1"))
    err = _contract(capsys, ["train", "--model", "iim", "--data", bad, "--epochs", "1", "--out", tmp_path / "m.npz"],
                    [tmp_path / "m.npz"])
    if case == "password-file":
        assert "/bin/bash" not in err and "daemon" not in err  # the file's text is not echoed


def _model_with(good_folder: Path, tmp_path: Path, change) -> Path:
    with zipfile.ZipFile(good_folder / "model.npz") as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    meta = json.loads(np.load(io.BytesIO(members["meta.npy"]), allow_pickle=False)[()])
    arrays = {name[:-4]: np.load(io.BytesIO(raw), allow_pickle=False) for name, raw in members.items()
              if name != "meta.npy"}
    change(meta, arrays)
    path = tmp_path / "bad_model.npz"
    np.savez(path, meta=np.array(json.dumps(meta)), **arrays)
    return path


MODEL_CASES = {
    "Tp-nan": lambda m, a: m.update(Tp=float("nan")) if False else m.update(Tp="nan"),
    "Tp-zero": lambda m, a: m.update(Tp=0),
    "n-huge": lambda m, a: m.update(n=10**6),
    "n-string": lambda m, a: m.update(n="2"),
    "version-future": lambda m, a: m.update(format_version=99),
    "kind-unknown": lambda m, a: m.update(kind="GPT"),
    "params-list": lambda m, a: m.update(params=[1, 2]),
    "hidden-huge": lambda m, a: m["params"].update(hidden=[10**6]),
    "hidden-string": lambda m, a: m["params"].update(hidden="2"),
    "lm-bad": lambda m, a: m["params"].update(lm={"LMSettings": {"mu": -1}}),
    "weights-nan": lambda m, a: a["weights"].__setitem__((0, 0), np.nan),
    "weights-complex": lambda m, a: a.update(weights=a["weights"].astype(complex)),
    "weights-int": lambda m, a: a.update(weights=a["weights"].astype(np.int64)),
    "weights-shape": lambda m, a: a.update(weights=a["weights"][:, :-1]),
    "weights-missing": lambda m, a: a.pop("weights"),
    "state-training-list": lambda m, a: m["state"].update(training=[1]),
}


@pytest.mark.parametrize("case", sorted(MODEL_CASES))
def test_model_files_that_robodyn_cannot_trust(good, tmp_path, capsys, case):
    folder, _ = good
    bad = _model_with(folder, tmp_path, MODEL_CASES[case])
    _contract(capsys, ["evaluate", "--model", bad, "--data", folder / "data.npz", "--json", tmp_path / "s.json"],
              [tmp_path / "s.json"])


OPTION_CASES = [
    ["train", "--model", "niim", "--data", "{data}", "--epochs", "-5", "--out", "{out}.npz"],
    ["train", "--model", "niim", "--data", "{data}", "--hidden", "0", "--out", "{out}.npz"],
    ["train", "--model", "niim", "--data", "{data}", "--seed", "-1", "--out", "{out}.npz"],
    ["train", "--model", "niim", "--data", "{data}", "--degrees", "--out", "{out}.npz"],
    ["train", "--model", "niim", "--data", "{data}", "--out", "{data}"],
    ["simulate", "--preset", "paper-train", "--noise-deg", "inf", "--out", "{out}.npz"],
    ["simulate", "--preset", "paper-train", "--robot", "/etc/passwd", "--out", "{out}.npz"],
    ["evaluate", "--model", "{model}", "--data", "{data}", "--json", "{out}.txt"],
    ["evaluate", "--model", "{model}", "--data", "{data}", "--robot", "ghost", "--json", "{out}.json"],
    ["reproduce", "--seeds", "0", "--out", "{out}"],
    ["reproduce", "--epochs", "99999999999", "--out", "{out}"],
]


@pytest.mark.parametrize("argv", OPTION_CASES, ids=lambda a: "-".join(x.strip("-") for x in a[:4]))
def test_options_are_refused_before_any_file_is_read(good, tmp_path, capsys, argv):
    folder, _ = good
    out = tmp_path / "out"
    filled = [a.format(data=folder / "data.npz", model=folder / "model.npz", out=out) for a in argv]
    outputs = [Path(a) for a in filled if a.startswith(str(out)) and Path(a).suffix]
    if not outputs:
        outputs = [tmp_path / "untouched.bin"]
    _contract(capsys, filled, outputs)
    assert (folder / "data.npz").stat().st_size > 0

"""robodyn sweep: a grid of fits on a real two-worker Dask cluster equals the in-process run,
number for number; a spec is checked like any untrusted file."""

from __future__ import annotations

import json

import numpy as np
import pytest

import robodyn as rd
from robodyn.cli import main
from robodyn.sweep import run_sweep
from robodyn.sweep_spec import MAX_SPEC_BYTES, load_spec
from robodyn.trajectories import CosineTrajectory

SPEC = {"data": "train.npz", "validation": "test.npz", "models": ["niim", "iim"], "seeds": [0, 1], "epochs": 3}


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """Two short planar-arm records (0.5 s each, 50 samples) and the spec beside them."""
    path = tmp_path_factory.mktemp("sweep")
    arm = rd.robots.planar2()
    for name, traj in (("train", CosineTrajectory(q_min=(-0.5, 0.2), q_max=(0.7, 1.4), omega=(1.3, 2.1),
                                                  phi=(0.0, 0.5))),
                       ("test", CosineTrajectory(q_min=(-0.4, 0.3), q_max=(0.6, 1.2), omega=(1.1, 2.5),
                                                 phi=(0.2, 0.1)))):
        rd.simulate(arm, traj, rd.SlidingMode(arm), Tp=0.01, T=0.5, progress=False).save(path / f"{name}.npz")
    (path / "spec.json").write_text(json.dumps(SPEC))
    return path


def _arrays(path):
    with np.load(path, allow_pickle=False) as f:
        return {key: f[key] for key in f.files if key != "meta"}


def test_a_two_worker_cluster_gives_the_in_process_numbers(folder, capsys):
    distributed = pytest.importorskip("distributed")
    assert main(["sweep", str(folder / "spec.json"), "--out", str(folder / "local")]) == 0
    assert "in-process" in capsys.readouterr().out
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        with distributed.Client(cluster) as client:
            client.wait_for_workers(2, timeout=300)  # on a loaded machine the second may register late
            addresses = set(client.scheduler_info()["workers"])
        summary = run_sweep(load_spec(folder / "spec.json"), folder / "cluster", scheduler=cluster.scheduler_address)
    assert len(addresses) == 2
    # both workers fitted cells, and nothing ran in this process
    assert set(summary["workers"].values()) == addresses
    names = [f"{kind}-seed{seed}" for kind in SPEC["models"] for seed in SPEC["seeds"]]
    assert summary["cells"] == names
    for name in names:
        local, remote = folder / "local" / "cells", folder / "cluster" / "cells"
        # every score, in the whole file, equal to the last bit
        assert json.loads((local / f"{name}.json").read_text()) == json.loads((remote / f"{name}.json").read_text())
        a, b = _arrays(local / f"{name}.npz"), _arrays(remote / f"{name}.npz")
        assert a.keys() == b.keys() and a
        for key in a:
            np.testing.assert_array_equal(a[key], b[key])
    local_summary = json.loads((folder / "local" / "summary.json").read_text())
    assert local_summary == json.loads((folder / "cluster" / "summary.json").read_text())
    # the summary is the median over the seeds of the cells' own scores
    cells = [json.loads((folder / "local" / "cells" / f"niim-seed{s}.json").read_text()) for s in SPEC["seeds"]]
    expected = np.median([c["scores"]["validation"]["Qav_deg"] for c in cells], axis=0)
    np.testing.assert_array_equal(local_summary["table"]["niim"]["validation"]["Qav_deg"]["median"], expected)
    # a model file of a cell is a model robodyn loads and uses
    model = rd.load_model(folder / "local" / "cells" / "iim-seed1.npz")
    assert model.predict(rd.load_dataset(folder / "test.npz")).shape == (48, 2)


@pytest.mark.parametrize("change, needle", [
    ({"epoch": 3}, "unknown key 'epoch'"),
    ({"models": ["rigid-body"]}, "spec.models"),
    ({"models": []}, "spec.models is empty"),
    ({"seeds": [0, 0]}, "spec.seeds names one value twice"),
    ({"seeds": [-1]}, "spec.seeds"),
    ({"epochs": 0}, "spec.epochs"),
    ({"epochs": "20"}, "spec.epochs"),
    ({"hidden": [0]}, "spec.hidden"),
    ({"discretisation": "euler"}, "spec.discretisation"),
    ({"free_run": 1}, "spec.free_run"),
    ({"data": "train.txt"}, "not a dataset file"),
    ({"validation": None}, "spec.validation"),
])
def test_a_bad_spec_is_refused_in_one_line_before_any_output(folder, tmp_path, capsys, change, needle):
    spec = {**SPEC, **change}
    spec = {key: value for key, value in spec.items() if value is not None}
    path = folder / f"bad-{abs(hash(json.dumps(change, sort_keys=True)))}.json"
    path.write_text(json.dumps(spec))
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("robodyn: error: ") and needle in err and "fix:" in err
    assert not out.exists()


@pytest.mark.parametrize("content, needle", [
    (b"[1, 2]", "object"),
    (b"{\"data\": ", "JSON"),
    (b" " * (MAX_SPEC_BYTES + 1) + b"{}", f"more than {MAX_SPEC_BYTES}"),
])
def test_a_spec_that_is_not_a_small_json_object_is_refused(tmp_path, capsys, content, needle):
    path = tmp_path / "spec.json"
    path.write_bytes(content)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err
    assert not (tmp_path / "out").exists()


def test_missing_data_are_refused_before_the_output_folder_is_made(folder, tmp_path, capsys):
    path = folder / "missing.json"
    path.write_text(json.dumps({**SPEC, "validation": "absent.npz"}))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "absent.npz: no such file" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_validation_data_of_another_robot_are_refused_before_any_output(folder, tmp_path, capsys):
    arm = rd.robots.puma560()
    rd.simulate(arm, rd.paper.test_trajectory(), rd.SlidingMode(arm), Tp=0.01, T=0.05,
                progress=False).save(tmp_path / "puma.npz")
    path = tmp_path / "spec.json"
    path.write_text(json.dumps({**SPEC, "data": str(folder / "train.npz"), "validation": "puma.npz"}))
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    assert "has 6 joints" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_an_unreachable_scheduler_is_refused_before_any_output(folder, tmp_path, capsys, monkeypatch):
    pytest.importorskip("distributed")
    import robodyn.parallel

    monkeypatch.setattr(robodyn.parallel, "CONNECT_TIMEOUT", 1)  # port 9 (discard) is closed here: no wait
    code = main(["sweep", str(folder / "spec.json"), "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "cannot reach the scheduler" in err and err.count("\n") == 1
    assert not (tmp_path / "o").exists()


def test_paths_are_taken_from_the_spec_folder_or_as_absolute(folder, tmp_path):
    relative = load_spec(folder / "spec.json")
    assert relative.data == folder / "train.npz" and relative.validation == folder / "test.npz"
    other = tmp_path / "elsewhere.json"
    other.write_text(json.dumps({**SPEC, "data": str(folder / "train.npz")}))
    spec = load_spec(other)
    assert spec.data == folder / "train.npz" and spec.validation == tmp_path / "test.npz"
    assert [c.name for c in spec.cells] == ["niim-seed0", "niim-seed1", "iim-seed0", "iim-seed1"]


def test_reproduce_on_a_two_worker_cluster_equals_the_run_in_this_process(tmp_path, capsys):
    # issue 20: reproduce --scheduler; the simulations and the fits run on the cluster's workers
    distributed = pytest.importorskip("distributed")
    short = ["reproduce", "--seeds", "2", "--epochs", "3", "--no-beyond"]
    assert main([*short, "--out", str(tmp_path / "local")]) == 0
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        assert main([*short, "--scheduler", cluster.scheduler_address, "--out", str(tmp_path / "cluster")]) == 0
        with distributed.Client(cluster) as client:
            executed = client.run(lambda dask_worker: dask_worker.state.executed_count)
    capsys.readouterr()
    assert len(executed) == 2 and all(count > 0 for count in executed.values()), executed  # both worked
    local, remote = (_untimed(json.loads((tmp_path / part / "results.json").read_text()))
                     for part in ("local", "cluster"))
    for key in ("robodyn", "floors", "findings", "settings"):  # every number but times, to the last bit
        assert local[key] == remote[key], key


def _untimed(value):
    """``value`` without its wall times (``*time_s`` keys), which differ from run to run."""
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items() if not k.endswith("time_s")}
    if isinstance(value, list):
        return [_untimed(v) for v in value]
    return value

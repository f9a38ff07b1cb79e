"""The reproduction: files, keys, the computed finding about the paper's IIM rows, the
figures' captions and seeds, the provenance."""

import json
import re

import numpy as np
import pytest

from robodyn.paper import TABLE2
from robodyn.reproduction.reproduce import ReproductionSettings, reproduce


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reproduce")
    outcome = reproduce(ReproductionSettings(seeds=3, epochs=3, beyond=None), out, progress=False)
    return out, outcome


def test_writes_results_report_and_figures(short_run):
    out, outcome = short_run
    for name in ("results.json", "report.md", "train.npz", "test.npz", "fig2_train.png", "fig2_test.png",
                 "predictions_train.png", "predictions_test.png"):
        assert (out / name).is_file(), name
    results = json.loads((out / "results.json").read_text())
    assert set(results) >= {"paper", "robodyn", "floors", "settings"}
    assert results["paper"] == TABLE2
    for kind in ("NIIM", "IIM"):
        for split in ("train", "test"):
            entry = results["robodyn"][kind][split]
            assert len(entry["Qav_deg"]) == 6 and len(entry["Qmax_deg"]) == 6
            assert [run["seed"] for run in entry["seeds"]] == [0, 1, 2]
            runs = np.array([run["Qav_deg"] for run in entry["seeds"]])
            np.testing.assert_allclose(entry["Qav_deg"], np.median(runs, axis=0))
    for floor in ("naive", "oracle"):
        for split in ("train", "test"):
            assert len(results["floors"][floor][split]["Qmax_deg"]) == 6
    assert results["settings"]["seeds"] == 3 and results["settings"]["epochs"] == 3
    assert "Qav, train" in outcome["table"]


def test_report_lists_exactly_the_figures_written_with_the_median_seeds(short_run):
    out, _ = short_run
    results = json.loads((out / "results.json").read_text())
    written = sorted(p.name for p in out.glob("*.png"))
    assert written == ["fig2_test.png", "fig2_train.png", "predictions_test.png", "predictions_train.png"]
    assert sorted(entry["file"] for entry in results["figures"]) == written
    report = (out / "report.md").read_text()
    section = report[report.index("## Figures"):report.index("## Provenance")]
    assert sorted(re.findall(r"^- `([^`]+\.png)`: ", section, flags=re.MULTILINE)) == written
    for entry in results["figures"]:
        assert f"- `{entry['file']}`: {entry['caption']}" in section
        if entry["file"].startswith("fig2_"):
            assert entry["seeds"] is None and "no seed" in entry["caption"]
            continue
        split = entry["file"][len("predictions_"):-len(".png")]
        for kind in ("NIIM", "IIM"):
            # the oracle: the seed whose Qav averaged over the joints is the median of the three
            runs = results["robodyn"][kind][split]["seeds"]
            averages = [np.mean(run["Qav_deg"]) for run in runs]
            median = runs[int(np.argsort(averages, kind="stable")[1])]["seed"]
            assert np.isclose(np.mean(runs[median]["Qav_deg"]), np.median(averages))
            assert entry["seeds"][kind] == median
            assert f"{kind} seed {median}" in entry["title"] and f"{kind} seed {median}" in entry["caption"]


def test_results_and_report_record_the_environment(short_run):
    import numpy
    import pinocchio
    import scipy

    from robodyn.reproduction.provenance import environment

    out, _ = short_run
    results = json.loads((out / "results.json").read_text())
    env = results["environment"]
    now = environment()
    for key in ("robodyn", "python", "numpy", "scipy", "pinocchio", "matplotlib", "platform"):
        assert env[key] == now[key], key
    # (the commit may have moved on since the run: only its form is checked)
    assert env["commit"] is None or re.fullmatch(r"[0-9a-f]{40}", env["commit"])
    assert (env["numpy"], env["scipy"], env["pinocchio"]) == (numpy.__version__, scipy.__version__,
                                                               pinocchio.__version__)
    assert env["robodyn"] == results["settings"]["robodyn_version"]  # the older keys stay
    report = (out / "report.md").read_text()
    assert f"- NumPy: {numpy.__version__}" in report and f"- Pinocchio: {pinocchio.__version__}" in report
    assert (f"`{env['commit']}`" if env["commit"] else "git commit: not known") in report


def test_paper_iim_rows_equal_the_error_of_predicting_q_k_minus_1(short_run):
    # docs/paper.md, finding 2, computed from our simulation, not typed in: 22 of 24 entries
    # agree within 0.012 deg; the two that do not are Qav IIM train q5 (the paper's Qav
    # exceeds its own Qmax there) and Qmax IIM train q6 (1.200 printed, 1.150 computed).
    out, _ = short_run
    results = json.loads((out / "results.json").read_text())
    check = results["findings"]["iim_rows_equal_lagged_error"]["reference"]
    assert check["entries"] == 24
    assert check["entries_within"] >= 22
    diff = check["abs_difference_deg"]
    assert diff["train/Qav_deg"][4] > 0.5      # paper's Qav IIM train q5 = 0.74 > its Qmax 0.25
    assert 0.03 < diff["train/Qmax_deg"][5] < 0.07  # paper's Qmax IIM train q6 = 1.200 vs 1.150
    report = (out / "report.md").read_text()
    assert f"in {check['entries_within']} of 24 entries" in report


def test_naive_floor_is_below_every_table2_entry(short_run):
    # docs/paper.md, finding 1: the trivial predictor already beats every printed figure.
    out, _ = short_run
    results = json.loads((out / "results.json").read_text())
    for split in ("train", "test"):
        for index in ("Qav_deg", "Qmax_deg"):
            naive = np.asarray(results["floors"]["naive"][split][index])
            for kind in ("NIIM", "IIM"):
                assert np.all(naive < np.asarray(TABLE2[kind][split][index]))


@pytest.mark.slow
@pytest.mark.full
def test_full_reproduction_runs(tmp_path):
    outcome = reproduce(ReproductionSettings(), tmp_path, progress=False)
    assert len(outcome["results"]["robodyn"]["NIIM"]["test"]["seeds"]) == 5


def test_beyond_part_measures_every_kind_with_every_protocol(tmp_path):
    from robodyn.reproduction.beyond import BeyondSettings

    # lean: one controller, short test sets, two of the kinds (the README command runs it all)
    # time_budget None: the excitation's one start ends by its own test, not where a loaded
    # machine's clock stops it (the bounds below depend on the excitation)
    beyond = BeyondSettings(seeds=1, epochs=3, period=4.0, train_periods=2, starts=1, time_budget=None,
                            test_duration=1.5, controllers=("smc-sat",), kinds=("IIM", "RigidBody"))
    out = tmp_path / "results"
    reproduce(ReproductionSettings(seeds=1, epochs=2, beyond=beyond), out, progress=False)
    results = json.loads((out / "results.json").read_text())
    part = results["beyond"]
    for key in ("paper", "robodyn", "floors", "settings"):
        assert key in results  # the paper's keys stay
    ex = part["excitation"]
    assert ex["train"]["condition_number"] < ex["paper_train_line"]
    rigid = part["models"]["smc-sat"]["zoh"]["RigidBody"][0]["held-out excitation"]
    # the reference model identifies the robot: far below the naive floor, M within 1e-3
    assert max(rigid["skill"]) < 0.05 and rigid["M_rel_error_median"] < 1e-3
    assert max(rigid["closed_loop_max_deg"]) < 0.05
    iim = part["models"]["smc-sat"]["paper"]["IIM"][0]["paper-test"]
    for key in ("skill", "torque_rel_rms_pct", "free_run_s", "closed_loop_max_deg", "computed_torque_max_deg",
                "M_rel_error_median"):
        assert key in iim, key
    report = (out / "report.md").read_text()
    assert "Beyond the paper" in report and "held-out excitation, controller `smc-sat`" in report
    # the beyond part comes before the figures and the provenance, and names its matrix
    assert report.index("Beyond the paper") < report.index("## Figures") < report.index("## Provenance")
    assert f"2-norm condition number (σ_max/σ_min) of the {ex['matrix']}" in report

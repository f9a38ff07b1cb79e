"""The report's words about its figures: the median seed shown, the tracking-error panel,
the captions, the condition numbers' matrices and the provenance.

Units: data in SI/rad; the figures and captions in degrees.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from robodyn.data import Dataset
from robodyn.errors import SettingsError
from robodyn.reproduction.report import format_number, plot_dataset, report_markdown, tracking_error_deg
from robodyn.reproduction.report_beyond import beyond_markdown
from robodyn.reproduction.report_captions import (dataset_figure, environment_markdown, figures_markdown, median_seed,
                                     predictions_figure)
from robodyn.trajectories import CosineTrajectory

# ------------------------------------------------------------------ the median seed


def runs_with_means(means, n=3, scramble=True):
    """One run per seed whose Qav averaged over n joints is means[seed] (deg), the joints
    spread so that no single joint orders the seeds as their averages do."""
    runs = []
    for seed, mean in enumerate(means):
        spread = np.array([0.5, -0.2, -0.3])[:n] * (1 + seed % 3) if scramble else np.zeros(n)
        spread -= spread.mean()
        runs.append({"seed": seed, "Qav_deg": (mean + spread).tolist(), "Qmax_deg": [10 * mean] * n})
    return runs


@pytest.mark.parametrize("means, expected", [
    ([5.0, 1.0, 3.0, 4.0, 2.0], 2),   # sorted 1(1) 2(4) 3(2) 4(3) 5(0): the middle is seed 2
    ([4.0, 1.0, 3.0, 2.0], 3),        # even: 1(1) 2(3) | 3(2) 4(0): the lower middle, seed 3
    ([7.0], 0),
    ([2.0, 2.0, 2.0], 1),             # ties by seed: 0, 1, 2
])
def test_median_seed_is_the_middle_run_by_the_joint_average(means, expected):
    runs = runs_with_means(means)
    assert median_seed(runs) == expected
    # an independent oracle: the run whose average has rank (len − 1) // 2
    averages = [np.mean(run["Qav_deg"]) for run in runs]
    order = sorted(range(len(runs)), key=lambda s: (averages[s], s))
    assert median_seed(runs) == order[(len(runs) - 1) // 2]
    # with an odd count its average is the median of the averages
    if len(runs) % 2:
        assert np.isclose(averages[expected], np.median(averages))


def test_median_seed_is_not_a_per_joint_median_nor_seed_0():
    # averages 4.5, 1, 3: the median run is seed 2; joint 1 alone would pick seed 1
    runs = [{"seed": 0, "Qav_deg": [0.0, 9.0]}, {"seed": 1, "Qav_deg": [1.0, 1.0]}, {"seed": 2, "Qav_deg": [2.0, 4.0]}]
    assert median_seed(runs) == 2
    assert median_seed(runs[::-1]) == 2  # the order of the list does not matter


def test_median_seed_ranks_diverged_runs_last_and_follows_the_index():
    runs = runs_with_means([1.0, 2.0, 3.0])
    runs[0]["Qav_deg"][1] = float("nan")   # seed 0 diverged: ranks 2(1) 3(2) nan(0)
    assert median_seed(runs) == 2
    runs[0]["Qav_deg"][1] = None           # as JSON holds a NaN
    assert median_seed(runs) == 2
    runs = runs_with_means([1.0, 2.0, 3.0])
    for run, qmax in zip(runs, (9.0, 1.0, 5.0)):
        run["Qmax_deg"] = [qmax] * 3
    assert median_seed(runs, "Qmax_deg") == 2 and median_seed(runs) == 1
    with pytest.raises(SettingsError, match="fix:"):
        median_seed([])


def test_prediction_figure_names_the_median_seed_in_title_legend_and_caption():
    runs = {"NIIM": runs_with_means([5.0, 1.0, 3.0, 4.0, 2.0]), "IIM": runs_with_means([0.3, 0.1, 0.2, 0.9, 0.5])}
    # IIM sorted: 0.1(1) 0.2(2) 0.3(0) 0.5(4) 0.9(3): the median is seed 0
    entry = predictions_figure("test", runs)
    assert entry["file"] == "predictions_test.png"
    assert entry["seeds"] == {"NIIM": 2, "IIM": 0}
    assert re.findall(r"(NIIM|IIM) seed (\d)", entry["title"]) == [("NIIM", "2"), ("IIM", "0")]
    assert "median seed" in entry["title"] and "paper-test" in entry["title"]
    assert entry["labels"] == {"NIIM": "NIIM (median seed 2)", "IIM": "IIM (median seed 0)"}
    assert "NIIM seeds 0…4" in entry["caption"] and "NIIM seed 2 and IIM seed 0" in entry["caption"]


# ------------------------------------------------------------------ Fig. 2's tracking error

def test_tracking_error_panel_draws_q_minus_q_d_with_its_max(tmp_path):
    q_min, q_max, omega, phi = (-0.5, 0.2), (0.7, 1.4), (1.3, 2.1), (0.0, 0.5)
    trajectory = CosineTrajectory(q_min=q_min, q_max=q_max, omega=omega, phi=phi)
    t = np.arange(300) * 0.01
    # eq. (14) written out here, and a known tracking error added to it
    a = np.abs(np.subtract(q_max, q_min))
    q_d = a / 2 * np.cos(np.outer(t, omega) + phi) + a / 2 + np.asarray(q_min)
    offset = np.column_stack([0.01 * np.sin(3 * t), -0.002 * t])  # rad
    dataset = Dataset(t=t, q=q_d + offset, tau=np.zeros_like(q_d))
    expected = np.rad2deg(offset)
    np.testing.assert_allclose(tracking_error_deg(dataset, trajectory), expected, atol=1e-10)
    fig = plot_dataset(dataset, trajectory, tmp_path / "fig2.png")
    assert (tmp_path / "fig2.png").is_file()
    axes = np.array(fig.axes).reshape(2, 3)
    assert axes[0, 1].get_title() == "tracking error q − q_d"
    for j in range(2):
        line = axes[j, 1].get_lines()[0]
        np.testing.assert_allclose(line.get_xdata(), t)
        np.testing.assert_allclose(line.get_ydata(), expected[:, j], atol=1e-10)
        (label,) = [text.get_text() for text in axes[j, 1].get_legend().get_texts()]
        largest = float(np.max(np.abs(expected[:, j])))  # 0.573° and 0.342°
        assert label == f"max |e{j + 1}| = {format_number(largest, 3)}°"
        # the torque stays the last column
        np.testing.assert_array_equal(axes[j, 2].get_lines()[0].get_ydata(), dataset.tau[:, j])
    # without a reference there is no tracking error to draw
    fig = plot_dataset(dataset, None, tmp_path / "plain.png")
    assert len(fig.axes) == 4


# ------------------------------------------------------------------ captions and provenance

def test_figures_markdown_lists_every_entry_once():
    figures = [dataset_figure("train", "smc-sat", 0.01, 10.0),
               predictions_figure("train", {"NIIM": runs_with_means([1.0, 3.0, 2.0])})]
    text = figures_markdown(figures)
    listed = re.findall(r"^- `([^`]+)`: ", text, flags=re.MULTILINE)
    assert listed == ["fig2_train.png", "predictions_train.png"]
    assert "`smc-sat`" in text and "Tp = 0.01 s" in text and "NIIM seed 2" in text
    assert "No figures" in figures_markdown([])


def test_environment_markdown_says_what_is_known():
    env = {"robodyn": "9.9.9", "commit": "ab" * 20, "dirty": True, "python": "3.11.0", "numpy": "2.0",
           "scipy": "1.0", "pinocchio": None, "matplotlib": "3.9", "platform": "Linux"}
    text = environment_markdown(env)
    assert f"`{'ab' * 20}`" in text and "dirty" in text
    assert "- Pinocchio: not importable" in text and "- robodyn: 9.9.9" in text and "- NumPy: 2.0" in text
    assert "clean" in environment_markdown({**env, "dirty": False})
    assert "not known" in environment_markdown({**env, "commit": None, "dirty": None})


def synthetic_results(n=2):
    """results.json of a reproduction, with recognisable numbers (deg)."""
    def stats(value):
        runs = [{"seed": s, "Qav_deg": [value + s] * n, "Qmax_deg": [2 * value + s] * n,
                 "beats_naive_Qav": [True] * n, "condition_number": {"max": 10.0 ** (3 + s), "median": 5.0}}
                for s in range(3)]
        out = {}
        for index in ("Qav_deg", "Qmax_deg"):
            stack = np.array([run[index] for run in runs])
            out.update({index: np.median(stack, 0).tolist(), f"{index}_min": stack.min(0).tolist(),
                        f"{index}_max": stack.max(0).tolist()})
        return {**out, "seeds": runs}

    splits = ("train", "test")
    per_split = {s: {"Qav_deg": [0.1] * n, "Qmax_deg": [0.2] * n} for s in splits}
    check = {"entries_within": 1, "entries": 4, "tolerance_deg": 0.012}
    return {
        "paper": {kind: per_split for kind in ("NIIM", "IIM")},
        "robodyn": {kind: {s: stats(1.0) for s in splits} for kind in ("NIIM", "IIM")},
        "floors": {f: per_split for f in ("naive", "oracle", "lagged")},
        "findings": {"iim_rows_equal_lagged_error": {"reference": check, "measured": check}},
        "settings": {"protocol": "one-step", "robot": {"name": "planar2"}, "controller": "smc-sat", "Tp": 0.01,
                     "T": 1.0, "seeds": 3, "epochs": 2},
    }


def test_report_names_the_matrix_of_every_condition_number_and_ends_with_figures_and_provenance():
    results = synthetic_results()
    text = report_markdown(results, "TABLE")
    assert "## Figures" not in text and "## Provenance" not in text  # older results: sections absent
    lines = [ln for ln in text.splitlines() if "condition number of" in ln]
    assert len(lines) == 4
    for line in lines:
        matrix = "M_NN(q) identified by NIIM" if line.startswith("- NIIM") else "M̄_NN(q) identified by IIM"
        assert matrix in line and line.endswith(": 1e+05.")  # the largest over seeds 0, 1, 2
    assert "2-norm" in text and "no scaling" in text
    results["figures"] = [dataset_figure("test", "smc-sat", 0.01, 1.0)]
    results["environment"] = {"robodyn": "0.0", "commit": None, "dirty": None}
    text = report_markdown(results, "TABLE", more="## Beyond\n\nmore text\n")
    beyond, figures, provenance = (text.index(h) for h in ("## Beyond", "## Figures", "## Provenance"))
    assert beyond < figures < provenance
    assert "- `fig2_test.png`: " in text


# ------------------------------------------------------------------ the beyond part, any kinds

def synthetic_beyond(n=2):
    """A beyond entry with kinds beyond.py does not have yet, and a third oracle floor."""
    def run(seed, skill, inertia=True):
        test = {"skill": [skill + seed, 2 * skill + seed][:n], "torque_rel_rms_pct": [3.0 + seed] * n,
                "free_run_s": [0.5, 0.25][:n], "closed_loop_max_deg": [0.125] * n,
                "computed_torque_max_deg": [0.0625] * n, "closed_loop_diverged_at_s": None}
        if inertia:
            test.update(M_rel_error_median=0.5, M_rel_error_random_median=0.75, M_spd_fraction_random=1.0)
        return {"seed": seed, "fit_time_s": 1.0, "paper-test": test}

    floors = {"paper-test": {"naive": [0.5] * n, "oracle_paper": [0.25] * n, "oracle_zoh": [0.125] * n,
                             "oracle_rk4": [0.05] * n, "closed_loop_true_deg": [0.0] * n,
                             "computed_torque_true_deg": [0.001] * n, "pd_only_deg": [2.0] * n}}
    excitation = {"seed": 0, "condition_number": 40.0, "random_start": 300.0, "starts": 2, "wall_time_s": 1.0,
                  "stopped": "all starts done"}
    return {
        "settings": {"seeds": 3, "epochs": 5},
        "protocol": "synthetic.",
        "excitation": {"matrix": "base regressor (test columns)", "base_parameters": 7, "paper_train_line": 900.0,
                       "train": excitation, "held_out": {**excitation, "seed": 1}},
        "floors": {"smc-sat": floors},
        "models": {"smc-sat": {"paper": {"Lagrangian": [run(0, 0.1), run(1, 0.1), run(2, 0.1)],
                                         "PDNIIM": [run(0, 0.5, inertia=False)]}}},
    }


def table_rows(text: str, after: str) -> dict[str, list[str]]:
    """The rows (label -> cells) of the first Markdown table after the line ``after``."""
    lines = text.splitlines()
    start = lines.index(after)
    rows = {}
    for line in lines[start + 1:]:
        if rows and not line.startswith("|"):
            break
        if line.startswith("|") and not line.startswith("|---"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows[cells[0]] = cells[1:]
    return rows


def test_beyond_tables_show_every_kind_present_and_every_oracle_floor():
    text = beyond_markdown(synthetic_beyond())
    assert "Models: Lagrangian (seeds 0…2), PDNIIM (seed 0);" in text
    skill = table_rows(text, "One-step skill (Qav / naive Qav; below 1 beats the naive predictor):")
    # the median of seeds 0, 1, 2 is seed 1's skill: 1.1 and 1.2, with the range beside (one
    # number format in the whole table, issue 21.7)
    assert skill["Lagrangian, paper"] == ["1.100 [0.100–2.100]", "1.200 [0.200–2.200]"]
    assert skill["PDNIIM, paper"] == ["0.500", "1.000"]
    for d, ratio in (("paper", "0.500"), ("zoh", "0.250"), ("rk4", "0.100")):
        assert skill[f"oracle floor, {d}"] == [ratio, ratio]
    multi = table_rows(text, "Inertia and multi-step protocols (seed 0 for the networks' multi-step columns):")
    # one format per table: the floors' tiny deviations put the whole table in exponent form
    assert multi["Lagrangian, paper"][:3] == ["5.00e-01", "7.50e-01", "1.00e+02"]  # SPD in % (the header says so)
    assert multi["PDNIIM, paper"][:3] == ["–", "–", "–"]     # no inertia figures: shown as missing
    assert "2-norm condition number" in text and "base regressor (test columns)" in text


# ------------------------------------------------------------------ provenance

def test_environment_versions_are_the_imported_modules():
    import platform

    import matplotlib
    import numpy
    import pinocchio
    import scipy

    from robodyn._version import __version__
    from robodyn.reproduction.provenance import environment

    env = environment()
    assert env["robodyn"] == __version__ and env["python"] == platform.python_version()
    for key, module in (("numpy", numpy), ("scipy", scipy), ("pinocchio", pinocchio), ("matplotlib", matplotlib)):
        assert env[key] == module.__version__
    assert env["commit"] is None or re.fullmatch(r"[0-9a-f]{40}", env["commit"])
    assert (env["dirty"] is None) == (env["commit"] is None)


def test_git_state_reads_a_checkout_and_only_a_checkout(tmp_path):
    from robodyn.reproduction.provenance import git_state

    assert git_state(tmp_path) == {"commit": None, "dirty": None}   # no repository at all
    assert git_state(tmp_path / "missing") == {"commit": None, "dirty": None}
    if shutil.which("git") is None:
        pytest.skip("no git on this machine")
    git = ["git", "-C", str(tmp_path), "-c", "user.name=t", "-c", "user.email=t@example.invalid",
           "-c", "commit.gpgsign=false"]
    subprocess.run(git + ["init", "-q"], check=True)
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("x = 1\n")
    # a folder inside a work tree whose files git does not track is no source checkout
    assert git_state(package) == {"commit": None, "dirty": None}
    subprocess.run(git + ["add", "pkg/__init__.py"], check=True)
    subprocess.run(git + ["commit", "-q", "-m", "one"], check=True)
    head = subprocess.run(git + ["rev-parse", "HEAD"], check=True, capture_output=True, text=True).stdout.strip()
    assert git_state(package) == {"commit": head, "dirty": False}
    (package / "notes.txt").write_text("untracked\n")
    assert git_state(package)["dirty"] is False
    (package / "__init__.py").write_text("x = 2\n")
    assert git_state(package) == {"commit": head, "dirty": True}


def test_git_state_reads_the_commit_recorded_at_build_time(tmp_path):
    from robodyn.reproduction.provenance import BUILD_COMMIT_FILE, git_state

    sha = "0123456789abcdef0123456789abcdef01234567"
    (tmp_path / BUILD_COMMIT_FILE).write_text(json.dumps({"commit": sha, "dirty": False}))
    assert git_state(tmp_path) == {"commit": sha, "dirty": False}
    for damaged in ('{"commit": "not a sha", "dirty": false}', '{"commit": "%s"}' % sha, "[1, 2]", "{",
                    json.dumps({"commit": sha, "dirty": False, "pad": "x" * 2000})):
        (tmp_path / BUILD_COMMIT_FILE).write_text(damaged)
        assert git_state(tmp_path) == {"commit": None, "dirty": None}, damaged


def test_the_commit_reported_is_the_checkouts_installed_or_not():
    """``pip install .`` from a clone (as the README's commands and CI do): the installed copy
    reports the clone's commit, read from the file the build wrote (the report said "git
    commit: not known" for such an install); an editable install reads the checkout."""
    import robodyn
    from robodyn.reproduction.provenance import environment

    root = Path(__file__).resolve().parents[1]
    if shutil.which("git") is None or not (root / ".git").exists():
        pytest.skip("the tests do not run from a git checkout of robodyn")
    head = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], check=True, capture_output=True,
                          text=True).stdout.strip()
    installed = root / "src" not in Path(robodyn.__file__).resolve().parents
    env = environment()
    assert env["commit"] == head, f"installed copy: {installed}, robodyn at {robodyn.__file__}"

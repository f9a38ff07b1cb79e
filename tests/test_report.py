"""Tests of robodyn.reproduction.report: PNG figures and the plain-text score tables.

Units: data in SI/rad; what is shown is in degrees (angles) and N·m.
"""

from __future__ import annotations

import re

import matplotlib.image
import numpy as np
import pytest

from robodyn.control import SlidingMode
from robodyn.errors import OutputError
from robodyn.reproduction.report import format_scores, format_table, plot_dataset, plot_predictions
from robodyn.simulation import simulate
from robodyn.trajectories import CosineTrajectory

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
DPI = 110


@pytest.fixture(scope="module")
def planar_run(planar):
    traj = CosineTrajectory(q_min=(-0.5, 0.2), q_max=(0.7, 1.4), omega=(1.3, 2.1), phi=(0.0, 0.5))
    return simulate(planar, traj, SlidingMode(planar), Tp=0.01, T=1.0), traj


def read_png(path):
    with open(path, "rb") as f:
        assert f.read(8) == PNG_SIGNATURE
    image = matplotlib.image.imread(path)
    assert image.dtype == np.float32 and image.ndim == 3 and image.shape[2] in (3, 4)
    assert image.std() > 0.01  # something was drawn
    return image


def figure_size(n: int, columns: int = 2) -> tuple[int, int]:
    """(height, width) in pixels of the n-joint figures: (4 columns + 3) in × (1.9 n + 0.8) in
    at 110 dpi (11 in wide for two columns, 15 in for three)."""
    return round((1.9 * n + 0.8) * DPI), (4 * columns + 3) * DPI


@pytest.mark.parametrize("with_reference", [True, False])
def test_plot_dataset_writes_png(planar_run, tmp_path, with_reference):
    # with a reference: q, the tracking error q − q_d and τ; without: q and τ
    data, traj = planar_run
    path = tmp_path / "fig2.png"
    plot_dataset(data, traj if with_reference else None, path, title="planar")
    assert read_png(path).shape[:2] == figure_size(2, 3 if with_reference else 2)
    assert [p.name for p in tmp_path.iterdir()] == ["fig2.png"]  # no temporary file left


def test_plot_predictions_writes_png(planar_run, tmp_path):
    data, _ = planar_run
    q = data.q
    predictions = {"naive": 2 * q[1:-1] - q[:-2], "model": q[2:] + 1e-4}
    path = tmp_path / "pred.png"
    plot_predictions(data, predictions, str(path), title="one-step")
    assert read_png(path).shape[:2] == figure_size(2)


def test_plot_overwrites_atomically_and_refuses_bad_paths(planar_run, tmp_path):
    data, traj = planar_run
    path = tmp_path / "fig.png"
    path.write_bytes(b"old")
    plot_dataset(data, traj, path)
    read_png(path)
    with pytest.raises(OutputError):
        plot_dataset(data, traj, tmp_path / "missing" / "fig.png")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.png"]


def scores_fixture(n: int = 6, with_oracle: bool = True) -> dict:
    """Scores with a distinct, recognisable number for every joint and row."""
    base = np.arange(1, n + 1)
    scores = {
        "model": "NIIM",
        "N": 998,
        "Qav_deg": (0.1 * base + 0.0123).tolist(),
        "Qmax_deg": (1.0 * base + 0.4567).tolist(),
        "naive": {"Qav_deg": (0.001 * base).tolist(), "Qmax_deg": (0.002 * base + 0.0001).tolist()},
    }
    if with_oracle:
        # Realistic oracle floors of a smooth controller: far below 1e-4 degrees.
        scores["oracle"] = {"Qav_deg": (2.5e-6 * base).tolist(), "Qmax_deg": (7.5e-6 * base).tolist()}
    return scores


def numbers(line: str) -> list[float]:
    return [float(x) for x in re.findall(r"-?\d+\.\d+(?:e[-+]\d+)?", line)]


@pytest.mark.parametrize("with_oracle", [True, False])
def test_format_scores_contains_every_joint(with_oracle):
    scores = scores_fixture(with_oracle=with_oracle)
    text = format_scores(scores)
    lines = text.splitlines()
    assert "NIIM" in lines[0] and "998" in lines[0]
    assert lines[1].split()[1:] == ["q1", "q2", "q3", "q4", "q5", "q6"]
    rows = {"Qav model": scores["Qav_deg"], "Qmax model": scores["Qmax_deg"],
            "Qav naive floor": scores["naive"]["Qav_deg"], "Qmax naive floor": scores["naive"]["Qmax_deg"]}
    if with_oracle:
        rows["Qav oracle floor"] = scores["oracle"]["Qav_deg"]
        rows["Qmax oracle floor"] = scores["oracle"]["Qmax_deg"]
    else:
        assert not [ln for ln in lines if ln.startswith(("Qav oracle", "Qmax oracle"))]
        assert "oracle floor: not available" in text
    for label, expected in rows.items():
        (line,) = [ln for ln in lines if ln.startswith(label + " ")]
        shown = numbers(line)
        assert len(shown) == 6, line
        # Every value is legible: to 2 significant digits, however small (a floor of 2.5e-6°
        # printed as 0.0000 would hide exactly the number the floors are there to show).
        np.testing.assert_allclose(shown, expected, rtol=0.05, err_msg=line)


def test_format_scores_extras_and_n():
    scores = scores_fixture(n=2, with_oracle=False)
    scores["Qav_deg"], scores["Qmax_deg"] = [0.5, 0.25], [1.5, 2.5]
    scores["naive"] = {"Qav_deg": [0.001, 0.002], "Qmax_deg": [0.003, 0.004]}
    scores["target_error"] = {"quantity": "tau", "unit": "N·m", "rms": [3.25, 0.125], "max": [9.0, 1.0]}
    scores["condition_number"] = {"max": 1.5e6, "median": 42.0}
    scores["warnings"] = ["M_NN is nearly singular at 3 samples"]
    text = format_scores(scores)
    assert text.splitlines()[1].split()[1:] == ["q1", "q2"]
    (rms,) = [ln for ln in text.splitlines() if ln.startswith("RMS tau error")]
    assert numbers(rms) == [3.25, 0.125] and "(N·m)" in rms
    assert "1.5e+06" in text and "42" in text
    assert "warning: M_NN is nearly singular at 3 samples" in text


def test_format_table():
    text = format_table([("paper", [0.08, 0.04]), ("robodyn", [1e-5, 0.5])], n=2, digits=3)
    lines = text.splitlines()
    assert lines[0].split()[1:] == ["q1", "q2"]
    assert numbers(lines[1]) == [0.08, 0.04]
    np.testing.assert_allclose(numbers(lines[2]), [1e-5, 0.5], rtol=0.05)


def test_wide_and_tiny_values_stay_separate_columns():
    values = [0.0, 1.2e-4, 0.00099, 0.0123, 12.3456, 1234.5678, 98765.4321]
    line = format_table([("row", values)], n=len(values)).splitlines()[1]
    shown = numbers(line)
    assert len(shown) == len(values), line
    np.testing.assert_allclose(shown, values, rtol=0.05)

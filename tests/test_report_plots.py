"""``evaluate --plot`` and the paper's prediction figure (issue 21, item 6): floors under the
model, a log axis's floor labelled and taken from the data, the inertia as a relative error."""

from __future__ import annotations

import numpy as np
import pytest

import robodyn as rd
from robodyn.evaluation import evaluate, naive_prediction, oracle_prediction
from robodyn.models.rigid_body import RigidBody
from robodyn.reproduction.report import plot_evaluation, plot_predictions
from robodyn.reproduction.report_plots import error_floor
from robodyn.trajectories import CosineTrajectory


@pytest.fixture(scope="module")
def planar():
    robot = rd.robots.planar2()
    controller = rd.SlidingMode(robot, switching="saturation", K=2.0, boundary=0.5)
    trajectory = CosineTrajectory(q_min=(-1.0, -1.5), q_max=(1.0, 1.5), omega=(1.3, 2.1), phi=(0.0, 0.5))
    data = rd.simulate(robot, trajectory, controller, T=2.0, progress=False)
    return robot, data, RigidBody(robot=robot).fit(data)


def _captured(monkeypatch):
    """The figures plot functions write (they close them; the test keeps a reference)."""
    import matplotlib.figure

    kept = []
    original = matplotlib.figure.Figure.savefig

    def savefig(self, *args, **kwargs):
        kept.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    return kept


def test_evaluate_plot_draws_floors_under_the_model_and_the_relative_inertia_error(planar, tmp_path, monkeypatch):
    robot, data, model = planar
    scores = evaluate(model, data, robot=robot, keep_series=True)
    kept = _captured(monkeypatch)
    plot_evaluation(model, data, scores, tmp_path / "eval.png", robot=robot)
    axes = np.array(kept[0].axes).reshape(data.n, 3)
    one = scores["series"]["one_step"]
    M_hat, M_true = model.inertia(data.q), robot.inertia(data.q)
    for j in range(data.n):
        labels = [line.get_label() for line in axes[j, 0].get_lines() if not line.get_label().startswith("_")]
        assert labels == ["naive floor", "oracle floor", "model"]  # the model drawn last, on top
        # nothing of the oracle (the model's level) is hidden under an unlabelled clip
        oracle = np.rad2deg(np.abs(one["oracle"][:, j] - one["q"][:, j]))
        bottom = axes[j, 0].get_ylim()[0]
        assert bottom <= np.percentile(oracle[oracle > 0], 2)
        assert any(text.get_text().startswith(" below: drawn at") for text in axes[j, 0].texts)
        # the inertia panel: |ΔM_jj| / M_jj, not M_jj with an offset
        (line,) = axes[j, 2].get_lines()[:1]
        relative = np.abs(M_hat[:, j, j] - M_true[:, j, j]) / np.abs(M_true[:, j, j])
        floor = error_floor([relative])
        np.testing.assert_allclose(line.get_ydata(), np.maximum(relative, floor), rtol=1e-12)
        assert axes[j, 2].get_ylabel() == f"|ΔM{j + 1}{j + 1}| / M{j + 1}{j + 1}"
        assert axes[j, 2].get_yscale() == "log"
    assert kept[0].axes[0].get_legend() is not None


def test_prediction_figure_draws_floors_first_and_legends_off_the_data(planar, tmp_path, monkeypatch):
    robot, data, model = planar
    predictions = {"model": model.predict(data), "naive floor": naive_prediction(data),
                   "oracle floor": oracle_prediction(data, robot)}
    fig = plot_predictions(data, predictions, tmp_path / "pred.png")
    axes = np.array(fig.axes).reshape(data.n, 2)
    for ax in axes.ravel():
        labels = [line.get_label() for line in ax.get_lines() if not line.get_label().startswith("_")]
        assert labels == ["naive floor", "oracle floor", "model"]
    legend = axes[0, 0].get_legend()
    assert legend is not None and legend.get_bbox_to_anchor().y0 >= axes[0, 0].get_window_extent().y1 - 1


def test_error_floor_follows_the_data_and_never_hides_a_floor_of_1e_12():
    assert error_floor([np.full(100, 8.5e-12)]) == 1e-12
    assert error_floor([np.array([0.0, 0.0])]) == 1e-7
    values = np.concatenate([np.full(99, 1e-3), [1e-14]])  # one dip through zero: clipped
    assert error_floor([values]) == 1e-3


def test_fig2_legends_cover_no_data(planar, tmp_path):
    from robodyn.reproduction.report import plot_dataset

    robot, data, _ = planar
    trajectory = CosineTrajectory(q_min=(-1.0, -1.5), q_max=(1.0, 1.5), omega=(1.3, 2.1), phi=(0.0, 0.5))
    fig = plot_dataset(data, trajectory, tmp_path / "fig2.png")
    fig.canvas.draw()
    axes = np.array(fig.axes).reshape(data.n, 3)
    panels = [axes[0, 0]] + list(axes[:, 1])
    for ax in panels:
        box = ax.get_legend().get_window_extent()
        for line in ax.get_lines():
            points = ax.transData.transform(np.column_stack([line.get_xdata(), line.get_ydata()]))
            inside = ((points[:, 0] > box.x0) & (points[:, 0] < box.x1) & (points[:, 1] > box.y0)
                      & (points[:, 1] < box.y1))
            assert not inside.any(), (ax.get_ylabel(), line.get_label())


def test_the_left_column_labels_line_up_clear_of_every_tick_label(planar, tmp_path):
    # report_plots.align_ylabels does in one pass what fig.align_ylabels did while drawing
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from robodyn.reproduction.report import plot_dataset

    robot, data, model = planar
    predictions = {"model": model.predict(data), "naive floor": naive_prediction(data),
                   "oracle floor": oracle_prediction(data, robot)}
    trajectory = CosineTrajectory(q_min=(-1.0, -1.5), q_max=(1.0, 1.5), omega=(1.3, 2.1), phi=(0.0, 0.5))
    for fig in (plot_predictions(data, predictions, tmp_path / "pred.png"),
                plot_dataset(data, trajectory, tmp_path / "fig2.png")):
        canvas = FigureCanvasAgg(fig)  # the figure comes back closed: a canvas to measure it on
        canvas.draw()
        renderer = canvas.get_renderer()
        column = np.array(fig.axes).reshape(data.n, -1)[:, 0]
        labels = [ax.yaxis.label.get_window_extent(renderer) for ax in column]
        assert max(box.x1 for box in labels) - min(box.x1 for box in labels) < 1.0  # one line, to the pixel
        ticks = [t.get_window_extent(renderer) for ax in column for t in ax.get_yticklabels(which="both")
                 if t.get_visible() and t.get_text()]
        assert max(box.x1 for box in labels) <= min(box.x0 for box in ticks) + 1.0  # clear of them, to the pixel
        for ax in column:  # the titles sit where matplotlib's own placement put them
            assert ax.title.get_position()[1] == 1.0

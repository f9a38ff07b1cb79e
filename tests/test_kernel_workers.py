"""The compiled kernel on read-only arrays: what joblib hands worker processes for arrays
above its memory-map threshold (``max_nbytes``, 1 MB by default). A dataset of ordinary
size (60 PUMA episodes of 2 s) is above it; here the threshold is lowered through
``joblib.parallel_config`` (which :func:`robodyn.parallel.parallel_map` follows) so that a
small dataset takes the same read-only path."""

from __future__ import annotations

import joblib
import numpy as np
import pytest

import robodyn as rd
from robodyn.cli import main
from robodyn.models import _kernels
from robodyn.parallel import shutdown_workers
from robodyn.trajectories import CosineTrajectory

#: bytes above which joblib memory-maps an array read-only into the workers (well below the
#: size of the problem's input arrays here, which are several kB)
SMALL_THRESHOLD = 256


def test_kernel_takes_read_only_inputs_and_gives_the_writable_inputs_answer(monkeypatch):
    pytest.importorskip("numba")
    monkeypatch.setenv("ROBODYN_NUMBA", "1")
    from robodyn.models.network import StructuredNetwork

    rng = np.random.default_rng(5)
    net = StructuredNetwork(3, 3, 3, 6, hidden=(2,), activation="bipolar")
    w = net.initial_weights(rng)
    inputs = net.inputs(rng.uniform(-1, 1, (40, 3)), rng.uniform(-1, 1, (40, 6)), rng.normal(size=(40, 3)))
    state = net.evaluate(w, inputs)
    writable = net.jacobian(w, inputs, state)
    for a in (inputs.x1, inputs.z1, inputs.u, *state.f_acts, *state.g_acts):
        a.setflags(write=False)
    read_only = net.jacobian(np.array(w), inputs, state)
    assert _kernels.one_layer_jacobian() is not None
    np.testing.assert_array_equal(read_only, writable)
    assert np.abs(writable).max() > 0.1


@pytest.fixture(scope="module")
def planar_data(tmp_path_factory):
    robot = rd.robots.planar2()
    traj = CosineTrajectory(q_min=(-1.0, -1.2), q_max=(1.0, 1.2), omega=(1.3, 2.1), phi=(0.0, 0.5))
    path = tmp_path_factory.mktemp("kernel_workers") / "planar.npz"
    rd.simulate(robot, traj, rd.SlidingMode(robot, switching="saturation"), T=1.5, progress=False).save(path)
    return path


def _train(model: str, data, out, numba: str, monkeypatch) -> dict[str, np.ndarray]:
    monkeypatch.setenv("ROBODYN_NUMBA", numba)
    shutdown_workers()  # fresh workers, which read ROBODYN_NUMBA as it is now
    with joblib.parallel_config(max_nbytes=SMALL_THRESHOLD):
        code = main(["train", "--model", model, "--data", str(data), "--epochs", "3", "--seed", "1",
                     "--out", str(out)])
    assert code == 0
    with np.load(out) as f:
        return {k: f[k] for k in f.files if k != "meta"}


@pytest.mark.parametrize("model", ["niim", "iim"])
def test_cli_trains_with_numba_on_arrays_memory_mapped_read_only_into_workers(
        model, planar_data, tmp_path, monkeypatch, capsys):
    pytest.importorskip("numba")
    monkeypatch.setenv("ROBODYN_WORKERS", "2")  # two shares, each in a worker process
    try:
        compiled = _train(model, planar_data, tmp_path / "numba.npz", "1", monkeypatch)
        reference = _train(model, planar_data, tmp_path / "numpy.npz", "0", monkeypatch)
    finally:
        shutdown_workers()
    assert compiled.keys() == reference.keys() and compiled
    for key in compiled:
        np.testing.assert_array_equal(compiled[key], reference[key])

"""The reproduction's second part trains the physically structured kinds on episodes
across the box and scores them with every protocol, beside the others.

Units: Qav and closed-loop deviations in degrees, torque errors in % of the torque's RMS.
"""

from __future__ import annotations

import numpy as np

import robodyn as rd
from robodyn.reproduction.beyond import BeyondSettings, run_beyond


def test_the_lagrangian_kind_is_trained_on_episodes_and_scored_everywhere():
    # time_budget None: the one SLSQP start stops by its own test (cond 88); a wall-clock
    # budget would cut it where the load says and change every number below
    settings = BeyondSettings(seeds=1, epochs=2, period=2.0, train_periods=1, starts=1, time_budget=None,
                              test_duration=1.0, controllers=("smc-sat",), discretisations=("zoh",),
                              kinds=("Lagrangian", "RigidBody"),
                              episodes=3, val_episodes=1, neural_epochs=2, neural_stride=2)
    part = run_beyond(rd.robots.puma560(), settings, n_jobs=1)
    assert part["excitation"]["train"]["stopped"] == "all starts done"
    runs = {kind: part["models"]["smc-sat"]["zoh"][kind] for kind in ("Lagrangian", "RigidBody")}
    assert [r["seed"] for r in runs["Lagrangian"]] == [0]
    assert "episodes" in part["protocol"]
    for split in ("paper-test", "held-out excitation"):
        floors = part["floors"]["smc-sat"][split]
        lagrangian, rigid = (runs[kind][0][split] for kind in ("Lagrangian", "RigidBody"))
        for scores in (lagrangian, rigid):  # skill is Qav over the naive floor's Qav, per joint
            np.testing.assert_allclose(scores["skill"], np.divide(scores["Qav_deg"], floors["naive"]), rtol=1e-12)
        # the true robot replayed in closed loop is its own reference: rounding only
        assert np.max(floors["closed_loop_true_deg"]) < 1e-9
        # the rigid-body least squares on noise-free simulated episodes has the PUMA's own
        # model (measured: M 1e-4 off, torque 0.004–2.2 %, skill ≤ 0.054): far inside the
        # naive floor and any untrained network
        assert rigid["M_rel_error_median"] < 1e-2 and np.all(np.array(rigid["torque_rel_rms_pct"]) < 10.0)
        assert np.all(np.array(rigid["skill"]) < 0.2)
        assert np.max(rigid["closed_loop_max_deg"]) < 0.1
        # two epochs of the Lagrangian network are not the PUMA (measured: M 0.9–1.2 off, torque
        # errors 26–4300 %): scored by the same protocols, the ordering must show it
        assert lagrangian["M_rel_error_median"] > 10 * rigid["M_rel_error_median"]
        assert np.median(lagrangian["torque_rel_rms_pct"]) > 10 * np.median(rigid["torque_rel_rms_pct"])
        assert np.all(np.isfinite(lagrangian["skill"]))

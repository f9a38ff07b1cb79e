"""The reproduction's second part trains the physically structured kinds on episodes
across the box and scores them with every protocol, beside the others."""

from __future__ import annotations

import numpy as np

import robodyn as rd
from robodyn.beyond import BeyondSettings, run_beyond


def test_the_lagrangian_kind_is_trained_on_episodes_and_scored_everywhere():
    settings = BeyondSettings(seeds=1, epochs=2, period=2.0, train_periods=1, starts=1, time_budget=3.0,
                              test_duration=1.0, controllers=("smc-sat",), discretisations=("zoh",),
                              kinds=("Lagrangian", "RigidBody"),
                              episodes=3, val_episodes=1, neural_epochs=2, neural_stride=2)
    part = run_beyond(rd.robots.puma560(), settings, n_jobs=1)
    runs = part["models"]["smc-sat"]["zoh"]["Lagrangian"]
    assert [r["seed"] for r in runs] == [0]
    scores = runs[0]["paper-test"]
    for key in ("skill", "torque_rel_rms_pct", "closed_loop_max_deg", "computed_torque_max_deg",
                "M_rel_error_median", "M_spd_fraction_random"):
        assert key in scores, key
    assert scores["M_spd_fraction_random"] == 1.0  # positive definite by construction, even untrained
    assert np.all(np.isfinite(scores["skill"]))
    assert "episodes" in part["protocol"]

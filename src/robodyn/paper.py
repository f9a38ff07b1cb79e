"""The paper's numbers: Table 1 (trajectories) and Table 2 (results as printed).

Możaryn & Kurek, "Comparison of Neural Network Robot Models with Not Inverted and
Inverted Inertia Matrix", ICANN 2005, LNCS 3697, pp. 417–422. ``docs/paper.md`` gives
the equations as robodyn implements them.

Table 1 is in degrees (as printed); the trajectory constructors convert to radians.
Table 2 is kept exactly as printed, in degrees, including its inconsistent entry
(Qav IIM train q5, 0.740, exceeds its Qmax, 0.250): it is a quotation, not a target.
"""

from __future__ import annotations

from .errors import SettingsError
from .trajectories import CosineTrajectory

__all__ = [
    "TABLE1",
    "TABLE2",
    "TP",
    "DURATION",
    "OMEGA_DEG_S",
    "PRESETS",
    "train_trajectory",
    "test_trajectory",
    "preset_trajectory",
]

#: Sampling time Tp in s and simulated duration T in s (paper, section 4).
TP = 0.01
DURATION = 10.0

#: ω_i for every joint, degrees per second (Table 1 caption).
OMEGA_DEG_S = 18.0

#: Table 1, degrees. Phases: training 0 for all joints; testing 180° for joints 2, 3, 5, 6.
TABLE1 = {
    "q_min": (-20.0, 10.0, -180.0, -20.0, 20.0, -100.0),
    "q_max_train": (160.0, 45.0, 225.0, 170.0, 100.0, 266.0),
    "q_max_test": (86.0, 140.0, 30.0, 40.0, 90.0, 120.0),
    "phi_train": (0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
    "phi_test": (0.0, 180.0, 180.0, 0.0, 180.0, 180.0),
}

#: Table 2 as printed, degrees: TABLE2[model][split][index] -> 6 values, q1..q6.
TABLE2 = {
    "NIIM": {
        "train": {
            "Qav_deg": [0.080, 0.040, 0.017, 0.115, 0.030, 0.035],
            "Qmax_deg": [0.480, 0.210, 0.530, 1.510, 0.130, 1.100],
        },
        "test": {
            "Qav_deg": [0.032, 0.018, 0.090, 0.034, 0.130, 0.049],
            "Qmax_deg": [2.800, 3.660, 15.420, 2.890, 12.460, 8.090],
        },
    },
    "IIM": {
        "train": {
            "Qav_deg": [0.360, 0.070, 0.820, 0.380, 0.740, 0.740],
            "Qmax_deg": [0.560, 0.110, 1.270, 0.600, 0.250, 1.200],
        },
        "test": {
            "Qav_deg": [0.210, 0.260, 0.420, 0.120, 0.140, 0.440],
            "Qmax_deg": [0.330, 0.410, 0.660, 0.200, 0.220, 0.700],
        },
    },
}


def train_trajectory() -> CosineTrajectory:
    """The training trajectory of Table 1 (φ = 0 for every joint)."""
    return CosineTrajectory.from_degrees(
        TABLE1["q_min"], TABLE1["q_max_train"], OMEGA_DEG_S, TABLE1["phi_train"],
        name="paper-train",
    )


def test_trajectory() -> CosineTrajectory:
    """The testing trajectory of Table 1 (φ = 180° for joints 2, 3, 5, 6)."""
    return CosineTrajectory.from_degrees(
        TABLE1["q_min"], TABLE1["q_max_test"], OMEGA_DEG_S, TABLE1["phi_test"],
        name="paper-test",
    )


# pytest would collect a module-level function named test_*; this one is not a test.
test_trajectory.__test__ = False  # type: ignore[attr-defined]

PRESETS = {"paper-train": train_trajectory, "paper-test": test_trajectory}


def preset_trajectory(name: str) -> CosineTrajectory:
    """The trajectory of a named preset; unknown names raise ValueError listing the known."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise SettingsError(
            f"unknown preset {name!r}; choose one of: {', '.join(sorted(PRESETS))}"
        ) from None

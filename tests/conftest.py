"""Shared fixtures for the control, simulation, CLI and report tests.

Units: SI and radians (rad, rad/s, rad/s², N·m, s).
"""

from __future__ import annotations

import numpy as np
import pytest

from robodyn import robots

#: Planar-arm parameters deliberately away from the defaults (and from each other), so that a
#: swapped or dropped parameter changes the numbers.
PLANAR_PARAMS = dict(m1=1.3, m2=0.7, l1=0.9, l2=0.8, lc1=0.4, lc2=0.35, I1=0.05, I2=0.02, gravity=9.81)


def planar_M_C_G(q, qd, p=PLANAR_PARAMS):
    """M (2, 2), C (2, 2), G (2,) of the two-link arm, written out from Spong §7.4.2 by hand."""
    m1, m2, l1, lc1, lc2, I1, I2, g = (p[k] for k in ("m1", "m2", "l1", "lc1", "lc2", "I1", "I2", "gravity"))
    q1, q2 = q
    qd1, qd2 = qd
    c2 = np.cos(q2)
    d11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2
    d12 = m2 * (lc2**2 + l1 * lc2 * c2) + I2
    d22 = m2 * lc2**2 + I2
    h = -m2 * l1 * lc2 * np.sin(q2)
    M = np.array([[d11, d12], [d12, d22]])
    C = np.array([[h * qd2, h * (qd1 + qd2)], [-h * qd1, 0.0]])
    G = np.array(
        [
            (m1 * lc1 + m2 * l1) * g * np.cos(q1) + m2 * lc2 * g * np.cos(q1 + q2),
            m2 * lc2 * g * np.cos(q1 + q2),
        ]
    )
    return M, C, G


@pytest.fixture(scope="session")
def planar():
    """A frictionless two-link arm with the non-default PLANAR_PARAMS."""
    return robots.planar2(**PLANAR_PARAMS)


@pytest.fixture(scope="session")
def planar_zero_g():
    """The same arm without gravity (a free arm: constant torque spins it up)."""
    return robots.planar2(**{**PLANAR_PARAMS, "gravity": 0.0})


@pytest.fixture(scope="session")
def puma():
    return robots.puma560()


class ConstantTorque:
    """A 'controller' that ignores the state and holds one torque (n,) N·m."""

    def __init__(self, tau):
        self.tau = np.asarray(tau, dtype=float)

    def torque(self, t, q, qd, q_d, qd_d, qdd_d):
        return self.tau.copy()

    def describe(self) -> dict:
        return {"kind": "constant", "tau": self.tau.tolist()}


class ScheduledTorque:
    """Torque that depends on the sample only: τ(t) = tau_of_t(t); records every call."""

    def __init__(self, tau_of_t):
        self.tau_of_t = tau_of_t
        self.calls: list[tuple[float, np.ndarray, np.ndarray]] = []

    def torque(self, t, q, qd, q_d, qd_d, qdd_d):
        self.calls.append((float(t), np.array(q), np.array(qd)))
        return np.asarray(self.tau_of_t(t), dtype=float)

    def describe(self) -> dict:
        return {"kind": "scheduled"}

"""Reference trajectories: the paper's eq. (14) and its Table 1 presets.

Units: time in s, angles in rad, angular velocity in rad/s. Degrees appear only in the
``*_deg`` constructors, where a person types the numbers of Table 1.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import SettingsError
__all__ = ["CosineTrajectory", "Trajectory"]


class Trajectory:
    """Interface of a joint-space reference: position, velocity and acceleration at times t."""

    n: int

    def evaluate(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(q_d, qd_d, qdd_d)`` at times ``t``.

        Parameters
        ----------
        t : float or ndarray, shape (N,)
            Time in s.

        Returns
        -------
        q_d, qd_d, qdd_d : ndarray, shape (n,) or (N, n)
            Reference position (rad), velocity (rad/s), acceleration (rad/s²).
        """
        raise NotImplementedError

    def describe(self) -> dict:
        """A JSON-serialisable description, enough to rebuild the trajectory."""
        raise NotImplementedError


@dataclass(frozen=True)
class CosineTrajectory(Trajectory):
    """Eq. (14) as robodyn reads it (docs/paper.md), for each joint i:

    ``q_i(t) = (a_i/2) cos(ω_i t + φ_i) + a_i/2 + q_min,i``,  ``a_i = |q_max,i − q_min,i|``,

    so that ``q_i`` stays inside ``[q_min,i, q_min,i + a_i]``.

    Parameters
    ----------
    q_min, q_max : tuple of float, length n
        Bounds in rad.
    omega : tuple of float, length n
        Angular frequency ω_i in rad/s.
    phi : tuple of float, length n
        Phase φ_i in rad.
    name : str
        A label stored in dataset metadata.
    """

    q_min: tuple[float, ...]
    q_max: tuple[float, ...]
    omega: tuple[float, ...]
    phi: tuple[float, ...]
    name: str = "cosine"

    def __post_init__(self) -> None:
        lengths = {len(self.q_min), len(self.q_max), len(self.omega), len(self.phi)}
        if len(lengths) != 1 or 0 in lengths:
            raise SettingsError(
                "CosineTrajectory: q_min, q_max, omega and phi must be non-empty and of one "
                f"length, got lengths {len(self.q_min)}, {len(self.q_max)}, "
                f"{len(self.omega)}, {len(self.phi)}"
            )
        for label, values in (("q_min", self.q_min), ("q_max", self.q_max),
                              ("omega", self.omega), ("phi", self.phi)):
            if not np.all(np.isfinite(values)):
                raise SettingsError(f"CosineTrajectory: {label} must be finite, got {values}")
        if np.any(np.asarray(self.q_max) < np.asarray(self.q_min)):
            raise SettingsError(
                f"CosineTrajectory: q_max must not be below q_min (eq. 14 moves between them), "
                f"got q_min={list(self.q_min)}, q_max={list(self.q_max)}"
            )
        # Store plain floats so the dataclass stays hashable and JSON-friendly.
        for label in ("q_min", "q_max", "omega", "phi"):
            object.__setattr__(self, label, tuple(float(v) for v in getattr(self, label)))

    @classmethod
    def from_degrees(
        cls,
        q_min_deg: tuple[float, ...],
        q_max_deg: tuple[float, ...],
        omega_deg_s: tuple[float, ...] | float,
        phi_deg: tuple[float, ...] | float = 0.0,
        name: str = "cosine",
    ) -> "CosineTrajectory":
        """Build from the paper's units: bounds and phase in degrees, ω in degrees per second."""
        n = len(q_min_deg)
        omega = np.broadcast_to(np.asarray(omega_deg_s, dtype=float), (n,))
        phi = np.broadcast_to(np.asarray(phi_deg, dtype=float), (n,))
        return cls(
            q_min=tuple(np.deg2rad(q_min_deg)),
            q_max=tuple(np.deg2rad(q_max_deg)),
            omega=tuple(np.deg2rad(omega)),
            phi=tuple(np.deg2rad(phi)),
            name=name,
        )

    @property
    def n(self) -> int:  # type: ignore[override]
        return len(self.q_min)

    def evaluate(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t_arr = np.asarray(t, dtype=float)
        q_min = np.asarray(self.q_min)
        half_amplitude = np.abs(np.asarray(self.q_max) - q_min) / 2.0
        omega = np.asarray(self.omega)
        angle = np.multiply.outer(t_arr, omega) + np.asarray(self.phi)
        cos, sin = np.cos(angle), np.sin(angle)
        q_d = half_amplitude * cos + half_amplitude + q_min
        qd_d = -half_amplitude * omega * sin
        qdd_d = -half_amplitude * omega**2 * cos
        return q_d, qd_d, qdd_d

    def describe(self) -> dict:
        return {
            "kind": "cosine",
            "name": self.name,
            "q_min": list(self.q_min),
            "q_max": list(self.q_max),
            "omega": list(self.omega),
            "phi": list(self.phi),
        }


def trajectory_from_description(description: dict) -> Trajectory:
    """Rebuild a trajectory from :meth:`Trajectory.describe` output (dataset metadata)."""
    if description.get("kind") != "cosine":
        raise SettingsError(f"unknown trajectory kind {description.get('kind')!r}; known: 'cosine'")
    return CosineTrajectory(
        q_min=tuple(description["q_min"]),
        q_max=tuple(description["q_max"]),
        omega=tuple(description["omega"]),
        phi=tuple(description["phi"]),
        name=description.get("name", "cosine"),
    )

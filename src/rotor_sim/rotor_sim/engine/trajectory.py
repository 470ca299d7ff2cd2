"""Result objects of the offline simulations."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Trajectory:
    """A simulated time response, sampled at a fixed interval.

    Attributes
    ----------
    t : (n,) s
    state : (n, 4) x, y (m, from the bearing centre), vx, vy (m/s)
    phase : (n,) shaft angle φ (rad, unwrapped)
    omega : (n,) spin speed Ω (rad/s)
    currents : (n, 4) pole currents (A) held from each sample on (+x, +y, −x, −y); NaN at the end
    air_gap_m : clearance c0, for ρ = r / c0
    """

    t: np.ndarray
    state: np.ndarray
    phase: np.ndarray
    omega: np.ndarray
    currents: np.ndarray
    air_gap_m: float

    @property
    def x(self) -> np.ndarray:
        return self.state[:, 0]

    @property
    def y(self) -> np.ndarray:
        return self.state[:, 1]

    @property
    def rho(self) -> np.ndarray:
        """Radial displacement over the air gap, r / c0."""
        return np.hypot(self.state[:, 0], self.state[:, 1]) / self.air_gap_m

    def to_dict(self) -> dict[str, np.ndarray]:
        return dict(t=self.t, x=self.x, y=self.y, vx=self.state[:, 2], vy=self.state[:, 3],
                    phase=self.phase, omega=self.omega, currents=self.currents)

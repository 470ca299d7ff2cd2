"""Shaft kinematics per control period: spin speed, an optional speed ramp, and the phase.

The simulator node and the offline loops share this class, so a lockstep run and the
offline reference compute the phase with the same arithmetic, bit for bit.

While the speed is constant the phase is evaluated in closed form from the start of the
current segment, φ_k = φ_b + Ω ((k − k_b) T), so it does not accumulate rounding; during a
ramp each period carries a constant Ω̇ (the kernel integrates φ = φ0 + Ω0 s + ½ Ω̇ s²
exactly) and the last period of a ramp lands exactly on the target speed.
"""

from __future__ import annotations

import math


class Shaft:
    """Speed Ω (rad/s), phase φ (rad) and ramp of the shaft, advanced one period at a time."""

    def __init__(self, omega: float, period_s: float, phase0: float = 0.0):
        self.period_s = float(period_s)
        self.omega = float(omega)
        self.target = float(omega)
        self.ramp_rate = 0.0  # rad/s², 0 = speed changes take effect at once
        self._base_phase = float(phase0)
        self._base_k = 0
        self.k = 0
        self.phase = float(phase0)

    def command(self, target: float, ramp_rate: float = 0.0) -> None:
        """Ask for a new speed; with ``ramp_rate`` > 0 it is approached at that rate."""
        if not (math.isfinite(target) and target >= 0.0):
            raise ValueError(f"spin speed: expected a finite value >= 0 rad/s, got {target!r}")
        if not (math.isfinite(ramp_rate) and ramp_rate >= 0.0):
            raise ValueError(f"speed ramp: expected a finite rate >= 0 rad/s^2, got {ramp_rate!r}")
        self.target = float(target)
        self.ramp_rate = float(ramp_rate)
        if ramp_rate == 0.0:
            self._rebase(self.target)

    def _rebase(self, omega: float) -> None:
        self._base_phase = self.phase
        self._base_k = self.k
        self.omega = omega

    def omega_dot(self) -> float:
        """Ω̇ (rad/s²) over the coming period."""
        gap = self.target - self.omega
        if gap == 0.0 or self.ramp_rate == 0.0:
            return 0.0
        step = self.ramp_rate * self.period_s
        return math.copysign(self.ramp_rate, gap) if abs(gap) > step else gap / self.period_s

    def advance(self) -> None:
        """Move to the start of the next period."""
        a = self.omega_dot()
        T = self.period_s
        self.k += 1
        if a == 0.0:
            self.phase = self._base_phase + self.omega * ((self.k - self._base_k) * T)
            return
        self.phase = self.phase + self.omega * T + 0.5 * a * T * T
        new = self.omega + a * T
        if (a > 0 and new >= self.target) or (a < 0 and new <= self.target):
            new = self.target
        self._rebase(new)

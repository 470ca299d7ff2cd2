"""Velocity from sampled displacement: a first-order filtered (\"dirty\") derivative."""

from __future__ import annotations

import math


class FilteredDerivative:
    """v_k = a v_k−1 + (1 − a)(q_k − q_k−1)/T with a = exp(−2π f_c T).

    The discrete equivalent of s/(1 + s/ω_c) (ω_c = 2π f_c) under a backward difference; the
    first sample gives v = 0.
    """

    def __init__(self, period_s: float, cutoff_hz: float):
        if not (period_s > 0 and cutoff_hz > 0):
            raise ValueError(f"derivative filter: need period_s > 0 and cutoff_hz > 0, got {period_s}, {cutoff_hz}")
        self.T = float(period_s)
        self.a = math.exp(-2.0 * math.pi * cutoff_hz * period_s)
        self.q = None
        self.v = 0.0

    def update(self, q: float) -> float:
        if self.q is not None:
            self.v = self.a * self.v + (1.0 - self.a) * (q - self.q) / self.T
        self.q = q
        return self.v

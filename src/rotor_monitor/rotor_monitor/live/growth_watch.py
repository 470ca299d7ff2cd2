"""Is the orbit growing exponentially?  A live estimate of the loop's spectral radius (used by
``monitor_node``).

An unstable sampled loop grows like ρ^k, with ρ > 1 the spectral radius of the loop per control
period (:func:`rotor_sim.analysis.linear.sampled_spectral_radius`).  The watch measures it from
the displacement samples alone:

* the samples (sample index k = stamp / T, so the estimate is in simulated time and the same in
  lockstep and real time) are grouped in blocks of ``block_periods`` periods, and each block
  keeps its peak r/c0: the envelope, free of the oscillation inside the block;
* over the newest ``window_blocks`` blocks, a least-squares line through log(peak) against k
  gives ρ̂ = exp(slope) per period, and the same over the newest half gives ρ̂₂;
* the orbit is **growing** when ρ̂ ≥ ``warn_rate`` and ρ̂₂ ≥ ``warn_rate`` (the growth goes on
  to the end of the window), and the line fits (R² ≥ ``min_r2``: exponential, not a burst); it
  stays growing until ρ̂₂ falls below 1 + (``warn_rate`` − 1)/2 (hysteresis: one report each
  way, not a flicker while the fit wobbles).

A steady orbit has ρ̂ ≈ 1 (block peaks ripple by a per cent or so when the block is not a
whole number of revolutions, a slope of order 1e-4 per period over 100 periods); a decaying
transient has ρ̂ < 1; the build-up of a forced orbit from rest levels off, so ρ̂₂ falls to ≈ 1
while ρ̂ is still above it.  The default ``warn_rate`` 1.002 per period (an e-fold in 500
periods) is far above the ripple and far below the ρ of a loop that loses stability by delay
(1.0126 at 6 periods of delay for the ``pd`` gains).  At ρ̂ the stator (r/c0 = 1) is
ln(1/peak) / ln ρ̂ periods away; that is reported too.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

GROWING, SETTLED = "growing", "settled"


class GrowthWatch:
    def __init__(self, block_periods: int = 10, window_blocks: int = 10, warn_rate: float = 1.002,
                 min_r2: float = 0.9):
        if int(block_periods) != block_periods or block_periods < 1:
            raise ValueError(f"block_periods: expected a whole number >= 1, got {block_periods!r}")
        if int(window_blocks) != window_blocks or window_blocks < 4:
            raise ValueError(f"window_blocks: expected a whole number >= 4, got {window_blocks!r}")
        if not (math.isfinite(warn_rate) and warn_rate > 1.0):
            raise ValueError(f"warn_rate: expected a growth factor per period > 1, got {warn_rate!r}")
        self.block_periods = int(block_periods)
        self.window_blocks = int(window_blocks)
        self.warn_rate = float(warn_rate)
        self.min_r2 = float(min_r2)
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new run: simulated time went back)."""
        self.blocks: deque[tuple[int, float]] = deque(maxlen=self.window_blocks)  # (block index, peak r/c0)
        self._block: int | None = None
        self._peak = 0.0
        self.newest_k: int | None = None
        self.state = SETTLED
        self.rate: float | None = None  # ρ̂ of the newest full window, per period
        self.rate_recent: float | None = None
        self.r2: float | None = None

    def add(self, k: int, rho: float) -> str | None:
        """Sample ``k`` (index) with r/c0 = ``rho``; returns ``"growing"`` or ``"settled"`` on a change."""
        if not math.isfinite(rho):
            return None
        if self.newest_k is not None and k < self.newest_k:
            self.reset()
        self.newest_k = k if self.newest_k is None else max(self.newest_k, k)
        b = k // self.block_periods
        event = None
        if self._block is not None and b != self._block:
            event = self._close_block()
        if self._block != b:
            self._block, self._peak = b, 0.0
        self._peak = max(self._peak, rho)
        return event

    def _close_block(self) -> str | None:
        if self._peak > 0.0:
            self.blocks.append((self._block, self._peak))
        if len(self.blocks) < self.window_blocks:
            return None
        b = np.array([i for i, _ in self.blocks], dtype=float) * self.block_periods
        y = np.log([p for _, p in self.blocks])
        slope, r2 = _fit(b, y)
        half = self.window_blocks // 2
        slope2, _ = _fit(b[half:], y[half:])
        self.rate, self.rate_recent, self.r2 = math.exp(slope), math.exp(slope2), r2
        if self.state == SETTLED:
            growing = self.rate >= self.warn_rate and self.rate_recent >= self.warn_rate and r2 >= self.min_r2
        else:  # hysteresis: growing until the newest half grows at less than half the warning rate
            growing = self.rate_recent >= 1.0 + 0.5 * (self.warn_rate - 1.0)
        new = GROWING if growing else SETTLED
        if new != self.state:
            self.state = new
            return new
        return None

    @property
    def peak(self) -> float:
        """Peak r/c0 of the newest closed block (0 before any)."""
        return self.blocks[-1][1] if self.blocks else 0.0

    def periods_to_stator(self) -> float | None:
        """Periods until r/c0 = 1 at the current rate (None unless growing below the stator)."""
        if self.rate is None or self.rate <= 1.0 or not (0.0 < self.peak < 1.0):
            return None
        return math.log(1.0 / self.peak) / math.log(self.rate)

    def values(self) -> dict:
        """The estimate, for a diagnostic status."""
        ttc = self.periods_to_stator()
        return {"rate_per_period": self.rate if self.rate is not None else "none",
                "rate_recent_per_period": self.rate_recent if self.rate_recent is not None else "none",
                "r2": self.r2 if self.r2 is not None else "none", "peak_rho": self.peak,
                "periods_to_stator": ttc if ttc is not None else "none", "warn_rate": self.warn_rate,
                "window_periods": self.block_periods * self.window_blocks}


def _fit(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Least-squares slope of y(x) and R² of the line."""
    x = x - x.mean()
    sxx = float(x @ x)
    if sxx == 0.0:
        return 0.0, 0.0
    yc = y - y.mean()
    slope = float(x @ yc) / sxx
    syy = float(yc @ yc)
    r2 = 1.0 if syy == 0.0 else (slope * slope * sxx) / syy
    return slope, r2

"""Running summary of the twin's motion: peak r/c0, rub, sample rate."""

from __future__ import annotations

import math


class LoopSummary:
    """Accumulates displacement samples; :meth:`window` reports and restarts the window."""

    def __init__(self, air_gap_m: float):
        self.c0 = air_gap_m
        self.total = self.rub_samples = self.bad = 0  # finite samples, of them touching the stator; non-finite
        self.peak_rho = 0.0
        self._win_n, self._win_peak, self._win_rub = 0, 0.0, False  # the current window's
        self.first_t = None  # of the current run
        self.last_t = None
        self.runs = 0
        self._earlier_sim_time_s = 0.0  # simulated time of the runs before a restart

    def add(self, t: float, x: float, y: float) -> None:
        if not (math.isfinite(x) and math.isfinite(y)):
            self.bad += 1
            return
        rho = math.hypot(x, y) / self.c0
        self.total += 1
        self._win_n += 1
        self.peak_rho = max(self.peak_rho, rho)
        self._win_peak = max(self._win_peak, rho)
        if rho > 1.0:
            self.rub_samples += 1
            self._win_rub = True
        if self.first_t is None:  # the run's first sample
            self.first_t = t
            self.runs += 1
        self.last_t = t

    def _run_time_s(self) -> float:
        return 0.0 if self.first_t is None else self.last_t - self.first_t

    def new_run(self) -> None:
        """The simulator restarted (the monitor's input health saw time go back): the totals go
        on, the simulated time of the run so far is kept."""
        if self.first_t is not None:
            self._earlier_sim_time_s += self._run_time_s()
            self.first_t = None

    def window(self, wall_s: float) -> dict:
        out = {"peak_rho": self._win_peak, "rub": self._win_rub,
               "sample_rate_hz": self._win_n / wall_s if wall_s > 0 else 0.0,
               "last_sample_s": self.last_t if self.total else float("nan")}  # newest stamp received
        self._win_n, self._win_peak, self._win_rub = 0, 0.0, False
        return out

    def totals(self) -> dict:
        return {"samples": self.total, "peak_rho": self.peak_rho, "rub": self.rub_samples > 0,
                "rub_fraction": self.rub_samples / self.total if self.total else 0.0,
                "non_finite_samples": self.bad,
                "sim_time_s": self._earlier_sim_time_s + self._run_time_s(),
                "simulator_runs": self.runs}

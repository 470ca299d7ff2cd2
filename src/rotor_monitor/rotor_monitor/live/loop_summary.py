"""Running summary of the twin's motion: peak r/c0, rub, sample rate.

A displacement that is not finite, or beyond ``MAX_RHO`` air gaps, is refused: counted by reason
and kept out of every figure (a rotor inside its stator cannot be there; the simulator itself
stops a run as unbounded at 10 air gaps, ``unbounded_rho``, so twice that never refuses a sample
it publishes)."""

from __future__ import annotations

import math

MAX_RHO = 20.0  # r/c0 beyond which a displacement is not physical (refused)


def refusal(x: float, y: float, c0: float, max_rho: float = MAX_RHO) -> str | None:
    """Why a displacement (m) is refused, or None: ``non_finite``, ``beyond_air_gaps``."""
    if not (math.isfinite(x) and math.isfinite(y)):
        return "non_finite"
    if math.hypot(x, y) > max_rho * c0:
        return "beyond_air_gaps"
    return None


class LoopSummary:
    """Accumulates displacement samples; :meth:`window` reports and restarts the window."""

    def __init__(self, air_gap_m: float, stator_offset_m: tuple[float, float] = (0.0, 0.0)):
        self.c0 = air_gap_m
        self.xi = (float(stator_offset_m[0]), float(stator_offset_m[1]))  # the stator centre (MODEL.md §5.2)
        self.total = self.rub_samples = 0  # accepted samples, of them touching the stator
        self.refused: dict[str, int] = {}  # by reason: non_finite, beyond_air_gaps, and the node's own
        self.peak_rho = 0.0
        self._win_n, self._win_peak, self._win_rub = 0, 0.0, False  # the current window's
        self.first_t = None  # of the current run
        self.last_t = None  # the newest stamp received
        self.runs = 0
        self._earlier_sim_time_s = 0.0  # simulated time of the runs before a restart
        #: samples that came again with other values than the first of their stamp (a second publisher:
        #: which one is the simulator's cannot be told, and the first was taken into the figures)
        self.conflicts = 0

    @property
    def bad(self) -> int:
        """Non-finite samples refused."""
        return self.refused.get("non_finite", 0)

    def refuse(self, reason: str) -> None:
        """Count a sample refused for ``reason`` (it changes nothing else)."""
        self.refused[reason] = self.refused.get(reason, 0) + 1

    def check(self, x: float, y: float) -> bool:
        """True when the displacement is acceptable; else it is counted as refused."""
        reason = refusal(x, y, self.c0)
        if reason is not None:
            self.refuse(reason)
        return reason is None

    def add(self, t: float, x: float, y: float) -> bool:
        """One displacement sample; False when it is refused (:func:`refusal`)."""
        if not self.check(x, y):
            return False
        rho = math.hypot(x, y) / self.c0
        self.total += 1
        self._win_n += 1
        self.peak_rho = max(self.peak_rho, rho)
        self._win_peak = max(self._win_peak, rho)
        if math.hypot(x - self.xi[0], y - self.xi[1]) > self.c0:  # in the stator
            self.rub_samples += 1
            self._win_rub = True
        if self.first_t is None:  # the run's first sample
            self.first_t = self.last_t = t
            self.runs += 1
        self.last_t = max(self.last_t, t)
        return True

    def _run_time_s(self) -> float:
        return 0.0 if self.first_t is None else self.last_t - self.first_t

    def new_run(self) -> None:
        """The simulator restarted (the monitor saw time go back to 0 and the samples go on in
        order): the totals go on, the simulated time of the run so far is kept."""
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
                "non_finite_samples": self.bad, "refused_samples": dict(self.refused),
                "sim_time_s": self._earlier_sim_time_s + self._run_time_s(),
                "simulator_runs": self.runs, "conflicting_samples": self.conflicts}

"""Loop statistics of the simulator: round-trip latency, tick jitter, missed deadlines."""

from __future__ import annotations

from collections import deque

import numpy as np

RING = 4096  # samples whose send time is remembered for the round-trip latency
KEEP = 100_000  # latencies and tick lateness kept for the percentiles (the newest; memory stays bounded)
#: the newest latencies and lateness the once-a-second /diagnostics summarise: percentiles of all KEEP values
#: took 11 ms (100,000 values, measured), a stall of eleven periods in the loop's own thread every
#: second; 1,000 take 0.3 ms
RECENT = 1000


class SimStats:
    """Counts and timings the simulator reports on /diagnostics and in its stats file.

    Round trip: wall time from publishing sample k to receiving currents stamped k.
    Jitter: lateness of each real-time tick after its due wall time.  A *missed* period
    is one that ran more than one period late (it was caught up in a burst).
    Refused input: ``refused`` {reason: count}, the dict the node's input gate counts in
    (``rotor_sim.ros.input_gate``); ``too_old`` is reported as ``stale_answers`` (lateness), the
    rest as ``dropped_messages``.  Only accepted answers reach :meth:`answered`.
    """

    def __init__(self, refused: dict[str, int] | None = None):
        self._sent = np.full(RING, np.nan)
        self._sent_k = np.full(RING, -1, dtype=np.int64)
        self._published = np.full(RING, np.nan)  # last publication (first or resend) of each sample
        self.latencies: deque[float] = deque(maxlen=KEEP)
        self.lateness: deque[float] = deque(maxlen=KEEP)
        self.recent_latencies: deque[float] = deque(maxlen=RECENT)
        self.recent_lateness: deque[float] = deque(maxlen=RECENT)
        self.ticks_run = 0
        self.missed = 0
        self.skipped = 0
        self.refused: dict[str, int] = {} if refused is None else refused
        self.answers = 0
        self._t0 = self._t_last = None  # wall times of the first and the last real-time tick
        self._first_answer = self._last_answer = None

    def sent(self, k: int, now: float) -> None:
        """Sample k was published at ``now`` (a resend keeps the first time for the latency)."""
        i = k % RING
        if self._sent_k[i] != k:
            self._sent[i], self._sent_k[i] = now, k
        self._published[i] = now

    @property
    def stale(self) -> int:
        """Answers refused as too old (real time: lateness, not a wrong message)."""
        return self.refused.get("too_old", 0)

    @property
    def dropped(self) -> int:
        """Messages refused as wrong (every reason but ``too_old``)."""
        return sum(n for r, n in self.refused.items() if r != "too_old")

    def answered(self, k: int, now: float) -> None:
        """An accepted answer to sample k arrived at ``now``."""
        i = k % RING
        if self._sent_k[i] == k and np.isfinite(self._sent[i]):
            self.latencies.append(now - self._sent[i])
            self.recent_latencies.append(self.latencies[-1])
            self._sent[i] = np.nan  # count each sample's first answer only
        self.answers += 1
        if self._first_answer is None:
            self._first_answer = now
        self._last_answer = now

    def overdue(self, k: int, now: float, timeout: float) -> bool:
        i = k % RING
        return self._sent_k[i] == k and np.isfinite(self._sent[i]) and now - self._published[i] > timeout

    def tick_at(self, now: float, backlog: int, late_s: float) -> None:
        """A real-time tick runs at ``now``, ``late_s`` after its due time, with ``backlog`` ticks
        due (1 = on time)."""
        if self._t0 is None:
            self._t0 = now
        if backlog > 1:
            self.missed += 1
        self.lateness.append(late_s)
        self.recent_lateness.append(late_s)
        self.ticks_run += 1
        self._t_last = now

    def overrun(self, dropped: int) -> None:
        """``dropped`` periods were skipped, not simulated, to get back to real time."""
        self.missed += dropped
        self.skipped += dropped

    def summary(self, with_samples: bool = False, recent: bool = False) -> dict:
        """The counts, and the round-trip and lateness percentiles of the whole run (the newest ``KEEP``), or
        with ``recent`` of the newest ``RECENT`` only (what /diagnostics reports once a second)."""
        lat = np.array(self.recent_latencies if recent else self.latencies)
        p50, p99, top = (np.percentile(lat, 50), np.percentile(lat, 99), lat.max()) if lat.size else (np.nan,) * 3
        out = {
            "answers": self.answers,
            "dropped_messages": self.dropped,
            "stale_answers": self.stale,
            "refused": dict(sorted(self.refused.items())),
            "missed_periods": self.missed,
            "skipped_periods": self.skipped,
            "latency_p50_s": float(p50),  # NaN before any answer
            "latency_p99_s": float(p99),
            "latency_max_s": float(top),
        }
        if self.ticks_run > 1:
            out["ticks_run"] = self.ticks_run
            out["tick_lateness_p99_s"] = float(np.percentile(np.array(self.recent_lateness if recent else
                                                                      self.lateness), 99))
            out["wall_s"] = self._t_last - self._t0
        if self._first_answer is not None:
            out["loop_wall_s"] = self._last_answer - self._first_answer
        if with_samples:
            out["latencies_s"] = [float(v) for v in self.latencies]
        return out

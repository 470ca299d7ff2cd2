"""Delay and drop the controller's answers by sample index (the logic of ``fault_relay``).

The answer to sample k carries stamp k·T.  :meth:`AnswerDelay.relay` takes it and returns what
goes on to the simulator: **stamped k**, the currents of the newest answer to a sample
≤ k − d (``delay_periods``), or the bias currents while there is none yet, which is what the
delay line of the sampled PD holds before its first command.  Keeping the stamp k matters:

* in lockstep the simulator runs period k only once it has an answer stamped k, so a relay that
  held the answer back would stop the loop; answering k with the currents computed for k − d
  is exactly a delay of d periods, on top of the simulator's own ``controller.delay_periods``
  (total d + delay_periods, what :func:`~rotor_controller.offline.closed_loop.simulate_sampled` and
  :func:`~rotor_sim.analysis.linear.sampled_spectral_radius` must be given);
* in real time the simulator ignores answers to samples older than ``max_answer_age_periods``;
  re-stamped, the delayed currents are applied, d periods on top of the real-time loop's own
  delay (one period when the answers are on time).

Each answer is then dropped with probability ``drop_rate`` (a seeded generator: a run can be
repeated).  A stamp older than the newest one seen starts a new run (a restarted simulator):
the history is forgotten.  Resent samples repeat a stamp; the newer answer replaces the older.
"""

from __future__ import annotations

import math
import random
from collections import deque

import numpy as np

MAX_DELAY = 1000


class AnswerDelay:
    def __init__(self, delay_periods: int, drop_rate: float, seed: int, bias_current_a: float):
        self.set_delay(delay_periods)
        self.set_drop_rate(drop_rate)
        self.rng = random.Random(seed)
        self.bias = np.full(4, float(bias_current_a))
        self.history: deque[tuple[int, np.ndarray]] = deque(maxlen=MAX_DELAY + 2)
        self.received = self.forwarded = self.dropped = self.bias_answers = self.new_runs = 0
        self.run = self.max_run = 0  # consecutive drops: now, and the longest so far

    def set_delay(self, d: int) -> None:
        if isinstance(d, bool) or int(d) != d or not (0 <= d <= MAX_DELAY):
            raise ValueError(f"delay_periods: expected a whole number in [0, {MAX_DELAY}], got {d!r}")
        self.delay = int(d)

    def set_drop_rate(self, r: float) -> None:
        if not (math.isfinite(r) and 0.0 <= r <= 1.0):
            raise ValueError(f"drop_rate: expected a probability in [0, 1], got {r!r}")
        self.drop_rate = float(r)

    def relay(self, k: int, currents) -> np.ndarray | None:
        """The answer to sample ``k``: the currents to send stamped k, or None when it is dropped."""
        self.received += 1
        cur = np.array(currents, dtype=np.float64)
        h = self.history
        if h and k < h[-1][0]:
            h.clear()
            self.new_runs += 1
        if h and h[-1][0] == k:
            h[-1] = (k, cur)
        else:
            h.append((k, cur))
        out = None
        target = k - self.delay
        for j, c in reversed(h):
            if j <= target:
                out = c
                break
        if out is None:
            out = self.bias
            self.bias_answers += 1
        if self.drop_rate > 0.0 and self.rng.random() < self.drop_rate:
            self.dropped += 1
            self.run += 1
            self.max_run = max(self.max_run, self.run)
            return None
        self.run = 0
        self.forwarded += 1
        return out

    def counts(self) -> dict:
        return {"received": self.received, "forwarded": self.forwarded, "dropped": self.dropped,
                "bias_answers": self.bias_answers, "new_runs": self.new_runs, "max_consecutive_drops": self.max_run}

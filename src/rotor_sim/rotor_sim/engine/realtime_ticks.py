"""When a real-time tick may run, and which coil currents it applies (no ROS here).

The simulator's tick k integrates [t_k, t_k+1) and is due on the wall clock at
``wall0 + (k + 1) T / real_time_factor``.  It applies the controller's answer to sample
``k − d`` (``d = controller.delay_periods``), the same delay line lockstep and the offline
``simulate_sampled`` use, so a real-time run in which every answer came in time is the
lockstep run, sample for sample.

A due tick whose answer has not arrived yet *waits* for it, up to ``wait_periods`` periods
after the later of its due time and the moment the sample it needs was published.  The
simulator's own lateness (a late timer wake-up, a burst of load) therefore never turns into a
longer control delay: a backlog is caught up at the pace of the loop, one answered sample at
a time.  Past the wait, the tick runs with the newest answer it has (a *late answer*,
counted: the delay was longer than ``d`` for that period).  It never waits once the watchdog
has fired, or for an answer that will not come (the controller already answered a later
sample: its input queue is one deep).
"""

from __future__ import annotations

import numpy as np

KEEP = 64  # answers (and send times) remembered, in samples


class AnswerBook:
    """Coil currents received, by the index of the sample they answer.

    Invariant: ``newest`` never passes ``published``, the newest sample the simulator has
    published (:meth:`RealTimeTicks.sent` keeps it).  A sample not sent yet has no real answer,
    and one answer stamped far ahead would otherwise move ``newest`` there: every tick would
    then stop waiting (a later sample looks answered) and the pruning below would forget the
    real answers.  The caller refuses such an answer first (``CurrentsGate``, reason ``ahead``);
    :meth:`put` refuses it again by itself.  ``published`` None (a book used alone): no limit.
    """

    def __init__(self, keep: int = KEEP):
        self.keep = keep
        self._by_k: dict[int, np.ndarray] = {}
        self.newest = -1
        self.published: int | None = None

    def put(self, k: int, currents: np.ndarray) -> bool:
        """Keep the answer to sample k; False (nothing kept) when k is negative or not published."""
        if k < 0 or (self.published is not None and k > self.published):
            return False
        self._by_k[k] = currents
        if k > self.newest:
            self.newest = k
        if len(self._by_k) > 2 * self.keep:
            floor = self.newest - self.keep
            self._by_k = {j: c for j, c in self._by_k.items() if j >= floor}
        return True

    def get(self, k: int):
        return self._by_k.get(k)

    def at_or_before(self, k: int):
        """The answer to the latest sample <= k that was answered, or None."""
        for j in range(k, max(k - self.keep, -1), -1):
            c = self._by_k.get(j)
            if c is not None:
                return c
        return None


class RealTimeTicks:
    """The real-time tick rule of ``sim_node`` (see the module docstring)."""

    def __init__(self, period_s: float, real_time_factor: float, delay_periods: int, wait_periods: float,
                 bias_currents):
        self.wall_period = period_s / real_time_factor
        self.delay = int(delay_periods)
        self.wait = wait_periods * self.wall_period
        self.bias = np.array(bias_currents, dtype=np.float64)
        self.book = AnswerBook()
        self._sent = np.full(KEEP, np.nan)
        self._sent_k = np.full(KEEP, -1, dtype=np.int64)
        self.wall0: float | None = None
        self.late_answers = 0
        self.superseded = 0  # of the late answers: the controller had skipped the sample
        self.late_ticks: list[int] = []  # the first ones, for the stats file

    def sent(self, k: int, now: float) -> None:
        """Sample k was published at ``now``: its answer may come (the book's limit)."""
        i = k % KEEP
        if self._sent_k[i] != k:  # a resend keeps the first publication time
            self._sent[i], self._sent_k[i] = now, k
        if self.book.published is None or k > self.book.published:
            self.book.published = k

    def due(self, now: float) -> int:
        """How many ticks the wall clock says should have run by ``now``."""
        return int((now - self.wall0) / self.wall_period)

    def due_time(self, k: int) -> float:
        """Wall time at which tick k (the one producing sample k + 1) is due."""
        return self.wall0 + (k + 1) * self.wall_period

    def drop_backlog(self, behind: int) -> None:
        """Skip ``behind − 1`` periods of wall time instead of catching them up."""
        self.wall0 += (behind - 1) * self.wall_period

    def currents_for(self, k: int, now: float, may_wait: bool):
        """Currents for tick k at wall time ``now``, or None: wait for the answer."""
        need = k - self.delay
        if need < 0:
            return self.bias  # before any answer the amplifiers carry the bias (as the delay line)
        exact = self.book.get(need)
        if exact is not None:
            return exact
        if self.book.newest > need:
            self.superseded += 1  # the controller answered a later sample: this answer will not come
        elif may_wait:
            i = need % KEEP
            sent = self._sent[i] if self._sent_k[i] == need else now
            if now < max(self.due_time(k), sent) + self.wait:
                return None
        self.late_answers += 1
        if len(self.late_ticks) < 1000:
            self.late_ticks.append(k)
        held = self.book.at_or_before(need)
        return self.bias if held is None else held

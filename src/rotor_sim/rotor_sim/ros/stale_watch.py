"""Is a node's input stream alive?  Pure (no rclpy): used by ``controller_node`` and ``monitor_node``.

:class:`StaleWatch` follows one input stream (the simulator's samples) in wall time:

* ``waiting``: no sample ever arrived (a node started before the simulator).  Not an alarm:
  nothing has gone missing yet.
* ``fresh``: the newest sample is at most ``stale_after_s`` old.
* ``stale``: it is older: the simulator died, stalled or was cut off.

:meth:`StaleWatch.seen` and :meth:`StaleWatch.check` return the transition (``"stale"``,
``"recovered"``) once, so a node logs and publishes each change once, not on every check.

:class:`SampleClock` notices simulated time going backwards, which is what a restarted
simulator does (it starts again at sample 0): a node then drops what it keeps per sample
index or per window, since the old indices now belong to another run.
"""

from __future__ import annotations

import math

WAITING, FRESH, STALE = "waiting", "fresh", "stale"


class StaleWatch:
    def __init__(self, stale_after_s: float):
        if not (math.isfinite(stale_after_s) and stale_after_s > 0):
            raise ValueError(f"stale_after_s: expected a finite time > 0 s, got {stale_after_s!r}")
        self.stale_after_s = float(stale_after_s)
        self.state = WAITING
        self.last_rx: float | None = None
        self.stale_since: float | None = None
        self.stale_count = 0  # how many times the stream went stale

    def age(self, now: float) -> float | None:
        """Wall seconds since the newest sample, None while waiting."""
        return None if self.last_rx is None else now - self.last_rx

    def seen(self, now: float) -> str | None:
        """A sample arrived at wall time ``now``; ``"recovered"`` when the stream was stale, else None."""
        was = self.state
        self.last_rx = now
        self.state = FRESH
        if was == STALE:
            self.stale_since = None
            return "recovered"
        return None

    def check(self, now: float) -> str | None:
        """Call periodically; ``"stale"`` once when the newest sample gets older than ``stale_after_s``."""
        if self.state == FRESH and now - self.last_rx > self.stale_after_s:
            self.state = STALE
            self.stale_since = self.last_rx
            self.stale_count += 1
            return "stale"
        return None


class SampleClock:
    """The newest sample stamp of a stream; :meth:`update` says when time went backwards."""

    def __init__(self):
        self.newest_ns: int | None = None
        self.jumps = 0

    def update(self, stamp_ns: int) -> bool:
        """True when ``stamp_ns`` is older than the newest stamp seen (a new run); a repeated
        stamp (a resent sample) is not a jump."""
        back = self.newest_ns is not None and stamp_ns < self.newest_ns
        if back:
            self.jumps += 1
        if back or self.newest_ns is None or stamp_ns > self.newest_ns:
            self.newest_ns = stamp_ns
        return back

"""Log a warning at most once per second *per kind*, so one kind of bad input cannot hide
another (rclpy's own throttle is per call site)."""

from __future__ import annotations

import time


class KindThrottle:
    def __init__(self, logger, period_s: float = 1.0):
        self.logger = logger
        self.period_s = period_s
        self._last: dict[str, float] = {}

    def warn(self, kind: str, text: str) -> None:
        now = time.monotonic()
        if now - self._last.get(kind, -1e9) >= self.period_s:
            self._last[kind] = now
            self.logger.warning(text)

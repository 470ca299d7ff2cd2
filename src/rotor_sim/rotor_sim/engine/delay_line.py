"""Transport delay of whole control periods (shared by the sampled PD and the simulator)."""

from __future__ import annotations

from collections import deque

import numpy as np


class DelayLine:
    """``push(command)`` returns the command pushed ``delay`` periods earlier.

    Until ``delay`` commands have been pushed it returns ``initial`` (for the coil currents:
    what the amplifiers carry before any command, the bias currents).
    """

    def __init__(self, delay: int, initial):
        if isinstance(delay, bool) or int(delay) != delay or delay < 0:
            raise ValueError(f"delay: expected a whole number of control periods >= 0, got {delay!r}")
        self.delay = int(delay)
        init = np.array(initial, dtype=np.float64)
        self._line: deque[np.ndarray] = deque(init.copy() for _ in range(self.delay))

    def push(self, command) -> np.ndarray:
        self._line.append(np.array(command, dtype=np.float64))
        return self._line.popleft()

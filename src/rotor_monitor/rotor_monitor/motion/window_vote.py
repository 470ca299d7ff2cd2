"""The vote of the windows: one class for a series, one definition of its confidence, one spelling.

Both the whole-series verdict (:func:`rotor_monitor.motion.classifier.classify_series`, what
``rotor-monitor classify`` prints) and the live run summary (the monitor's
:class:`rotor_monitor.live.live_classifier.ClassHistory`, what ``rotor-twin run`` prints) take
their class and confidence from :class:`WindowVote` (docs/CLASSIFIER.md §4):

* the leading ``transient`` windows are skipped (the run-up, the settling);
* of the rest, the class with the most windows wins, a tie going to the latest; a periodic
  class takes the period most of its windows have (a tie: the latest);
* **confidence** = (windows that agree / windows voting) × (mean confidence of those that agree):
  two windows that disagree cannot give more than 0.5.

The whole-series verdict may then replace the vote from what only the whole series shows
(growth over every window, a section that drifts): :func:`classify_series` says so in its reason.
The vote keeps counts and sums only, so a run of any length costs the same memory.

A class is spelled :func:`class_name`: ``periodic-n``, ``quasi-periodic``, ``chaotic``,
``transient``, ``unbounded``; everywhere (summaries, JSON, topics, Rerun, the command line).
"""

from __future__ import annotations

from dataclasses import dataclass, field


def class_name(cls: str, period: int | None = None) -> str:
    """The one spelling of a class: ``periodic-<n>`` for periodic motion of period n, else the class."""
    if cls == "periodic":
        if period is None:
            raise ValueError("periodic motion needs its period")
        return f"periodic-{int(period)}"
    return cls


@dataclass(frozen=True)
class VoteResult:
    cls: str
    period: int | None
    confidence: float
    agree: int  # windows of the winning class (and period)
    voting: int  # windows after the leading transient ones
    skipped: int  # leading transient windows

    @property
    def name(self) -> str:
        return class_name(self.cls, self.period)


@dataclass
class WindowVote:
    """Add the windows' ``(class, period, confidence)`` in order; :meth:`result` is the vote."""

    skipped: int = 0  # leading transient windows (while no other came yet)
    transient_confidence: float = 0.0  # their summed confidence
    _n: int = 0  # windows after the leading transient ones
    _count: dict = field(default_factory=dict)  # class -> windows
    _conf: dict = field(default_factory=dict)  # class -> summed confidence
    _last: dict = field(default_factory=dict)  # class -> index of its latest window (ties)
    _periods: dict = field(default_factory=dict)  # period -> [windows, summed confidence, latest index]

    def add(self, cls: str, period: int | None, confidence: float) -> None:
        if self._n == 0 and cls == "transient":
            self.skipped += 1
            self.transient_confidence += confidence
            return
        i = self._n
        self._n += 1
        self._count[cls] = self._count.get(cls, 0) + 1
        self._conf[cls] = self._conf.get(cls, 0.0) + confidence
        self._last[cls] = i
        if cls == "periodic":
            entry = self._periods.setdefault(period, [0, 0.0, i])
            entry[0] += 1
            entry[1] += confidence
            entry[2] = i

    def result(self) -> VoteResult | None:
        """The vote, or None before any window."""
        if self._n == 0:
            if not self.skipped:
                return None
            return VoteResult("transient", None, self.transient_confidence / self.skipped, self.skipped,
                              self.skipped, self.skipped)
        cls = max(self._count, key=lambda c: (self._count[c], self._last[c]))
        n, conf, period = self._count[cls], self._conf[cls], None
        if cls == "periodic":
            period = max(self._periods, key=lambda p: (self._periods[p][0], self._periods[p][2]))
            n, conf = self._periods[period][0], self._periods[period][1]
        return VoteResult(cls, period, n / self._n * (conf / n), n, self._n, self.skipped)

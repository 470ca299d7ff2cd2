"""Sliding-window classification of a live sample stream (used by ``monitor_node``).

Samples arrive one control period at a time.  The buffer keeps the newest ``window_rev``
shaft revolutions; every ``hop_rev`` revolutions the window is classified with
:func:`classifier.classify_window`, exactly as ``rotor-monitor classify`` does offline, and
the new Poincaré points (one per revolution, at the section phase) are handed out once each.
The node joins the parts of a sample by stamp first (:mod:`rotor_sim.ros.stamp_join`).  A sample
with a value that is not finite, or a displacement beyond ``MAX_RHO`` air gaps (not physical: see
:mod:`.loop_summary`), is refused and counted by reason (``refused``): it never enters a window.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from rotor_monitor.live.loop_summary import MAX_RHO
from rotor_monitor.motion import poincare
from rotor_monitor.motion.classifier import HOP_REV, WINDOW_REV, WindowResult, classify_window
from rotor_monitor.motion.series import SeriesError, make_series
from rotor_monitor.motion.window_vote import WindowVote, class_name


class LiveClassifier:
    def __init__(self, air_gap_m: float, window_rev: float = WINDOW_REV, hop_rev: float = HOP_REV,
                 phase0: float = 0.0, max_samples: int = 2_000_000, stator_m: complex = 0j):
        if not (window_rev > 0 and hop_rev > 0):
            raise ValueError(f"window_rev, hop_rev: expected > 0 revolutions, got {window_rev}, {hop_rev}")
        self.air_gap_m = air_gap_m
        self.stator_m = complex(stator_m)  # the stator centre (MODEL.md §5.2), for the rub share
        self.window_rev = float(window_rev)
        self.hop_rev = float(hop_rev)
        self.phase0 = phase0
        self.buf: deque[tuple] = deque(maxlen=max_samples)
        self._next_phase = None  # shaft phase at which the next window is due
        self._last_point_t = -math.inf
        self.last: WindowResult | None = None
        self.refused: dict[str, int] = {}

    @classmethod
    def for_rig(cls, params, window_rev: float = WINDOW_REV, hop_rev: float = HOP_REV) -> LiveClassifier:
        """The classifier of a rig (``TwinParams``): its air gap, section phase and stator centre."""
        return cls(params.amb.air_gap_m, window_rev, hop_rev, params.numerics.poincare_phase_rad,
                   stator_m=complex(params.stator.offset_x_m, params.stator.offset_y_m))

    def _refuse(self, reason: str) -> None:
        self.refused[reason] = self.refused.get(reason, 0) + 1

    def add(self, t: float, x: float, y: float, vx: float, vy: float, phase: float) -> None:
        """One sample: time (s), displacement (m), velocity (m/s), unwrapped shaft phase (rad)."""
        if not all(map(math.isfinite, (t, x, y, vx, vy, phase))):
            self._refuse("non_finite")
            return
        if math.hypot(x, y) > MAX_RHO * self.air_gap_m:
            self._refuse("beyond_air_gaps")
            return
        if self.buf and t <= self.buf[-1][0]:
            return  # duplicates (resent samples) and out-of-order samples are ignored
        self.buf.append((t, x, y, vx, vy, phase))
        if self._next_phase is None:
            self._next_phase = phase + 2 * math.pi * self.window_rev
        span = 2 * math.pi * self.window_rev
        while self.buf and self.buf[-1][5] - self.buf[0][5] > span:
            self.buf.popleft()

    def due(self) -> bool:
        return bool(self.buf) and self._next_phase is not None and self.buf[-1][5] >= self._next_phase

    def classify(self) -> tuple[WindowResult | None, np.ndarray, np.ndarray]:
        """Classify the window now; returns (result or None, new section times, new points (m, complex))."""
        self._next_phase = self.buf[-1][5] + 2 * math.pi * self.hop_rev
        a = np.array(self.buf)
        try:
            s = make_series(a[:, 0], a[:, 1], a[:, 2], vx=a[:, 3], vy=a[:, 4], phase=a[:, 5],
                            air_gap_m=self.air_gap_m, stator_m=self.stator_m)
            slopes = poincare.node_slopes(s)
            section = poincare.stroboscopic(s, self.phase0, slopes)
            res = classify_window(s, self.phase0, section, slopes)
        except (SeriesError, ValueError, FloatingPointError):
            return None, np.empty(0), np.empty(0, complex)
        new = section.t > self._last_point_t
        if np.any(new):
            self._last_point_t = float(section.t[new][-1])
        self.last = res
        return res, section.t[new], section.z[new]


class ClassHistory:
    """Counts the live verdicts and keeps their changes, for the run summary; its class and
    confidence are the windows' vote, as ``rotor-monitor classify`` gives them (motion/window_vote.py)."""

    def __init__(self):
        self.counts: dict[str, int] = {}
        self.changes: deque[dict] = deque(maxlen=50)  # the newest changes (a long run must not grow)
        self.n_changes = 0
        self.last: WindowResult | None = None
        self.vote = WindowVote()

    def add(self, res: WindowResult) -> bool:
        """Record a window's verdict; True when the class (or period) changed."""
        key = class_name(res.cls, res.period)
        self.counts[key] = self.counts.get(key, 0) + 1
        self.vote.add(res.cls, res.period, res.confidence)
        changed = self.last is None or (self.last.cls, self.last.period) != (res.cls, res.period)
        if changed:
            self.n_changes += 1
            self.changes.append({"t_s": res.t_end, "class": res.cls, "period": res.period,
                                 "confidence": res.confidence})
        self.last = res
        return changed

    def summary(self) -> dict:
        last, v = self.last, self.vote.result()
        return {"class": v.name if v else None, "confidence": v.confidence if v else None,
                "agreeing_windows": v.agree if v else 0, "voting_windows": v.voting if v else 0,
                "skipped_transient_windows": v.skipped if v else 0,
                "last_class": class_name(last.cls, last.period) if last else None,
                "last_period": last.period if last else None,
                "last_confidence": last.confidence if last else None, "window_counts": self.counts,
                "changes": list(self.changes), "changes_total": self.n_changes}

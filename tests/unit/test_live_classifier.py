"""The monitor's live sliding-window classification equals the offline classifier."""

from __future__ import annotations

import numpy as np
from rotor_controller.offline.closed_loop import simulate_sampled
from rotor_monitor.live.live_classifier import LiveClassifier
from rotor_monitor.motion.classifier import classify_window
from rotor_monitor.motion.series import make_series
from rotor_sim.model.presets import preset


def feed(p, n=6000):
    tr = simulate_sampled(p, n_periods=n)
    lc = LiveClassifier(p.amb.air_gap_m)
    results = []
    for i in range(len(tr.t)):
        x, y, vx, vy = tr.state[i]
        lc.add(tr.t[i], x, y, vx, vy, tr.phase[i])
        if lc.due():
            res, pt, pz = lc.classify()
            results.append((i, res, pt, pz))
    return tr, results


def test_live_windows_match_offline_and_points_are_handed_out_once():
    p = preset("off")
    tr, results = feed(p)
    assert len(results) >= 8
    times = np.concatenate([pt for _, _, pt, _ in results])
    assert np.all(np.diff(times) > 0), "a Poincaré point was handed out twice or out of order"
    rev = 2 * np.pi / p.rotor.spin_speed_rad_s
    np.testing.assert_allclose(np.diff(times), rev, rtol=1e-6)  # one point per revolution
    i, res, _, _ = results[-1]
    lo = np.searchsorted(tr.phase, tr.phase[i] - 2 * np.pi * 128, side="right")  # the live buffer's span
    s = make_series(tr.t[lo:i + 1], tr.x[lo:i + 1], tr.y[lo:i + 1], vx=tr.state[lo:i + 1, 2],
                    vy=tr.state[lo:i + 1, 3], phase=tr.phase[lo:i + 1], air_gap_m=p.amb.air_gap_m)
    off = classify_window(s)
    assert (res.cls, res.period) == (off.cls, off.period)
    assert res.evidence.rub_fraction == off.evidence.rub_fraction > 0


def test_live_pd_preset_is_periodic_one_without_rub():
    _, results = feed(preset("pd"))
    assert all(r.cls == "periodic" and r.period == 1 for _, r, _, _ in results[1:])
    assert all(r.evidence.rub_fraction == 0 for _, r, _, _ in results)


def test_class_history_counts_every_window_and_keeps_only_the_newest_changes():
    """A run that flips class every window (the edge of chaos) for hours must not grow the
    monitor: the history keeps the newest 50 changes and counts them all."""
    from types import SimpleNamespace

    from rotor_monitor.live.live_classifier import ClassHistory

    h = ClassHistory()
    for i in range(1000):
        res = SimpleNamespace(t_end=float(i), cls="periodic" if i % 2 else "chaotic", period=1 if i % 2 else None,
                              confidence=0.9)
        assert h.add(res)  # every window is a change
    s = h.summary()
    assert s["changes_total"] == 1000 and len(s["changes"]) == 50 and s["changes"][-1]["t_s"] == 999.0
    assert s["window_counts"] == {"periodic-1": 500, "chaotic": 500}
    assert not h.add(SimpleNamespace(t_end=1000.0, cls="periodic", period=1, confidence=0.8))  # the same as the last


def test_non_physical_samples_never_enter_the_window():
    p = preset("pd")
    c0 = p.amb.air_gap_m
    lc = LiveClassifier(c0)
    lc.add(0.0, 0.1 * c0, 0.0, 0.0, 0.0, 0.0)
    lc.add(1e-3, 1e30, 0.0, 0.0, 0.0, 0.41)  # beyond 20 air gaps
    lc.add(1e-3, 0.0, 21 * c0, 0.0, 0.0, 0.41)
    lc.add(1e-3, 0.0, 0.0, float("nan"), 0.0, 0.41)
    assert len(lc.buf) == 1 and lc.refused == {"beyond_air_gaps": 2, "non_finite": 1}
    lc.add(1e-3, 0.1 * c0, 0.0, 0.0, 0.0, 0.41)
    assert len(lc.buf) == 2

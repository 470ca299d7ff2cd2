"""The monitor's live sliding-window classification equals the offline classifier."""

from __future__ import annotations

import numpy as np
from rotor_controller.closed_loop import simulate_sampled
from rotor_monitor.classifier import classify_window
from rotor_monitor.live_classifier import LiveClassifier
from rotor_monitor.series import make_series
from rotor_sim.presets import preset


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

"""The monitor's running summary (pure): peak r/c0, rub fraction, refused samples, and the
simulated time of a run that the simulator restarted in the middle."""

from __future__ import annotations

import math

import pytest
from rotor_monitor.live.loop_summary import LoopSummary

C0 = 5e-4


def test_peak_rub_fraction_and_non_finite_samples():
    s = LoopSummary(C0)
    for k in range(100):
        r = C0 * (1.2 if k % 10 == 0 else 0.5)  # one sample in ten beyond the air gap
        s.add(k * 1e-3, r * math.cos(k), r * math.sin(k))
    s.add(0.1, math.nan, 0.0)
    s.add(0.1, 0.0, math.inf)
    t = s.totals()
    assert t["samples"] == 100 and t["non_finite_samples"] == 2
    assert t["peak_rho"] == pytest.approx(1.2, rel=1e-12) and t["rub"] and t["rub_fraction"] == 0.1
    assert t["sim_time_s"] == pytest.approx(0.099) and t["simulator_runs"] == 1
    w = s.window(0.5)
    assert w["peak_rho"] == pytest.approx(1.2) and w["rub"] and w["sample_rate_hz"] == 200.0
    assert s.window(0.5)["sample_rate_hz"] == 0.0  # the window restarted


def test_simulated_time_adds_up_over_a_simulator_restart():
    """A restarted simulator starts again at t = 0 (the monitor's InputHealth sees time go back and
    calls ``new_run``): the totals keep the first run's 2 s."""
    s = LoopSummary(C0)
    for k in range(2001):  # 0 .. 2 s
        s.add(k * 1e-3, 1e-5, 0.0)
    s.new_run()
    assert s.totals()["sim_time_s"] == pytest.approx(2.0, abs=1e-9)  # before the new run's first sample
    for k in range(501):  # 0 .. 0.5 s after the restart
        s.add(k * 1e-3, 1e-5, 0.0)
    t = s.totals()
    assert t["simulator_runs"] == 2 and t["samples"] == 2502
    assert t["sim_time_s"] == pytest.approx(2.5, abs=1e-9)
    s.add(0.5, 1e-5, 0.0)  # the newest sample again (a lockstep resend): no new run was called
    assert s.totals()["simulator_runs"] == 2


def test_displacement_beyond_twenty_air_gaps_is_refused_and_counted():
    """1e30 m (a spoofed or corrupt message) never enters peak r/c0 or the rub fraction."""
    s = LoopSummary(C0)
    for k in range(10):
        s.add(k * 1e-3, 0.5 * C0, 0.0)
    assert not s.add(0.01, 1e30, 0.0) and not s.add(0.01, 0.0, -20.5 * C0) and not s.add(0.01, math.nan, 0.0)
    assert s.add(0.01, 19.9 * C0, 0.0)  # the simulator itself stops at 10 air gaps: 20 is never refused
    t = s.totals()
    assert t["samples"] == 11 and t["peak_rho"] == pytest.approx(19.9) and t["rub_fraction"] == pytest.approx(1 / 11)
    assert t["refused_samples"] == {"beyond_air_gaps": 2, "non_finite": 1} and t["non_finite_samples"] == 1
    assert t["sim_time_s"] == pytest.approx(0.01)

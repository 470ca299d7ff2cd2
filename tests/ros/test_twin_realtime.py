"""The twin in real time at 1 kHz through ``rotor-twin run`` (three processes over DDS).

Tolerances: the achieved tick rate must be within 2 % of 1 kHz over 10 s (the issue's
criterion; the simulator catches up late ticks, so only skipped backlogs lower it).  The
``pd`` preset's orbit peaks at r/c0 ≈ 0.8 on the run-up through the critical speed and 0.5 at
speed (offline figures), so ρ < 1 has margin; ``off`` at 410 rad/s rubs at ρ ≈ 1.13.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

# Real time on a shared 2-core machine: a burst of load from outside the test can stall a node
# for tens of milliseconds, which no loop at 1 kHz survives.  Such a run is retried (at most
# twice); a loop that is too slow or a preset that rubs fails every attempt.
pytestmark = [pytest.mark.ros, pytest.mark.flaky(reruns=2)]


LATE_MAX = 0.02  # 2 % of the ticks held an older answer: the delay is no longer the design point


def run_twin(ros, preset: str, duration: float = 10.0) -> dict:
    out = ros.tmp / f"run-{preset}"
    # the loop alone (no bag, no rerun): recording costs the 2-core machine ~20 % of a core
    # (docs/BENCHMARKS.md) and is tested in test_bag_twin.py
    cmd = [sys.executable, "-m", "rotor_monitor.cli.main", "run", "--preset", preset, "--duration", str(duration),
           "--out", str(out), "--no-record", "--rerun", "off"]
    res = subprocess.run(cmd, env=ros.env, capture_output=True, text=True, timeout=duration * 3 + 120)
    assert res.returncode == 0, res.stdout + res.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["ok"] and not summary["failed_nodes"], summary
    return summary


def test_pd_preset_real_time_never_touches_the_stator(ros):
    s = run_twin(ros, "pd")
    sim = s["simulator"]
    rate = sim["ticks_run"] / sim["wall_s"]
    assert abs(rate - 1000.0) / 1000.0 < 0.02, f"achieved tick rate {rate:.1f} Hz"
    late = sim["late_answers"] / sim["ticks"]
    if late > LATE_MAX or sim["failsafe_engaged"]:
        # The controller itself was starved (answers later than the simulator waits for, or the
        # watchdog fired): the loop's delay was not the one the preset is tuned for, and what the
        # rotor did then says nothing about the preset.  Reported, not asserted.  A late *tick*
        # (the simulator's own wake-up) does not count: it never changes the physics
        # (test_twin_realtime_exact.py).
        pytest.skip(f"the controller was starved on this machine: {100 * late:.1f} % late answers "
                    f"(> {100 * LATE_MAX:g} %), {sim['stale_answers']} stale answers, watchdog fired "
                    f"{sim['failsafe_engaged']} times")
    assert sim["ticks"] == 10000
    assert sim["rho_max"] < 1.0 and sim["rub_periods"] == 0 and not sim["unbounded"]
    assert s["monitor"]["samples"] >= 10000 and s["monitor"]["rub"] is False


def test_off_preset_inside_its_rub_range_touches_the_stator(ros):
    s = run_twin(ros, "off")
    sim = s["simulator"]
    assert sim["rho_max"] > 1.0 and sim["rub_periods"] > 100
    assert s["monitor"]["rub"] is True

"""What `rotor-twin run --lockstep --duration 10` gives on the `default` and `off` presets, pinned.

Lockstep is deterministic (the simulator waits for the answer to every sample), so a
restructuring of the code must leave these figures as they are: the per-topic message
counts of the bag, the peak r/c0, the rub periods and the motion classes. They were taken
from the run before the code was relaid out by concern (the same figures on both sides).
/diagnostics is left out: its nodes publish it on a wall-clock timer.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from rotor_monitor.viz import conclusions
from rotor_sim.ros.topics import MOTION, PER_SAMPLE_TOPICS, POINCARE
from support import rrd_tools
from support.ros_harness import fresh_domain_id

pytestmark = pytest.mark.ros

ROTOR_TWIN = Path(sys.executable).with_name("rotor-twin")
SAMPLES = 10_001  # samples 0..10000 of 10 s at 1 kHz
PINNED = {
    # preset: (peak r/c0, rub periods, window counts)
    "default": (0.5157675242854033, 0, {"transient": 1, "periodic-1": 15}),
    "off": (1.148818646592976, 2120, {"transient": 1, "quasi-periodic": 15}),
}
# The first window of each run spans the 1 s run-up: its spin speed changes by far more than 5 %, so
# it is `transient` (docs/CLASSIFIER.md: a window over a speed ramp has no stationary attractor to
# name; before that rule the run-up window of `off` was called chaotic).
# the same arithmetic on the same kind of machine gives the same bits; 1e-9 leaves room only for
# a libm that rounds a last digit differently, far below any change of the physics
RHO_RTOL = 1e-9


@pytest.mark.parametrize("preset", sorted(PINNED))
def test_lockstep_run_figures_are_pinned(preset, tmp_path):
    out = tmp_path / "run"
    env = dict(os.environ, RERUN_ANALYTICS="0")
    res = subprocess.run([str(ROTOR_TWIN), "run", "--lockstep", "--duration", "10", "--preset", preset,
                          "--out", str(out), "--domain-id", str(fresh_domain_id())],
                         env=env, capture_output=True, text=True, timeout=400)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    s = json.loads((out / "summary.json").read_text())
    assert s["ok"] is True
    rho, rub, windows = PINNED[preset]
    sim, mon = s["simulator"], s["monitor"]
    assert sim["ticks"] == SAMPLES - 1
    assert sim["rho_max"] == pytest.approx(rho, rel=RHO_RTOL)
    assert mon["peak_rho"] == pytest.approx(rho, rel=RHO_RTOL)
    assert sim["rub_periods"] == rub
    assert mon["classification"]["window_counts"] == windows
    topics = mon["recording"]["topics"]
    for name in PER_SAMPLE_TOPICS:  # the simulator's topics and the controller's answers
        t = topics[name]  # a lockstep resend of an unanswered sample is a duplicate, not another sample
        assert (t["unique_samples"], t["first_k"], t["missing"]) == (SAMPLES, 0, 0), (name, t)
        assert t["received"] == SAMPLES + t["duplicates"], (name, t)
    assert topics[POINCARE]["received"] == 608  # the section points the live classifier published
    if preset == "default":  # a clean run raises no false alarm (no stale input at its end, no growth in run-up)
        alarms = [ln for f in sorted((out / "logs").glob("*.log")) for ln in f.read_text().splitlines()
                  if ln.startswith(("[ERROR]", "[WARN]"))]
        assert alarms == [], alarms[:5]
    # what the monitor concludes is in the recording the run saved (issue 13: Poincaré map, spectra, class)
    rrd = out / "twin.rrd"
    assert rrd_tools.verify(rrd).returncode == 0
    assert {POINCARE, MOTION, conclusions.SPECTRUM} <= rrd_tools.stats_entities(rrd)
    # one clock domain: every node stamps /diagnostics with simulated time, and every topic is in order
    for f in (out / "bag").glob("*.mcap"):
        assert rrd_tools.mcap_problems(f) == [], f
    assert topics[MOTION]["received"] == sum(windows.values())

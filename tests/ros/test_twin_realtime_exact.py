"""Real time applies the same delay line as lockstep: while every answer comes in time, a
real-time run over DDS *is* the offline sampled-data reference, sample for sample.

The simulator's tick k applies the answer to sample k − d (``controller.delay_periods``) and
waits a bounded time for it (``rotor_sim.engine.realtime_ticks``).  It lists the ticks that had to
hold an older answer (``late_ticks`` in its stats file); every sample before the first of them
must equal :func:`rotor_controller.offline.closed_loop.simulate_sampled` to 1e-12 relative (the same
floating-point operations; see test_twin_lockstep.py).  Timing jitter may change *when* a tick
runs, never *what* it computes: a simulator that let a late wake-up or a catch-up burst into
the physics fails here.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped, Vector3Stamped
from rotor_controller.offline.closed_loop import simulate_sampled
from rotor_sim.model.presets import preset
from rotor_sim.ros.messages import ns_from_stamp
from rotor_sim.ros.topics import DISPLACEMENT, VELOCITY
from support.ros_harness import CONTROLLER, SIM

pytestmark = [pytest.mark.ros, pytest.mark.flaky(reruns=2)]  # real time: see test_twin_realtime.py
N = 3000
MATCHED_MIN = 200  # samples that must have run with their own answer before the first late one (0.2 s)


def test_real_time_run_equals_the_sampled_reference_until_an_answer_is_late(ros):
    p = preset("default")
    T_ns = int(round(1e9 / p.controller.rate_hz))
    stats = ros.tmp / "sim_stats.json"
    params = ros.nodes.params(p, {
        "rotor_sim": {"lockstep": False, "duration_s": N * p.control_period_s, "wait_subscribers": 2,
                      "stats_file": str(stats)}})
    # the simulator starts once two nodes (the controller and this recorder) take both state topics
    rec = ros.recorder({DISPLACEMENT: PointStamped, VELOCITY: Vector3Stamped})
    ros.nodes.start(CONTROLLER, params)
    ros.nodes.start(SIM, params)
    assert ros.nodes.wait(SIM, timeout=60) == 0, ros.nodes.log(SIM)
    st = json.loads(stats.read_text())
    assert st["ticks"] == N, st  # (a dropped backlog re-anchors the wall clock only: it is no exception)
    first_late = min(st["late_ticks"], default=N)
    assert first_late >= MATCHED_MIN, f"an answer was late at tick {first_late} ({st['late_answers']} late)"
    assert rec.wait_for(lambda r: len(r.get(DISPLACEMENT)) >= first_late + 1, 60)

    disp = {}
    for m in rec.get(DISPLACEMENT):
        disp.setdefault(ns_from_stamp(m.header.stamp), (m.point.x, m.point.y))
    got = np.array([disp[k * T_ns] for k in range(first_late + 1)])  # sample k+1 comes from tick k
    ref = simulate_sampled(p, n_periods=N).state[: first_late + 1, :2]
    err = np.abs(got - ref).max() / np.abs(ref).max()
    assert err <= 1e-12, f"relative deviation {err:.3g} over the first {first_late + 1} samples"
    assert ref[:, 0].std() > 1e-3 * p.amb.air_gap_m  # not vacuous: the rotor moved

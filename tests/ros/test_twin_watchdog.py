"""Kill the controller: the simulator's watchdog fires within 10 control periods and says so
on /diagnostics; restart it: the loop resumes and the rotor settles back on its orbit."""

from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PointStamped
from rotor_controller.offline.closed_loop import simulate_sampled
from rotor_sim.model.presets import preset
from rotor_sim.ros.messages import ns_from_stamp
from rotor_sim.ros.topics import COIL_CURRENTS, DIAGNOSTICS, DISPLACEMENT
from sensor_msgs.msg import JointState
from support.ros_harness import CONTROLLER, SIM

pytestmark = [pytest.mark.ros, pytest.mark.flaky(reruns=2)]  # real time: see test_twin_realtime.py
SPEED = 150.0  # rad/s: below the criticals, so coils_off (the fail-safe) keeps the rotor off the stator


def sim_errors(rec, after_ns=0):
    """Watchdog ERRORs of the simulator stamped after ``after_ns`` (sim time)."""
    return [(ns_from_stamp(a.header.stamp), s) for a in rec.get(DIAGNOSTICS) for s in a.status
            if s.hardware_id == "rotor_sim" and s.level == DiagnosticStatus.ERROR and "watchdog" in s.message
            and ns_from_stamp(a.header.stamp) > after_ns]


def peak_rho(rec, t0_ns, t1_ns, c0):
    r = [np.hypot(m.point.x, m.point.y) / c0 for m in rec.get(DISPLACEMENT)
         if t0_ns <= ns_from_stamp(m.header.stamp) < t1_ns]
    return max(r) if r else np.nan


def test_watchdog_fires_and_loop_recovers(ros):
    p = preset("pd").replace(rotor={"spin_speed_rad_s": SPEED})
    T_ns = int(round(1e9 / p.controller.rate_hz))
    params = ros.nodes.params(p, {"rotor_sim": {"failsafe": "coils_off"}})
    rec = ros.recorder({DIAGNOSTICS: DiagnosticArray, COIL_CURRENTS: JointState,
                        DISPLACEMENT: PointStamped})
    ros.nodes.start(CONTROLLER, params)
    ros.nodes.start(SIM, params)
    assert rec.wait_for(lambda r: len(r.get(COIL_CURRENTS)) > 2000, 30), ros.nodes.log(SIM)
    c0 = p.amb.air_gap_m
    t_kill = ns_from_stamp(rec.get(DISPLACEMENT)[-1].header.stamp)
    before = peak_rho(rec, t_kill - 500 * T_ns, t_kill, c0)

    ros.nodes.kill(CONTROLLER)
    assert rec.wait_for(lambda r: sim_errors(r, t_kill), 10), f"no watchdog ERROR on {DIAGNOSTICS}"
    assert rec.drained(COIL_CURRENTS)  # the controller is dead: what is queued is all there is
    last_answer = max(ns_from_stamp(m.header.stamp) for m in rec.get(COIL_CURRENTS))
    fired_at, status = sim_errors(rec, t_kill)[0]
    assert 0 < (fired_at - last_answer) / T_ns <= 10, f"fired {(fired_at - last_answer) / T_ns} periods late"
    assert "coils_off" in status.message
    assert ros.nodes.running(SIM)

    n_before = len(rec.get(COIL_CURRENTS))
    ros.nodes.start(CONTROLLER, params, name="controller2")
    assert rec.wait_for(lambda r: len(r.get(COIL_CURRENTS)) > n_before + 3000, 40), "loop did not resume"
    # settled back: the orbit of the last 0.5 s is the controlled one again, within a deadline.
    # Reference: the offline sampled loop's steady peak.  Real-time latency jitter perturbs the
    # orbit (10-25 % seen on this 2-core machine under load), so the bound is 50 %.
    ref = simulate_sampled(p, n_periods=4000).rho[2000:].max()
    assert abs(before - ref) < 0.5 * ref, (ref, before)

    def settled(r):
        t_now = ns_from_stamp(r.get(DISPLACEMENT)[-1].header.stamp)
        return abs(peak_rho(r, t_now - 500 * T_ns, t_now, c0) - ref) < 0.5 * ref

    assert rec.wait_for(settled, 20, poll=0.5), "the orbit did not settle back after the restart"
    assert "failsafe released" in ros.nodes.log(SIM)

"""Lockstep over DDS reproduces the offline sampled-data reference bit for bit.

The simulator and the controller run as separate processes on an isolated domain; the
test records /rotor/displacement and /rotor/velocity and compares 2,000 control periods with
:func:`rotor_controller.offline.closed_loop.simulate_sampled` (same library, same delay).  Both
evaluate identical floating-point operations, so the tolerance 1e-12 relative (of the orbit
size) is a bound on what DDS transport could change; float64 fields carry it exactly.
"""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped, Vector3Stamped
from rotor_controller.offline.closed_loop import simulate_sampled
from rotor_sim.model.presets import preset
from rotor_sim.ros.messages import ns_from_stamp
from rotor_sim.ros.topics import DISPLACEMENT, VELOCITY
from support.ros_harness import CONTROLLER, SIM

pytestmark = pytest.mark.ros
N = 2000


def by_stamp(msgs, fields):
    out = {}
    for m in msgs:
        out.setdefault(ns_from_stamp(m.header.stamp), tuple(fields(m)))
    return out


#: a start off the centre, moving (the `initial_state` option: start on a chosen orbit)
STATE0 = [2e-4, -1e-4, 0.05, 0.02]


#: the optional plant terms of MODEL.md §5 on: a motor's pull (the preset) and a stator offset
EXTENSIONS = {"stator": {"offset_x_m": 5e-5, "offset_y_m": -2e-5}}


@pytest.mark.parametrize("name,delay,state0,extra", [
    ("default", 1, None, {}), ("off", 0, None, {}), ("default", 2, STATE0, {}), ("off_chaos_ump", 1, None, EXTENSIONS)])
def test_lockstep_matches_offline_reference(ros, name, delay, state0, extra):
    p = preset(name).replace(controller={"delay_periods": delay}, **extra)
    T_ns = int(round(1e9 / p.controller.rate_hz))
    sim = {"lockstep": True, "duration_s": N * p.control_period_s, "wait_subscribers": 2}
    if state0 is not None:
        sim["initial_state"] = state0
    params = ros.nodes.params(p, {"rotor_sim": sim})
    rec = ros.recorder({DISPLACEMENT: PointStamped, VELOCITY: Vector3Stamped})
    ros.nodes.start(CONTROLLER, params)
    ros.nodes.start(SIM, params)
    assert ros.nodes.wait(SIM, timeout=120) == 0, ros.nodes.log(SIM)
    assert rec.wait_for(lambda r: len(by_stamp(r.get(VELOCITY), lambda m: ())) >= N + 1, 60)

    disp = by_stamp(rec.get(DISPLACEMENT), lambda m: (m.point.x, m.point.y))
    vel = by_stamp(rec.get(VELOCITY), lambda m: (m.vector.x, m.vector.y))
    assert sorted(disp) == [k * T_ns for k in range(N + 1)], "every sample 0..N exactly once per stamp"
    got = np.array([disp[k * T_ns] + vel[k * T_ns] for k in range(N + 1)])

    ref = simulate_sampled(p, state0=state0, n_periods=N).state
    if state0 is not None:
        assert np.array_equal(got[0], state0)  # sample 0 is the given state
    scale = np.abs(ref).max(axis=0)
    err = np.abs(got - ref).max(axis=0) / scale
    assert np.all(err <= 1e-12), f"relative deviation per component {err}"
    # and the comparison is not vacuous: the orbit is large and the loop did something
    assert ref[:, 0].std() > 1e-3 * p.amb.air_gap_m

"""A rig with a passive absorber over DDS (MODEL.md §5.3, issue 18): `rotor-twin run --lockstep` on the
`off_chaos_tmd` preset publishes the absorber's displacement relative to the disc on its own topic, the
bag holds it once per sample with the values of the offline sampled-data reference (the same 8-state
kernel, so bit for bit up to DDS's float64 transport: 1e-12 of the orbit), and the Rerun recording draws
it, one row per sample."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from rotor_controller.offline.closed_loop import simulate_sampled
from rotor_monitor.record.bag_reader import bag_params
from rotor_sim.ros.messages import ns_from_stamp
from rotor_sim.ros.topics import ABSORBER, DISPLACEMENT
from support import rrd_tools
from support.bag_fixtures import read_with_rosbags
from support.ros_harness import fresh_domain_id

pytestmark = pytest.mark.ros

ROTOR_TWIN = os.path.join(os.path.dirname(sys.executable), "rotor-twin")
N = 1000  # 1 s at 1 kHz: samples 0..N


def by_stamp(msgs, field) -> dict[int, tuple]:
    out: dict[int, tuple] = {}
    for _, m in msgs:  # a lockstep resend repeats a sample with the same values
        out.setdefault(ns_from_stamp(m.header.stamp), field(m))
    return out


def test_the_absorber_topic_is_the_reference_s_relative_displacement(tmp_path):
    out = tmp_path / "run"
    res = subprocess.run([ROTOR_TWIN, "run", "--lockstep", "--duration", str(N / 1000), "--run-up", "0",
                          "--preset", "off_chaos_tmd", "--out", str(out), "--domain-id", str(fresh_domain_id())],
                         env=dict(os.environ, RERUN_ANALYTICS="0"), capture_output=True, text=True, timeout=400)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    assert json.loads((out / "summary.json").read_text())["ok"] is True
    p = bag_params(out / "bag")
    assert p.absorber.kind == "tmd"
    msgs, types, _ = read_with_rosbags(out / "bag")
    assert types[ABSORBER] == "geometry_msgs/msg/Vector3Stamped"
    T = round(1e9 / p.controller.rate_hz)
    rel = by_stamp(msgs[ABSORBER], lambda m: (m.vector.x, m.vector.y, m.vector.z, m.header.frame_id))
    disp = by_stamp(msgs[DISPLACEMENT], lambda m: (m.point.x, m.point.y))
    assert sorted(rel) == [k * T for k in range(N + 1)], "one absorber message per sample 0..N"
    ref = simulate_sampled(p, n_periods=N)
    want = ref.absorber[:, :2] - ref.state[:, :2]
    got = np.array([rel[k * T][:2] for k in range(N + 1)])
    scale = np.abs(want).max()
    assert scale > 1e-3 * p.amb.air_gap_m  # the absorber moves on the disc: the comparison is not vacuous
    assert np.abs(got - want).max() <= 1e-12 * scale
    assert all(r[2] == 0.0 and r[3] == "amb_stator" for r in rel.values())
    xy = np.array([disp[k * T] for k in range(N + 1)])
    assert np.abs(xy - ref.state[:, :2]).max() <= 1e-12 * np.abs(ref.state[:, :2]).max()
    # the Rerun recording draws it: one (x, y) row per sample
    rrd = out / "twin.rrd"
    assert rrd_tools.verify(rrd).returncode == 0
    drawn = [n for (entity, _), n in rrd_tools.rows(rrd).items() if entity == "/absorber"]
    assert drawn and max(drawn) >= N + 1, drawn

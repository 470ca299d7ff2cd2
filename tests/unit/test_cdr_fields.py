"""The CDR field readers agree with rclpy's decoding, whatever the string and array lengths."""

from __future__ import annotations

import random

from geometry_msgs.msg import PointStamped, WrenchStamped
from rclpy.serialization import serialize_message
from rotor_monitor.record import cdr_fields
from rotor_sim.ros.messages import currents_msg, stamp_from_ns
from sensor_msgs.msg import JointState


def test_fields_match_rclpy_decoding():
    rnd = random.Random(5)
    for i in range(300):
        st = stamp_from_ns(rnd.randrange(0, 10**12))
        frame = "f" * rnd.randrange(0, 12)
        p = PointStamped()
        p.header.stamp, p.header.frame_id = st, frame
        p.point.x, p.point.y, p.point.z = (rnd.uniform(-1, 1) for _ in range(3))
        raw = serialize_message(p)
        assert cdr_fields.point(raw) == (p.point.x, p.point.y, p.point.z)
        assert cdr_fields.stamp_ns(raw) == st.sec * 10**9 + st.nanosec
        w = WrenchStamped()
        w.header = p.header
        w.wrench.force.x, w.wrench.force.y = rnd.uniform(-1e3, 1e3), rnd.uniform(-1e3, 1e3)
        assert cdr_fields.wrench_force(serialize_message(w)) == (w.wrench.force.x, w.wrench.force.y, 0.0)
        js = JointState(name=["n" * rnd.randrange(0, 9) for _ in range(rnd.randrange(0, 5))],
                        position=[rnd.random() for _ in range(rnd.randrange(0, 4))],
                        velocity=[rnd.random() for _ in range(rnd.randrange(0, 4))],
                        effort=[rnd.random() for _ in range(rnd.randrange(0, 5))])
        js.header = p.header
        assert cdr_fields.joint_effort(serialize_message(js)) == tuple(js.effort), i
    cur = currents_msg(stamp_from_ns(7), [1.25, 1.5, 1.0, 0.75])
    assert cdr_fields.joint_effort(serialize_message(cur)) == (1.25, 1.5, 1.0, 0.75)

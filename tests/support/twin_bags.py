"""Bags of the twin's own topics written through the product's recorder: the CDR bytes DDS
delivers (rclpy serialization), one sample of every topic as the nodes publish it."""

from __future__ import annotations

from pathlib import Path

from rclpy.serialization import deserialize_message, serialize_message
from rotor_monitor.record.topic_recorder import TWIN_TOPICS, TopicRecorder, twin_bag_writer
from rotor_sim.model.params import TwinParams, to_ros_yaml
from rotor_sim.ros.messages import absorber_msg, currents_msg, diagnostic, injection_msg, stamp_from_ns, state_msgs
from rotor_sim.ros.topics import ABSORBER, COIL_CURRENTS, DIAGNOSTICS, INJECTION

T = 1_000_000  # 1 kHz
T0 = 1_700_000_000_000_000_000  # a wall-clock receive time


def cdr(msg) -> bytes:
    """The CDR bytes of ``msg`` as DDS delivers them.  ``serialize_message`` returns a buffer of the
    rmw's *estimated* size (JointState: 8 bytes too many); DDS and rosbag2 carry the exact length,
    which a strict reader (rosbags) insists on: the shortest 4-aligned prefix that decodes to ``msg``."""
    raw = serialize_message(msg)
    n = len(raw)
    while n - 4 >= 4:
        try:
            if deserialize_message(raw[:n - 4], type(msg)) != msg:
                break
        except Exception:  # too short: the decoder ran out of bytes
            break
        n -= 4
    return raw[:n]


def sample_msgs(k: int) -> dict:
    """One sample k of every twin topic, as the nodes publish it (/amb/injection: a commissioning run's,
    /rotor/absorber: a rig's with an absorber)."""
    st = stamp_from_ns(k * T)
    return {**state_msgs(st, 1e-4 * k, -2e-4 * k, 0.5 * k, 0.25, 0.41 * k, 410.0, float(k % 3), 0.0),
            ABSORBER: absorber_msg(st, 1e-5 * (k % 7), -2e-6 * k),
            COIL_CURRENTS: currents_msg(st, [1.25, 1.5, 1.0, 0.75]),
            INJECTION: injection_msg(st, [0.01 * (k % 5), 0.0], [0.25 + 0.01 * (k % 5), 0.125]),
            DIAGNOSTICS: diagnostic(st, "rotor_sim: simulator", "rotor_sim", "OK", "running", {"k": k})}


def write_bag(path: Path, n: int = 300, **kw) -> TopicRecorder:
    p = TwinParams()
    rec = TopicRecorder(twin_bag_writer(path, p, to_ros_yaml(p), source="test", **kw), T)
    for topic, typ in TWIN_TOPICS.items():
        rec.add_topic(topic, typ)
    for k in range(n):
        for topic, msg in sample_msgs(k).items():
            if topic != DIAGNOSTICS or k % 100 == 0:
                rec.on_message(topic, cdr(msg), T0 + k * 2 * T + 1000)
    rec.close()
    return rec

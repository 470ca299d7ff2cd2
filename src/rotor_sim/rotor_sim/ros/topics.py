"""The one table of the twin's topics: name, message type, QoS, who publishes and who reads.

The nodes, the recorder, replay, docs/TOPICS.md (checked by tests/docs/test_topic_docs.py) and
the tests all take topic names from here; no other file spells one.  This module imports no
rclpy: :func:`msg_class` and :func:`qos_profile` import it when called.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass


@dataclass(frozen=True)
class Topic:
    """One topic of the twin."""

    name: str
    type: str  # "pkg/msg/Name"
    publishers: tuple[str, ...]
    subscribers: tuple[str, ...]
    per_sample: bool  # one message per control period, stamped with the sample time k·T
    depth_option: str = "qos_depth"  # the node option that sets its history depth (reliable, volatile)

    def __str__(self) -> str:
        return self.name


CLOCK = "/clock"
DISPLACEMENT = "/rotor/displacement"
VELOCITY = "/rotor/velocity"
SHAFT = "/rotor/shaft"
CONTACT = "/rotor/contact"
ABSORBER = "/rotor/absorber"  # a passive absorber on the disc (MODEL.md §5.3): only when there is one
COIL_CURRENTS = "/amb/coil_currents"
INJECTION = "/amb/injection"  # commissioning: the test current and the control current after it
COIL_CURRENTS_RAW = "/amb/coil_currents_raw"  # the fault relay's input (tests only)
DIAGNOSTICS = "/diagnostics"
MOTION = "/monitor/motion"
POINCARE = "/monitor/poincare"

_SIM, _CTRL, _MON = "rotor_sim", "rotor_controller", "rotor_monitor"
#: ``rotor-twin replay``'s node: the twin's own samples from a bag, which the monitor accepts on every
#: topic it watches (it may be the only publisher of a run the monitor records)
REPLAY_NODE = "rotor_twin_replay"

#: Every topic of the twin, in the order the simulator publishes a sample, then the answer.  The
#: subscribers include the monitor where it only records the topic (its default record_topics).
TOPICS: dict[str, Topic] = {t.name: t for t in (
    Topic(CLOCK, "rosgraph_msgs/msg/Clock", (_SIM,), (_MON,), True),
    Topic(DISPLACEMENT, "geometry_msgs/msg/PointStamped", (_SIM,), (_CTRL, _MON), True),
    Topic(VELOCITY, "geometry_msgs/msg/Vector3Stamped", (_SIM,), (_CTRL, _MON), True),
    Topic(SHAFT, "sensor_msgs/msg/JointState", (_SIM,), (_MON,), True),
    Topic(CONTACT, "geometry_msgs/msg/WrenchStamped", (_SIM,), (_MON,), True),
    # stamped k·T each sample, but only when the rig has an absorber (absorber.kind not none)
    Topic(ABSORBER, "geometry_msgs/msg/Vector3Stamped", (_SIM,), (_MON,), False),
    Topic(COIL_CURRENTS, "sensor_msgs/msg/JointState", (_CTRL,), (_SIM, _MON), True, "output_qos_depth"),
    # stamped k·T for the period it was held over, but only while the simulator injects (not every run)
    Topic(INJECTION, "sensor_msgs/msg/JointState", (_SIM,), (_MON,), False),
    Topic(DIAGNOSTICS, "diagnostic_msgs/msg/DiagnosticArray", (_SIM, _CTRL, _MON), (_MON,), False),
    Topic(MOTION, "diagnostic_msgs/msg/DiagnosticArray", (_MON,), (_MON,), False),
    Topic(POINCARE, "geometry_msgs/msg/PointStamped", (_MON,), (_MON,), False),
)}
#: The topics of the closed loop (simulator and controller), as the recorder records them.
TWIN_TOPICS: dict[str, str] = {n: t.type for n, t in TOPICS.items() if _MON not in t.publishers or
                               len(t.publishers) > 1}
#: What the monitor itself publishes (live classification).
MONITOR_TOPICS: dict[str, str] = {n: t.type for n, t in TOPICS.items() if t.publishers == (_MON,)}
#: Topics published once per control period, stamped k·T.
PER_SAMPLE_TOPICS = frozenset(n for n, t in TOPICS.items() if t.per_sample)


def period_ns(rate_hz: float) -> int:
    """The control period in whole nanoseconds (sample k of every per-sample topic is stamped k × period)."""
    return int(round(1e9 / rate_hz))


def msg_class(type_name: str):
    """The rclpy message class of ``pkg/msg/Name`` (imports the message package)."""
    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


#: what a reader keeps of the messages not taken yet (the ``input_history`` option of the nodes)
INPUT_HISTORIES = ("keep_last", "keep_all")


def qos_profile(depth: int, history: str = "keep_last"):
    """The QoS of every twin topic: reliable, volatile, keep-last ``depth``.

    A reader may keep all (``history="keep_all"``): then a message it has not taken yet is never
    dropped from its queue for a newer one; the queue is bounded by DDS's resource limits and a
    writer's messages beyond them wait in that writer's own keep-last history.  A flood from one
    publisher then costs only that publisher's messages, never the simulator's."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    if history not in INPUT_HISTORIES:
        raise ValueError(f"history: expected one of {', '.join(INPUT_HISTORIES)}, got {history!r}")
    return QoSProfile(depth=int(depth), reliability=ReliabilityPolicy.RELIABLE,
                      history=HistoryPolicy.KEEP_ALL if history == "keep_all" else HistoryPolicy.KEEP_LAST)

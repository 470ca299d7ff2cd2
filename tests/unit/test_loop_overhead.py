"""What issue 16 changed on the loop's path, checked without DDS: the simulator's messages serialized in
place deserialize to freshly built ones, and ``rotor-twin run --rt`` puts the loop on a core
of its own (the monitor on the others) and falls back, with its reason, when it may not."""

from __future__ import annotations

import os

import pytest
from rclpy.serialization import deserialize_message
from rosbags.typesys import Stores, get_typestore
from rotor_monitor.launch.rt_policy import LOOP_NODES, RtPlan, apply, rt_plans
from rotor_sim.ros.messages import SampleCdr, stamp_from_ns, state_msgs
from rotor_sim.ros.topics import TOPICS

NODES = ("rotor_sim", "rotor_controller", "rotor_monitor")


@pytest.mark.parametrize("k", [0, 1, 999, 1000, 123_456_789])
def test_patched_messages_are_the_fresh_ones_byte_for_byte(k):
    sm = SampleCdr()
    sm.fill(7_000_000, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0, 9.0)  # an earlier sample: nothing of it may stay
    values = (1.5e-5, -2.25e-5, 0.125, -0.5, 3.75 + k, 410.0, 12.0, -3.0)
    got = sm.fill(k * 1_000_000, *values)
    fresh = state_msgs(stamp_from_ns(k * 1_000_000), *values)
    assert list(got) == list(fresh)
    store = get_typestore(Stores.ROS2_JAZZY)  # an independent, strict reader: it refuses a wrong size
    for topic, msg in fresh.items():  # the same fields (CDR's padding bytes are not defined, so not compared)
        assert deserialize_message(got[topic], type(msg)) == msg, topic
        typename = TOPICS[topic].type
        other = store.deserialize_cdr(got[topic], typename)  # raises on a size that is not the message's
        assert len(store.serialize_cdr(other, typename)) == len(got[topic]), topic


def test_the_loop_gets_a_core_of_its_own():
    plans = rt_plans(NODES, {0, 1, 2, 3})
    for n in LOOP_NODES:
        assert plans[n].cpus == {3} and plans[n].fifo_priority is not None
    assert plans["rotor_monitor"] == RtPlan(frozenset({0, 1, 2}), None)
    assert plans["rotor_sim"].fifo_priority > plans["rotor_controller"].fifo_priority
    one = rt_plans(NODES, {0})
    assert all(p.cpus == {0} for p in one.values())  # one core: shared, nothing else to do


def test_what_cannot_be_applied_is_said():
    cpus = os.sched_getaffinity(0)
    done = apply(os.getpid(), RtPlan(frozenset(cpus), None))
    assert done == [f"cores {','.join(map(str, sorted(cpus)))}"]
    done = apply(2**22 + 12345, RtPlan(frozenset(cpus), 50))  # no such process
    assert done[0].startswith("cores not pinned (") and done[1].startswith("SCHED_FIFO refused (")

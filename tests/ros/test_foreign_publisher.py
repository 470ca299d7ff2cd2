"""A second publisher on /amb/coil_currents (a node of this test, publishing well-formed currents, named
``intruder`` or, as a second controller would be, ``rotor_controller``): the simulator and the monitor
report it as an ERROR naming its node and GID (a second ``rotor_controller`` as a duplicate); with the simulator's
``input_policy: strict`` every answer is refused while it is there (lockstep stalls; in real time
the watchdog applies the fail-safe, released once it has gone), with ``permissive`` the run goes
on; no node exits (docs/DEPLOYMENT.md, "What the twin detects, and what needs SROS2")."""

from __future__ import annotations

import json
import time

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rotor_sim.model.presets import preset
from rotor_sim.ros.messages import currents_msg, ns_from_stamp, stamp_from_ns
from rotor_sim.ros.publisher_watch import gid_hex
from rotor_sim.ros.topics import COIL_CURRENTS, DIAGNOSTICS, qos_profile
from sensor_msgs.msg import JointState
from support.ros_harness import CONTROLLER, MONITOR, SIM

pytestmark = [pytest.mark.ros, pytest.mark.timeout(120)]
INTRUDER = "intruder"


def statuses(rec, name: str):
    return [(ns_from_stamp(a.header.stamp), s) for a in rec.get(DIAGNOSTICS) for s in a.status if s.name == name]


def values(status) -> dict:
    return {kv.key: kv.value for kv in status.values}


def sim_ns(rec) -> int:
    """The simulated time (ns) of the simulator's newest status (stamped k·T)."""
    st = statuses(rec, "rotor_sim: simulator")
    return st[-1][0] if st else -1


def refused_foreign(rec) -> int:
    st = statuses(rec, "rotor_sim: simulator")
    return int(json.loads(values(st[-1][1])["refused"]).get("foreign_publisher", 0)) if st else 0


def foreign_errors(rec, hw: str, gid: str, name: str = INTRUDER):
    return [s for _, s in statuses(rec, f"{hw}: publishers")
            if s.level == DiagnosticStatus.ERROR and name in s.message and gid in s.message]


@pytest.mark.parametrize("policy, lockstep, name", [
    ("strict", True, INTRUDER), ("permissive", True, INTRUDER),
    pytest.param("strict", False, INTRUDER, marks=pytest.mark.flaky(reruns=2)),  # real time: see test_twin_realtime.py
    ("strict", True, CONTROLLER),  # your controller started twice: the second one is a duplicate
])
def test_a_foreign_publisher_of_the_answers_is_reported_and_refused_by_policy(ros, policy, lockstep, name):
    p = preset("pd").replace(rotor={"spin_speed_rad_s": 150.0})  # below the criticals: coils_off holds it
    T_ns = round(1e9 / p.controller.rate_hz)
    params = ros.nodes.params(p, {SIM: {"lockstep": lockstep, "input_policy": policy, "failsafe": "coils_off",
                                        "wait_subscribers": 2},
                                  MONITOR: {"rerun": "off", "classify": False}})
    rec = ros.recorder({DIAGNOSTICS: DiagnosticArray})
    for node in (CONTROLLER, MONITOR, SIM):
        ros.nodes.start(node, params)
    assert rec.wait_for(lambda r: sim_ns(r) > 0, 30), ros.nodes.logs(SIM)
    assert not [s for _, s in statuses(rec, "rotor_sim: publishers") if s.level == DiagnosticStatus.ERROR]

    def log() -> str:
        return ros.nodes.log(SIM)

    # counted from here: on a loaded machine the watchdog may have fired once already at the start
    fired0, released0 = log().count("applying failsafe"), log().count("failsafe released")

    ours = {gid_hex(i.endpoint_gid) for i in rec.node.get_publishers_info_by_topic(COIL_CURRENTS)}
    intruder = rclpy.create_node(name, context=rec.context)  # the recorder's participant, a node of its own
    pub = intruder.create_publisher(JointState, COIL_CURRENTS, qos_profile(10))
    try:
        def theirs(r):
            return [gid_hex(i.endpoint_gid) for i in r.node.get_publishers_info_by_topic(COIL_CURRENTS)
                    if i.node_name == name and gid_hex(i.endpoint_gid) not in ours]

        assert rec.wait_for(theirs, 10)
        (gid,) = theirs(rec)
        msg = currents_msg(stamp_from_ns(0), [1.0, 1.0, 1.0, 1.0])  # well-formed, within every bound

        def publish_until(pred, timeout=10.0) -> bool:
            """Publish the forged answer every 50 ms until ``pred(rec)`` holds (False at the deadline)."""
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                pub.publish(msg)
                if pred(rec):
                    return True
                time.sleep(0.05)
            return pred(rec)

        assert publish_until(lambda r: foreign_errors(r, "rotor_sim", gid, name) and
                             foreign_errors(r, "rotor_monitor", gid, name)), ros.nodes.logs(SIM, MONITOR)
        st = foreign_errors(rec, "rotor_sim", gid, name)[-1]
        assert values(st)["input_policy"] == policy and int(values(st)["foreign_count"]) == 1
        assert ("second publisher of an expected name" in st.message) == (name == CONTROLLER), st.message
        if policy == "strict":
            assert publish_until(lambda r: refused_foreign(r) > 0), ros.nodes.log(SIM)
        if lockstep:
            k0 = sim_ns(rec)
            n = len(statuses(rec, "rotor_sim: simulator"))
            assert publish_until(lambda r: len(statuses(r, "rotor_sim: simulator")) >= n + 2)  # 2 s on
            advanced = (sim_ns(rec) - k0) // T_ns
            if policy == "strict":
                assert advanced <= 2, f"lockstep went on {advanced} periods with a foreign publisher present"
            else:
                assert advanced > 100 and refused_foreign(rec) == 0, advanced
        else:
            assert publish_until(lambda r: log().count("applying failsafe") > fired0), log()
            released0 = log().count("failsafe released")
            # the expected controller still answers, but not alone: the fail-safe is held
            assert not publish_until(lambda r: log().count("failsafe released") > released0, 1.0), log()
    finally:
        intruder.destroy_publisher(pub)
        intruder.destroy_node()

    # gone: reported, and the loop goes on (strict: the expected controller's answers are applied again)
    assert rec.wait_for(lambda r: any(s.level == DiagnosticStatus.OK for _, s in statuses(r, "rotor_sim: publishers")),
                        10), ros.nodes.log(SIM)
    k1 = sim_ns(rec)
    assert rec.wait_for(lambda r: sim_ns(r) > k1 + 100 * T_ns, 15), ros.nodes.log(SIM)
    if not lockstep:
        assert rec.wait_for(lambda r: log().count("failsafe released") > released0, 10), log()
    assert name in ros.nodes.log(SIM) and gid in ros.nodes.log(SIM)
    assert all(n.returncode is None for n in ros.nodes), "a node exited:" + ros.nodes.logs()

"""The publisher watch (rotor_sim/ros/publisher_watch.py): a second publisher on a watched topic is
reported once when it appears and once when it leaves, with its node and GID; the expected ones,
and a node not yet described for a moment at start-up, are not.  The recorder lists what it is
told and counts the messages received meanwhile; the run summary lists them and is not ok when
the simulator refused answers for one."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import yaml
from rotor_monitor.cli import run as cli_run
from rotor_monitor.cli import run_summary
from rotor_monitor.record.topic_recorder import TopicRecorder
from rotor_sim.ros.publisher_watch import UNKNOWN_NODE, PublisherWatch, gid_hex, names
from rotor_sim.ros.topics import COIL_CURRENTS, DISPLACEMENT, TOPICS

CTRL = ("rotor_controller", "/", "01.0f.aa")
RELAY = ("fault_relay", "/", "01.0f.bb")
ROGUE = ("rogue", "/attack", "01.0f.cc")


def flowing(w, topic: str, t0: float, t1: float) -> None:
    """Messages of ``topic`` every 0.1 s from ``t0`` to ``t1`` (as the node tells its watch)."""
    for k in range(round((t1 - t0) / 0.1) + 1):
        w.heard(topic, t0 + 0.1 * k)


def watch(*extra):
    return PublisherWatch({COIL_CURRENTS: (*TOPICS[COIL_CURRENTS].publishers, *extra),
                           DISPLACEMENT: TOPICS[DISPLACEMENT].publishers})


def test_expected_publishers_are_not_reported():
    w = watch("fault_relay")
    assert w.poll(COIL_CURRENTS, [CTRL], 0.0) == []
    assert not w.foreign_present() and w.expected_present(COIL_CURRENTS) and w.trusted(COIL_CURRENTS)
    assert w.poll(COIL_CURRENTS, [RELAY], 1.0) == [] and w.trusted(COIL_CURRENTS)  # the controller remapped
    assert w.summary() == []


def test_a_second_publisher_of_an_expected_name_is_a_duplicate():
    """One writer a topic: your controller started twice, or the relay beside a controller not remapped. The
    expected publisher seen first is the writer; the other is reported (and strict refuses the topic)."""
    w = watch("fault_relay")
    twin = ("rotor_controller", "/", "01.0f.a2")
    assert w.poll(COIL_CURRENTS, [CTRL], 0.0) == []
    flowing(w, COIL_CURRENTS, -0.5, 0.9)  # the first one is answering
    (c,) = w.poll(COIL_CURRENTS, [twin, CTRL], 1.0)  # listed first, seen later: the duplicate
    assert (c.kind, c.publisher.gid, c.publisher.duplicate) == ("appeared", "01.0f.a2", True)
    assert "second publisher of an expected name" in c.describe() and "/rotor_controller" in c.describe()
    assert w.foreign_present(COIL_CURRENTS) and not w.trusted(COIL_CURRENTS) and w.expected_present(COIL_CURRENTS)
    assert w.poll(COIL_CURRENTS, [twin, CTRL], 1.5) == []  # reported once
    (c,) = w.poll(COIL_CURRENTS, [twin], 2.0)  # the first one left: the other is the writer now
    assert (c.kind, c.publisher.gid) == ("left", "01.0f.a2") and w.trusted(COIL_CURRENTS)
    flowing(w, COIL_CURRENTS, 1.0, 2.9)
    (c,) = w.poll(COIL_CURRENTS, [twin, RELAY], 3.0)
    assert (c.kind, c.publisher.node, c.publisher.duplicate) == ("appeared", "fault_relay", True)
    assert [d["duplicate"] for d in w.summary()] == [True, True]
    # two expected writers found by the first poll: one of them is reported, the same one at every poll
    w = watch()
    (c,) = w.poll(COIL_CURRENTS, [twin, CTRL], 0.0)
    assert w.poll(COIL_CURRENTS, [CTRL, twin], 0.5) == [] and c.publisher.duplicate


def test_a_writer_that_comes_to_a_quiet_topic_is_a_restart_and_the_killed_one_lingers_unreported():
    """A killed writer stays on the graph until its DDS lease ends (≈ 20 s): a new one that comes after
    QUIET_S without a message is the writer, the old one presumed dead; still listed LINGER_S later, it is a
    duplicate after all.  A new one that comes while messages still arrive is a duplicate at once."""
    from rotor_sim.ros.publisher_watch import LINGER_S, QUIET_S

    assert QUIET_S == 1.0  # the times below are chosen about it

    w = watch()
    new = ("rotor_controller", "/", "01.0f.a3")
    assert w.poll(COIL_CURRENTS, [CTRL], 0.0) == []
    flowing(w, COIL_CURRENTS, -0.5, 1.0)  # its last answer at 1.0; then killed
    assert w.poll(COIL_CURRENTS, [CTRL, new], 1.0 + QUIET_S) == [] and w.trusted(COIL_CURRENTS)
    assert w.poll(COIL_CURRENTS, [CTRL, new], 1.0 + QUIET_S + LINGER_S / 2) == []
    (c,) = w.poll(COIL_CURRENTS, [CTRL, new], 1.0 + QUIET_S + LINGER_S)  # still there: it was alive
    assert (c.kind, c.publisher.gid, c.publisher.duplicate) == ("appeared", CTRL[2], True)
    # the lease ran out in time: it goes without a report, the new one is the writer
    w = watch()
    assert w.poll(COIL_CURRENTS, [CTRL], 0.0) == []
    flowing(w, COIL_CURRENTS, -0.5, 1.0)
    assert w.poll(COIL_CURRENTS, [CTRL, new], 2.5) == []
    flowing(w, COIL_CURRENTS, 2.6, 20.9)  # the new one answers
    assert w.poll(COIL_CURRENTS, [new], 21.0) == []
    flowing(w, COIL_CURRENTS, 21.0, 21.9)
    (c,) = w.poll(COIL_CURRENTS, [new, CTRL], 22.0)  # the old name back while the new one answers: a duplicate
    assert c.publisher.gid == CTRL[2] and c.publisher.duplicate and w.summary()[0]["gid"] == CTRL[2]
    # a newcomer while the answers come: a duplicate at once
    w = watch()
    assert w.poll(COIL_CURRENTS, [CTRL], 0.0) == []
    flowing(w, COIL_CURRENTS, -0.5, 1.5)
    (c,) = w.poll(COIL_CURRENTS, [CTRL, new], 1.6)
    assert c.publisher.gid == new[2] and c.publisher.duplicate


def test_a_topic_the_node_does_not_read_is_judged_by_the_ones_it_hears():
    """The monitor watches the answers without reading them when it neither records nor draws: a second
    controller that comes while the samples flow is a duplicate; one that comes while they have stopped (a
    lockstep loop whose controller died) is a restart."""
    w = PublisherWatch({COIL_CURRENTS: ("rotor_controller",), DISPLACEMENT: ("rotor_sim",)})
    twin = ("rotor_controller", "/", "01.0f.a4")
    assert w.poll(COIL_CURRENTS, [CTRL], 0.0) == []
    flowing(w, DISPLACEMENT, -0.5, 0.9)  # the samples flow; the answers are never heard
    (c,) = w.poll(COIL_CURRENTS, [CTRL, twin], 1.0)
    assert (c.publisher.gid, c.publisher.duplicate) == (twin[2], True)
    w = PublisherWatch({COIL_CURRENTS: ("rotor_controller",), DISPLACEMENT: ("rotor_sim",)})
    assert w.poll(COIL_CURRENTS, [CTRL], 0.0) == []
    flowing(w, DISPLACEMENT, -0.5, 0.5)  # then the loop stops: the controller was killed
    assert w.poll(COIL_CURRENTS, [CTRL, twin], 2.0) == [] and w.trusted(COIL_CURRENTS)


def test_a_foreign_publisher_is_reported_when_it_appears_and_when_it_leaves():
    w = watch()
    assert w.poll(COIL_CURRENTS, [CTRL], 0.0) == []
    (c,) = w.poll(COIL_CURRENTS, [CTRL, ROGUE], 1.0)
    assert c.kind == "appeared" and c.publisher.full_name == "/attack/rogue" and c.publisher.gid == "01.0f.cc"
    assert "/attack/rogue" in c.describe() and "01.0f.cc" in c.describe() and COIL_CURRENTS in c.describe()
    assert w.foreign_present(COIL_CURRENTS) and not w.foreign_present(DISPLACEMENT) and w.foreign_present()
    assert not w.trusted(COIL_CURRENTS)
    assert w.poll(COIL_CURRENTS, [CTRL, ROGUE], 1.5) == []  # still there: reported once
    (c,) = w.poll(COIL_CURRENTS, [CTRL], 2.0)
    assert c.kind == "left" and not w.foreign_present() and w.trusted(COIL_CURRENTS)
    (s,) = w.summary()
    assert s == {"topic": COIL_CURRENTS, "node": "/attack/rogue", "gid": "01.0f.cc", "first_seen": 1.0,
                 "last_seen": 2.0, "present": False, "duplicate": False}


def test_the_relay_is_foreign_unless_accepted_and_a_namespaced_name_matches_the_full_name():
    w = watch()
    (c,) = w.poll(COIL_CURRENTS, [RELAY], 0.0)
    assert c.kind == "appeared" and not w.expected_present(COIL_CURRENTS)
    w = watch("/attack/rogue")
    assert w.poll(COIL_CURRENTS, [ROGUE], 0.0) == []
    assert w.poll(COIL_CURRENTS, [("rogue", "/", "01.0f.dd")], 0.0)[0].kind == "appeared"  # another namespace


def test_the_monitor_accepts_the_plants_and_controllers_its_options_name_and_a_replay():
    """A plant of your own (expected_simulators) on the simulator's topics, a controller of your own on
    the answers, rotor-twin replay on both; the plant is still foreign on the answers."""
    from rotor_monitor.monitor_options import OPTIONS, expected_publishers

    opt = {**{o.name: o.default for o in OPTIONS}, "expected_simulators": "my_plant", "expected_controllers": "mine"}
    w = PublisherWatch(expected_publishers(opt))
    plant, mine = ("my_plant", "/", "01.0f.dd"), ("mine", "/", "01.0f.ee")
    replay = ("rotor_twin_replay", "/", "01.0f.ff")
    assert w.poll(DISPLACEMENT, [plant], 0.0) == [] and w.trusted(DISPLACEMENT)
    assert w.poll(COIL_CURRENTS, [mine], 0.0) == [] and w.trusted(COIL_CURRENTS)
    [c] = w.poll(COIL_CURRENTS, [mine, plant], 1.0)
    assert (c.kind, c.publisher.node, c.publisher.duplicate) == ("appeared", "my_plant", False)
    assert w.poll(DISPLACEMENT, [], 2.0) == [] and w.poll(DISPLACEMENT, [replay], 3.0) == []
    assert w.trusted(DISPLACEMENT)
    flowing(w, DISPLACEMENT, 2.9, 3.9)  # the replay's samples
    [c] = w.poll(DISPLACEMENT, [replay, plant], 4.0)  # a plant beside a replay: the later one is reported
    assert (c.publisher.node, c.publisher.duplicate) == ("my_plant", True)
    default = PublisherWatch(expected_publishers({o.name: o.default for o in OPTIONS}))
    assert [c.publisher.node for c in default.poll(DISPLACEMENT, [plant], 0.0)] == ["my_plant"]


def test_the_controller_accepts_the_plant_its_options_name():
    """expected_simulators on the controller: a plant of your own on displacement and velocity is expected,
    by default it is foreign (reported; refused under strict)."""
    from rotor_controller.controller_node import OPTIONS, expected_samplers
    from rotor_sim.ros.topics import VELOCITY

    default = {o.name: o.default for o in OPTIONS}
    plant = ("my_plant", "/", "01.0f.dd")
    w = PublisherWatch(expected_samplers({**default, "expected_simulators": "rotor_sim, my_plant"}))
    for topic in (DISPLACEMENT, VELOCITY):
        assert w.poll(topic, [plant], 0.0) == [] and w.trusted(topic)
    [c] = PublisherWatch(expected_samplers(default)).poll(DISPLACEMENT, [plant], 0.0)
    assert (c.kind, c.publisher.node) == ("appeared", "my_plant")


def test_a_controller_on_another_topic_is_foreign_there():
    w = watch()
    (c,) = w.poll(DISPLACEMENT, [("rotor_sim", "/", "1"), ("rotor_controller", "/", "2")], 0.0)
    assert c.publisher.node == "rotor_controller" and c.publisher.topic == DISPLACEMENT


def test_a_node_not_yet_described_is_pending_then_foreign():
    w = PublisherWatch({COIL_CURRENTS: ("rotor_controller", "fault_relay")}, unknown_grace_s=2.0)
    unknown = (UNKNOWN_NODE, "_NODE_NAMESPACE_UNKNOWN_", "01.0f.ee")
    assert w.poll(COIL_CURRENTS, [unknown], 0.0) == []
    assert w.pending(COIL_CURRENTS) and not w.foreign_present() and not w.trusted(COIL_CURRENTS)
    assert w.poll(COIL_CURRENTS, [unknown], 1.0) == []
    (c,) = w.poll(COIL_CURRENTS, [unknown], 2.5)  # never described: a writer outside any ROS node
    assert c.kind == "appeared" and c.publisher.node == UNKNOWN_NODE
    # described at last, as an expected node: it was never foreign
    (c,) = w.poll(COIL_CURRENTS, [("rotor_controller", "/", "01.0f.ee")], 3.0)
    assert c.kind == "left" and w.trusted(COIL_CURRENTS)
    # described at last as the second writer of an expected name: still reported, as a duplicate now
    flowing(w, COIL_CURRENTS, 2.9, 3.9)
    assert w.poll(COIL_CURRENTS, [("rotor_controller", "/", "01.0f.ee"), unknown[:2] + ("01.0f.ef",)], 4.0) == []
    flowing(w, COIL_CURRENTS, 4.0, 6.4)
    (c,) = w.poll(COIL_CURRENTS, [("rotor_controller", "/", "01.0f.ee"), unknown[:2] + ("01.0f.ef",)], 6.5)
    assert (c.kind, c.publisher.node, c.publisher.duplicate) == ("appeared", UNKNOWN_NODE, False)
    flowing(w, COIL_CURRENTS, 6.5, 6.9)
    assert w.poll(COIL_CURRENTS, [("rotor_controller", "/", "01.0f.ee"), ("fault_relay", "/", "01.0f.ef")], 7.0) == []
    assert w.present()[0].duplicate and w.present()[0].node == "fault_relay"


def test_a_node_described_within_the_grace_is_judged_by_its_name():
    w = PublisherWatch({COIL_CURRENTS: ("rotor_controller",)})
    assert w.poll(COIL_CURRENTS, [(UNKNOWN_NODE, "", "x")], 0.0) == []
    assert w.poll(COIL_CURRENTS, [("rotor_controller", "/", "x")], 0.5) == [] and w.trusted(COIL_CURRENTS)
    assert w.poll(COIL_CURRENTS, [(UNKNOWN_NODE, "", "y")], 1.0) == []
    (c,) = w.poll(COIL_CURRENTS, [("intruder", "/", "y")], 1.5)
    assert c.kind == "appeared" and c.publisher.node == "intruder"


def test_helpers():
    assert gid_hex([1, 15, 255, 0]) == "01.0f.ff.00"
    assert names(" rotor_controller, fault_relay ,") == ("rotor_controller", "fault_relay")
    with pytest.raises(ValueError):
        PublisherWatch({})


def test_the_recorder_lists_foreign_publishers_and_counts_the_messages_meanwhile():
    rec = TopicRecorder(None, 1_000_000)
    rec.add_topic(COIL_CURRENTS, TOPICS[COIL_CURRENTS].type)
    msg = bytes([0, 1, 0, 0]) + (0).to_bytes(4, "little") + (0).to_bytes(4, "little")
    rec.on_message(COIL_CURRENTS, msg, 1)
    rogue = {"topic": COIL_CURRENTS, "node": "/attack/rogue", "gid": "01.0f.cc", "first_seen": 1.0}
    rec.foreign(COIL_CURRENTS, rogue, True)
    rec.on_message(COIL_CURRENTS, msg, 2)
    rec.on_message(COIL_CURRENTS, msg, 3)
    rec.foreign(COIL_CURRENTS, {**rogue, "present": False}, False)
    rec.on_message(COIL_CURRENTS, msg, 4)
    s = rec.summary()
    e = s["topics"][COIL_CURRENTS]
    assert e["received"] == 4 and e["received_while_foreign"] == 2
    assert [p["gid"] for p in e["foreign_publishers"]] == ["01.0f.cc"]
    assert s["foreign_publishers_total"] == 1 and s["received_while_foreign"] == {COIL_CURRENTS: 2}
    assert "foreign publishers: 1" in rec.drop_report()


def test_the_bag_carries_the_publishers_per_channel_and_the_foreign_ones_in_its_summary(tmp_path):
    from rotor_monitor.record.bag_recovery import scan_mcap
    from rotor_monitor.record.topic_recorder import PUBLISHERS_KEY, twin_bag_writer
    from rotor_sim.model.params import TwinParams, to_ros_yaml

    p = TwinParams()
    rec = TopicRecorder(twin_bag_writer(tmp_path / "bag", p, to_ros_yaml(p), source="test"), 1_000_000)
    offered = [{"node": "/rotor_controller", "gid": "01.0f.aa", "foreign": False},
               {"node": "/attack/rogue", "gid": "01.0f.cc", "foreign": True}]
    rec.add_topic(COIL_CURRENTS, TOPICS[COIL_CURRENTS].type, None, offered)
    rec.foreign(COIL_CURRENTS, {"topic": COIL_CURRENTS, "node": "/attack/rogue", "gid": "01.0f.cc"}, True)
    rec.close()
    rep = scan_mcap(tmp_path / "bag" / "bag_0.mcap")
    (ch,) = rep.channels.values()
    assert json.loads(ch.metadata[PUBLISHERS_KEY]) == offered
    assert "offered_qos_profiles" in ch.metadata  # rosbag2's keys are still there
    (m,) = [m for m in rep.metadata if m.name == "rosbag2"]  # and the recording summary, in the custom data
    summary = json.loads(yaml.safe_load(m.metadata["serialized_metadata"])["custom_data"]["rotor_twin.recording"])
    assert summary["foreign_publishers_total"] == 1


def _nodes(tmp_path):
    from rotor_monitor.launch.supervisor import NodeProcess

    nodes = {}
    for name in ("rotor_controller", "rotor_monitor", "rotor_sim"):
        proc = subprocess.Popen([sys.executable, "-c", "pass"])
        proc.wait()
        nodes[name] = NodeProcess(name, [], tmp_path / f"{name}.log", proc)
    return nodes


@pytest.mark.parametrize(("refused", "policy"), [(0, "permissive"), (7, "permissive"), (0, "strict")])
def test_the_run_summary_lists_foreign_publishers_and_is_not_ok_when_answers_were_refused(tmp_path, refused, policy):
    f = {"topic": COIL_CURRENTS, "node": "/rogue", "gid": "01.0f.cc", "first_seen": 5.0, "last_seen": 6.0,
         "present": False}
    (tmp_path / "sim_stats.json").write_text(json.dumps({"ticks": 10, "refused": {"foreign_publisher": refused},
                                                         "foreign_publishers": [f], "input_policy": policy}))
    (tmp_path / "monitor_summary.json").write_text(json.dumps({"foreign_publishers": [{**f, "first_seen": 4.5}]}))
    s = run_summary.collect(tmp_path, _nodes(tmp_path), 1.0, [], True, 1.0, record=False)
    assert s["foreign_publishers"] == [{"topic": COIL_CURRENTS, "node": "/rogue", "gid": "01.0f.cc",
                                        "first_seen": 4.5, "duplicate": False,
                                        "seen_by": ["rotor_sim", "rotor_monitor"]}]
    expected = [f"the simulator refused {refused} answers for a foreign publisher"] if refused else []
    if policy == "strict":  # under strict a foreign publisher on the twin's topics is never ok
        expected = [f"foreign publisher(s) on the twin's topics (input_policy strict): /rogue (GID 01.0f.cc) on "
                    f"{COIL_CURRENTS}"]
    assert s["ok"] is (not expected) and s["not_ok_because"] == expected


def test_rotor_twin_run_passes_strict_by_default(tmp_path):
    import argparse

    p = argparse.ArgumentParser()
    cli_run.add_args(p)
    assert p.parse_args([]).input_policy == "strict"
    assert cli_run.node_options(tmp_path, 1.0, True, 1.0, 0.0)["rotor_sim"]["input_policy"] == "strict"
    assert cli_run.node_options(tmp_path, 1.0, True, 1.0, 0.0)["rotor_controller"]["input_policy"] == "strict"
    assert cli_run.node_options(tmp_path, 1.0, True, 1.0, 0.0, input_policy="permissive")["rotor_sim"][
        "input_policy"] == "permissive"

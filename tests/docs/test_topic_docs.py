"""The topic table (rotor_sim/ros/topics.py), docs/TOPICS.md and the nodes agree.

* docs/TOPICS.md lists every topic of the table and no other, each with the table's message
  type and publisher(s);
* the nodes create exactly the table's topics: every ``create_publisher`` /
  ``create_subscription`` call in a node file names its topic by a constant of the table (not a
  literal) and its message class as imported from the type's package; each node publishes the
  topics the table says it publishes, and subscribes to those it says it reads (the monitor
  subscribes to some only through its recorder, whose default topics are the table's).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
from rotor_sim.ros import topics

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "TOPICS.md"
SRC = ROOT / "src"
NODE_FILES = {  # table name of the node -> its file
    "rotor_sim": SRC / "rotor_sim" / "rotor_sim" / "sim_node.py",
    "rotor_controller": SRC / "rotor_controller" / "rotor_controller" / "controller_node.py",
    "rotor_monitor": SRC / "rotor_monitor" / "rotor_monitor" / "monitor_node.py",
}
RELAY = SRC / "rotor_controller" / "rotor_controller" / "fault_relay.py"
CONSTANTS = {name: getattr(topics, name) for name in dir(topics)
             if name.isupper() and isinstance(getattr(topics, name), str) and getattr(topics, name).startswith("/")}


def calls_in(path: Path) -> dict[str, dict[str, set[str]]]:
    """``{"create_publisher"|"create_subscription": {topic: {"pkg/msg/Type", ...}}}`` of a node file."""
    tree = ast.parse(path.read_text())
    imported = {}  # local name -> what it is: a topic constant or a message type
    for n in ast.walk(tree):
        if isinstance(n, ast.ImportFrom) and n.module:
            for a in n.names:
                if n.module == "rotor_sim.ros.topics" and a.name in CONSTANTS:
                    imported[a.asname or a.name] = ("topic", CONSTANTS[a.name])
                elif n.module.endswith(".msg"):
                    imported[a.asname or a.name] = ("type", f"{n.module.split('.')[0]}/msg/{a.name}")
    found: dict[str, dict[str, set[str]]] = {"create_publisher": {}, "create_subscription": {}}
    for call in ast.walk(tree):
        if not (isinstance(call, ast.Call) and isinstance(call.func, ast.Attribute)
                and call.func.attr in found):
            continue
        where = f"{path.name}:{call.lineno}"
        typ, topic = call.args[0], call.args[1]
        assert isinstance(topic, ast.Name) and imported.get(topic.id, ("",))[0] == "topic", \
            f"{where}: the topic is not a constant of rotor_sim.ros.topics"
        assert isinstance(typ, ast.Name) and imported.get(typ.id, ("",))[0] == "type", \
            f"{where}: the message type is not a class imported from a msg package"
        found[call.func.attr].setdefault(imported[topic.id][1], set()).add(imported[typ.id][1])
    return found


def doc_rows() -> dict[str, tuple[str, set[str]]]:
    """``{topic: (type, {publisher, ...})}`` from the table of docs/TOPICS.md."""
    rows = re.findall(r"^\| `(/[^`]+)` \| `([^`]+)` \| ([^|]+?) \|", DOC.read_text(), flags=re.M)
    out = {}
    for topic, typ, flow in rows:
        assert "→" in flow, f"TOPICS.md, {topic}: the publisher cell says no 'publisher → subscribers'"
        assert topic not in out, f"TOPICS.md lists {topic} twice"
        out[topic] = (typ, {p.strip() for p in flow.split("→")[0].split(",")})
    return out


def test_the_doc_names_every_topic_of_the_table_with_its_type_and_publishers():
    doc = doc_rows()
    assert set(doc) == set(topics.TOPICS), (f"in the table only: {set(topics.TOPICS) - set(doc)}; "
                                           f"in the doc only: {set(doc) - set(topics.TOPICS)}")
    for name, t in topics.TOPICS.items():
        typ, pubs = doc[name]
        assert typ == t.type, f"{name}: TOPICS.md says {typ}, the table {t.type}"
        assert pubs == set(t.publishers), f"{name}: TOPICS.md says published by {pubs}, the table {t.publishers}"


def test_the_doc_says_where_the_table_is():
    first = DOC.read_text().split("\n\n")[1]
    assert "rotor_sim/ros/topics.py" in first


@pytest.mark.parametrize("node", sorted(NODE_FILES))
def test_each_node_creates_exactly_the_topics_the_table_gives_it(node):
    found = calls_in(NODE_FILES[node])
    pubs, subs = found["create_publisher"], found["create_subscription"]
    for kind, made in found.items():
        for name, types in made.items():
            assert name in topics.TOPICS, f"{node} {kind} {name}: not a topic of the table"
            want = topics.TOPICS[name].type
            assert types == {want}, f"{node} {kind} {name}: {types}, table {want}"
    assert set(pubs) == {n for n, t in topics.TOPICS.items() if node in t.publishers}, f"{node} publishes {set(pubs)}"
    table_subs = {n for n, t in topics.TOPICS.items() if node in t.subscribers}
    if node == "rotor_monitor":
        from rotor_monitor.record.topic_recorder import RECORDED_TOPICS

        assert set(subs) <= table_subs, f"{node} subscribes to {set(subs) - table_subs} (not in the table)"
        assert table_subs - set(subs) <= set(RECORDED_TOPICS), f"{node}: {table_subs - set(subs)} not recorded"
        assert set(RECORDED_TOPICS) == set(topics.TOPICS)  # it records every topic by default
    else:
        assert set(subs) == table_subs, f"{node} subscribes to {set(subs)}, the table says {table_subs}"


def test_the_fault_relay_stands_in_for_the_controller_on_its_answers():
    found = calls_in(RELAY)
    assert set(found["create_publisher"]) == {topics.COIL_CURRENTS, topics.DIAGNOSTICS}
    assert found["create_subscription"] == {topics.COIL_CURRENTS_RAW: {topics.TOPICS[topics.COIL_CURRENTS].type}}
    for name, types in found["create_publisher"].items():
        assert types == {topics.TOPICS[name].type}


def test_the_table_s_derived_sets():
    assert set(topics.TWIN_TOPICS) | set(topics.MONITOR_TOPICS) == set(topics.TOPICS)
    assert set(topics.MONITOR_TOPICS) == {topics.MOTION, topics.POINCARE}
    assert topics.PER_SAMPLE_TOPICS == {topics.CLOCK, topics.DISPLACEMENT, topics.VELOCITY, topics.SHAFT,
                                        topics.CONTACT, topics.COIL_CURRENTS}
    for t in topics.TOPICS.values():
        assert t.publishers and set(t.publishers) | set(t.subscribers) <= set(NODE_FILES), t

"""docs/TOPICS.md lists exactly the topics the nodes create, each with its message type."""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "TOPICS.md"
NODE_FILES = [ROOT / "src" / pkg / pkg / f"{exe}.py" for pkg, exe in
              (("rotor_sim", "sim_node"), ("rotor_controller", "controller_node"), ("rotor_monitor", "monitor_node"))]


def _topics_in_code() -> dict[str, set[str]]:
    """``{topic: {"pkg/msg/Type", ...}}`` from every create_publisher / create_subscription call."""
    found: dict[str, set[str]] = {}
    for path in NODE_FILES:
        tree = ast.parse(path.read_text())
        types = {a.asname or a.name: f"{n.module.split('.')[0]}/msg/{a.name}" for n in ast.walk(tree)
                 if isinstance(n, ast.ImportFrom) and n.module and n.module.endswith(".msg") for a in n.names}
        for call in ast.walk(tree):
            if (isinstance(call, ast.Call) and isinstance(call.func, ast.Attribute)
                    and call.func.attr in ("create_publisher", "create_subscription")):
                typ, topic = call.args[0], call.args[1]
                assert isinstance(topic, ast.Constant), f"{path.name}:{call.lineno}: topic is not a literal"
                found.setdefault(topic.value, set()).add(types[typ.id])
    return found


def _topics_in_doc() -> dict[str, str]:
    rows = re.findall(r"^\| `(/[^`]+)` \| `([^`]+)` \|", DOC.read_text(), flags=re.M)
    return dict(rows)


def test_topics_md_names_every_topic_with_its_type():
    code, doc = _topics_in_code(), _topics_in_doc()
    assert set(doc) == set(code), f"in the code only: {set(code) - set(doc)}; in the doc only: {set(doc) - set(code)}"
    for topic, types in code.items():
        assert types == {doc[topic]}, f"{topic}: code {types}, doc {doc[topic]}"

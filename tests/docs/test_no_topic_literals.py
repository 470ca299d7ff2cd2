"""No file spells a twin topic name in code: they come from rotor_sim/ros/topics.py.

An AST scan of every .py file under src/, tests/, bench/ and ros_ws/launch/: a str constant
(docstrings excluded) or a literal part of an f-string that contains a topic name of
:data:`~rotor_sim.ros.topics.TOPICS` (or ``/amb/coil_currents_raw``) fails, except in the table
itself.  Comments and docstrings may name topics.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

from rotor_sim.ros import topics

ROOT = Path(__file__).resolve().parents[2]
SCANNED = ("src", "tests", "bench", "ros_ws/launch")
TABLE = ROOT / "src" / "rotor_sim" / "rotor_sim" / "ros" / "topics.py"
SKIP_DIRS = {".venv", "build", "install", "log", "__pycache__", ".git"}
NAMES = sorted({*topics.TOPICS, topics.COIL_CURRENTS_RAW}, key=len, reverse=True)
# a name as a whole: not inside a longer path ("/rotor/displacement_x", "twin/rotor/shaft")
PATTERN = re.compile(r"(?<![\w/])(" + "|".join(map(re.escape, NAMES)) + r")(?![\w/])")


def _files() -> list[Path]:
    out = []
    for top in SCANNED:
        for path in sorted((ROOT / top).rglob("*.py")):
            if not SKIP_DIRS & set(path.relative_to(ROOT).parts) and path.resolve() != TABLE.resolve():
                out.append(path)
    return out


def _docstrings(tree: ast.AST) -> set[int]:
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) \
                    and isinstance(first.value.value, str):
                ids.add(id(first.value))
    return ids


def topic_literals(path: Path, root: Path = ROOT) -> list[str]:
    """``"file:line: '/topic'"`` for every str constant or f-string part in ``path`` that spells a topic."""
    tree = ast.parse(path.read_text(), filename=str(path))
    skip = _docstrings(tree)
    hits = []
    for node in ast.walk(tree):  # the literal parts of an f-string are Constant nodes too
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip:
            for name in PATTERN.findall(node.value):
                hits.append(f"{path.relative_to(root)}:{node.lineno}: {name!r}")
    return hits


def test_the_scan_finds_a_literal(tmp_path):
    d, v, raw, shaft = topics.DISPLACEMENT, topics.VELOCITY, topics.COIL_CURRENTS_RAW, topics.SHAFT
    f = tmp_path / "probe.py"
    f.write_text(f'"""Docstring: {v} is fine here."""\n'
                 f'A = "{d}"\nB = f"{{A}}: {raw} lost"\n'
                 f'C = "{d[1:]}"  # a rerun entity path\nD = "{shaft}_extra"\n')
    hits = topic_literals(f, tmp_path)
    assert [h.split(": ", 1)[1] for h in hits] == [repr(d), repr(raw)]


def test_no_file_spells_a_topic_name():
    files = _files()
    assert len(files) > 50, "the scan found too few files"
    hits = [h for path in files for h in topic_literals(path)]
    by_file: dict[str, int] = {}
    for h in hits:
        by_file[h.split(":", 1)[0]] = by_file.get(h.split(":", 1)[0], 0) + 1
    assert not hits, (f"twin topic names spelled outside rotor_sim/ros/topics.py (use its constants) in "
                      f"{len(by_file)} files: {by_file}\n" + "\n".join(hits))

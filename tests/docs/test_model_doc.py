"""docs/MODEL.md, the model in the project's own words, stays in step with the code.

(a) every parameter of the parameter table is named in it as `section.field`;
(b) every repository path it names exists, and every function it assigns to a source file in
    its "term → where in the code" table is defined in that file;
(c) every "MODEL.md §N" cited in src/, docs/, tests/ and bench/ is a numbered section heading
    of it, and every "eq. (N)" cited there is an equation tag of it;
(d) it links only inside the repository (relative links to files that exist, nothing under
    ../shared or any other place outside the repository).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
from rotor_sim.model.params import field_specs

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "MODEL.md"
THIS = Path(__file__).resolve()
CITING_TREES = ("src", "docs", "tests", "bench")
TEXT_SUFFIXES = {".py", ".md", ".sh", ".txt", ".yaml", ".yml", ".toml", ".cfg", ".launch"}


@pytest.fixture(scope="module")
def doc() -> str:
    assert DOC.is_file(), "docs/MODEL.md is missing"
    return DOC.read_text(encoding="utf-8")


def citing_files():
    """Text files that may cite MODEL.md (docs/MODEL.md itself and this test excluded)."""
    for tree in CITING_TREES:
        for path in sorted((ROOT / tree).rglob("*")):
            if (path.is_file() and path.suffix in TEXT_SUFFIXES and path.resolve() not in (DOC.resolve(), THIS)
                    and ".venv" not in path.parts and "__pycache__" not in path.parts):
                yield path


def doc_sections(text: str) -> set[str]:
    """Numbers of the numbered headings: '## 1. Title' -> '1', '### 1.2 Title' -> '1.2'."""
    return {m.group(1) for m in re.finditer(r"^#{2,6}\s+§?(\d+(?:\.\d+)*)\.?\s", text, re.M)}


def doc_equation_tags(text: str) -> set[str]:
    """Equation tags at the right end of a display line: '… (17a)' -> '17a'."""
    return {m.group(1) for m in re.finditer(r"\s\((\d+[a-z]?)\)\s*$", text, re.M)}


# -- (a) ------------------------------------------------------------------------------------
def test_field_specs_yields_every_parameter():
    specs = list(field_specs())
    assert len(specs) > 20
    assert ("rotor", "spin_speed_rad_s") in {(s, f.name) for s, f in specs}


@pytest.mark.parametrize("name", [f"{s}.{f.name}" for s, f in field_specs()])
def test_every_parameter_is_named(doc, name):
    assert f"`{name}`" in doc, f"docs/MODEL.md does not name the parameter `{name}`"


# -- (b) ------------------------------------------------------------------------------------
PATH_RE = re.compile(r"(?<![\w./-])((?:src|tests|bench|docs|ros_ws)/[\w./-]*\w)")


def test_named_paths_exist(doc):
    paths = sorted(set(PATH_RE.findall(doc)))
    assert any(p.startswith("src/") for p in paths), "expected docs/MODEL.md to name source files"
    missing = [p for p in paths if not (ROOT / p).exists()]
    assert not missing, f"docs/MODEL.md names paths that do not exist: {missing}"


def defined_names(path: Path) -> set[str]:
    """Top-level functions, classes and assigned names of a module."""
    names = set()
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            for t in node.targets:
                for n in ast.walk(t):
                    if isinstance(n, ast.Name):
                        names.add(n.id)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    return names


def code_table_rows(text: str):
    """(file, [names]) of the rows of §9's table: | term | `file` | `name`, `name` |."""
    section = text.split("## 9.", 1)[1] if "## 9." in text else ""
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) != 3 or not cells[1].startswith("`src/"):
            continue
        yield cells[1].strip("`"), re.findall(r"`([A-Za-z_]\w*)`", cells[2])


def test_code_table_names_exist(doc):
    rows = list(code_table_rows(doc))
    assert len(rows) >= 20, "the term → code table of docs/MODEL.md §9 was not found"
    bad = []
    for rel, names in rows:
        path = ROOT / rel
        assert path.is_file(), rel
        have = defined_names(path)
        bad += [f"{rel}: {n}" for n in names if n not in have]
    assert not bad, f"functions the table assigns to files that do not define them: {bad}"


# -- (c) ------------------------------------------------------------------------------------
# "MODEL.md §1.1, §2", "MODEL.md §3 claims 3–4", "MODEL.md eq. 17": a run of § numbers after
# the file name (MODEL_CHOICES.md and the like do not match: the file name must be MODEL.md)
SECTION_CITE = re.compile(r"(?<![\w])MODEL\.md\s*((?:§\s*\d+(?:\.\d+)*[\s,;and&–-]*)+)")
# "eq. (17a, b)", "eq. (17)", "eq. 17": a number, an optional letter, in parentheses more letters
EQ_CITE = re.compile(r"\beqs?\.\s*(?:\((\d+)([a-z]?)((?:\s*,\s*[a-z])*)\s*\)|(\d+)([a-z]?)(?!\w))")


def cited_sections() -> dict[str, list[str]]:
    cites: dict[str, list[str]] = {}
    for path in citing_files():
        text = path.read_text(encoding="utf-8", errors="replace")
        for m in SECTION_CITE.finditer(text):
            for num in re.findall(r"§\s*(\d+(?:\.\d+)*)", m.group(1)):
                cites.setdefault(num, []).append(str(path.relative_to(ROOT)))
    return cites


def test_some_citations_were_found():
    # guards the regex: the code does cite MODEL.md §1.1 and §2
    cites = cited_sections()
    assert {"1", "1.1", "1.2", "1.3", "2"} <= set(cites), sorted(cites)


def test_every_cited_section_exists(doc):
    have = doc_sections(doc)
    missing = {num: where[:3] for num, where in cited_sections().items() if num not in have}
    assert not missing, f"sections cited as 'MODEL.md §N' but not headings of docs/MODEL.md: {missing}"


def test_every_cited_equation_exists(doc):
    tags = doc_equation_tags(doc)
    missing = []
    for path in citing_files():
        for m in EQ_CITE.finditer(path.read_text(encoding="utf-8", errors="replace")):
            if m.group(1):
                num, first, more = m.group(1), m.group(2), re.findall(r"[a-z]", m.group(3))
            else:
                num, first, more = m.group(4), m.group(5), []
            letters = [first, *more] if first else []
            if letters:
                missing += [f"{path.relative_to(ROOT)}: ({num}{c})" for c in letters if f"{num}{c}" not in tags]
            elif not any(re.fullmatch(rf"{num}[a-z]?", t) for t in tags):
                missing.append(f"{path.relative_to(ROOT)}: ({num})")
    assert "17a" in tags and "17b" in tags
    assert not missing, f"equations cited but not tagged in docs/MODEL.md: {missing}"


def test_sections_are_numbered_in_order(doc):
    tops = [int(m.group(1)) for m in re.finditer(r"^## (\d+)\.\s", doc, re.M)]
    assert tops == list(range(1, len(tops) + 1)), tops


# -- (d) ------------------------------------------------------------------------------------
def test_no_link_outside_the_repository(doc):
    assert "../shared" not in doc and "/work/shared" not in doc
    targets = re.findall(r"\]\(([^)\s]+)\)", doc) + re.findall(r"^\[[^\]]+\]:\s*(\S+)", doc, re.M)
    for target in targets:
        assert not re.match(r"[a-z][a-z0-9+.-]*:", target, re.I), f"external link: {target}"
        assert not target.startswith("/"), f"absolute link: {target}"
        file_part = target.split("#", 1)[0]
        if not file_part:
            continue
        resolved = (DOC.parent / file_part).resolve()
        assert resolved.is_relative_to(ROOT), f"link leaves the repository: {target}"
        assert resolved.exists(), f"link to a missing file: {target}"

"""The house as the README draws it: every folder and file its layout names exists, every package
folder is named, modules stay small, and each package names its public API."""

from __future__ import annotations

import importlib
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("rotor_sim", "rotor_controller", "rotor_monitor")
MAX_LINES = 400  # a module longer than this mixes concerns; split it
MAX_TOP_MODULES = {"rotor_monitor": 6}  # the monitor's top level: the node and its ROS side only


def _layout() -> list[tuple[Path, list[str]]]:
    """(folder, names on its line) for every line of the README's layout block."""
    text = (ROOT / "README.md").read_text()
    block = re.search(r"## Layout\n.*?```\n(.*?)```", text, flags=re.S)
    assert block, "README.md has no '## Layout' code block"
    rows, base = [], None
    for line in block.group(1).splitlines():
        if not line.strip():
            continue
        head, _, rest = line.strip().partition(" ")
        if not head.endswith("/"):  # a continuation of the row above
            assert rows, f"README layout: {line!r} does not start with a folder"
            rows[-1][1].extend(re.findall(r"\b([a-z_]+\.py)\b", line))
            continue
        if line.startswith(" "):
            assert base is not None, f"README layout: {line!r} is indented under nothing"
            folder = base / head
        else:
            folder = ROOT / head
            base = folder
        rows.append((folder, re.findall(r"\b([a-z_]+\.py)\b", rest)))
    return rows


def test_readme_layout_names_only_what_exists():
    for folder, files in _layout():
        assert folder.is_dir(), f"README layout names {folder.relative_to(ROOT)}/, which does not exist"
        for f in files:
            assert (folder / f).is_file(), f"README layout names {(folder / f).relative_to(ROOT)}, which does not exist"


def test_readme_layout_names_every_package_folder():
    named = {folder.resolve() for folder, _ in _layout()}
    for pkg in PACKAGES:
        top = ROOT / "src" / pkg / pkg
        for init in top.rglob("__init__.py"):
            assert init.parent.resolve() in named, f"README layout does not name {init.parent.relative_to(ROOT)}/"
    for d in (ROOT / "tests").iterdir():
        if d.is_dir() and not d.name.startswith((".", "__")):
            assert d.resolve() in named, f"README layout does not name tests/{d.name}/"


@pytest.mark.parametrize("pkg", PACKAGES)
def test_modules_are_small(pkg):
    for f in sorted((ROOT / "src" / pkg / pkg).rglob("*.py")):
        n = len(f.read_text().splitlines())
        assert n <= MAX_LINES, f"{f.relative_to(ROOT)} has {n} lines (at most {MAX_LINES})"


def test_monitor_top_level_holds_the_node_only():
    for pkg, most in MAX_TOP_MODULES.items():
        mods = sorted(p.name for p in (ROOT / "src" / pkg / pkg).glob("*.py"))
        assert len(mods) <= most, f"src/{pkg}/{pkg}/ has {len(mods)} modules at its top: {mods}"


@pytest.mark.parametrize("pkg", PACKAGES)
def test_each_package_names_its_public_api(pkg):
    mod = importlib.import_module(pkg)
    assert mod.__all__, f"{pkg}.__all__ is empty"
    for name in mod.__all__:
        assert getattr(mod, name) is not None, f"{pkg}.{name}"

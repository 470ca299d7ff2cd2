"""docs/PARAMETERS.md is generated from the parameter tables and never drifts from them."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest
from rotor_sim.model.params import TwinParams

pytest.importorskip("rclpy")  # the node modules (their OPTIONS tables) import rclpy

from rotor_monitor.cli import docs as param_docs  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs" / "PARAMETERS.md"


def test_parameters_md_is_the_generated_output():
    expected = param_docs.render()
    actual = DOC.read_text() if DOC.exists() else ""
    assert actual == expected, f"docs/PARAMETERS.md is out of date; regenerate it: {param_docs.COMMAND}"


def test_every_parameter_and_option_is_documented():
    text = param_docs.render()
    for name in TwinParams().flat():
        assert f"| `{name}` |" in text, name
    for _, _, _, module in param_docs.NODES:
        for option in importlib.import_module(module).OPTIONS:
            assert f"| `{option.name}` |" in text, f"{module}: {option.name}"


def test_regenerate_command_is_at_the_top():
    assert param_docs.COMMAND in "\n".join(param_docs.render().splitlines()[:6])


@pytest.mark.parametrize("pkg, exe, node_name, module", param_docs.NODES)
def test_node_table_matches_the_packages(pkg, exe, node_name, module):
    """The package, executable and node name the reference prints are the real ones."""
    assert f'"{exe} = {module}:main"' in (ROOT / "src" / pkg / "setup.py").read_text()
    source = (ROOT / "src" / pkg / Path(*module.split("."))).with_suffix(".py").read_text()
    assert f'super().__init__("{node_name}")' in source

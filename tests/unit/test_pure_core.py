"""Everything but the ROS side is pure Python: importing it must not pull in rclpy (so the
offline library, the tests, the sweeps and ``rotor-monitor`` run without a ROS 2 installation).

The ROS side is what its path says: a ``ros/`` folder, and the node modules at a package's top."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"
#: the nodes and what only they import, at the top of their packages
NODE_MODULES = {"sim_node", "sim_options", "controller_node", "fault_relay", "monitor_node", "monitor_options",
                "ros_tap"}


def _core() -> list[str]:
    mods = []
    for pkg in ("rotor_sim", "rotor_controller", "rotor_monitor"):
        for f in sorted((SRC / pkg / pkg).rglob("*.py")):
            parts = f.relative_to(SRC / pkg).with_suffix("").parts
            if "ros" in parts or parts[-1] in NODE_MODULES:
                continue
            mods.append(".".join(parts[:-1] if parts[-1] == "__init__" else parts))
    return mods


CORE = _core()


def test_core_is_most_of_the_code():
    """The walk finds the modules (not vacuous): the physics, the law and the classifier among them."""
    for name in ("rotor_sim.physics.rub_force", "rotor_controller.law.pd_law", "rotor_monitor.motion.poincare",
                 "rotor_monitor.record.bag_writer", "rotor_monitor.cli.replay"):
        assert name in CORE
    assert len(CORE) > 50

PROBE = """
import importlib, json, sys
for name in {core!r}:
    importlib.import_module(name)
print(json.dumps(sorted(m for m in sys.modules if m == "rclpy" or m.startswith(("rclpy.", "rosidl", "rcl_")))))
"""


def test_core_does_not_import_rclpy():
    out = subprocess.run([sys.executable, "-c", PROBE.format(core=CORE)], capture_output=True, text=True,
                         timeout=120, check=True)
    assert out.stdout.strip() == "[]", f"ROS modules imported by the core: {out.stdout.strip()}"


def test_probe_detects_rclpy():
    """The probe is not vacuous: importing rclpy alongside the core shows up in its output."""
    if subprocess.run([sys.executable, "-c", "import rclpy"], capture_output=True, timeout=120).returncode:
        pytest.skip("rclpy is not importable here")
    probe = PROBE.format(core=CORE).replace("import importlib, json, sys", "import importlib, json, sys, rclpy")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=True)
    assert '"rclpy"' in out.stdout

"""The physics core is pure Python: importing it must not pull in rclpy (so the offline
library, the tests and the sweeps run without a ROS 2 installation)."""

from __future__ import annotations

import subprocess
import sys

import pytest

CORE = [
    "rotor_sim.model.params", "rotor_sim.model.groups", "rotor_sim.model.presets", "rotor_sim.physics.plant",
    "rotor_sim.physics.integrators", "rotor_sim.physics.amb_force", "rotor_sim.physics.rub_force",
    "rotor_sim.analysis.linear", "rotor_sim.analysis.dimensionless_form", "rotor_sim.engine.trajectory",
    "rotor_controller.law.pd_law", "rotor_controller.offline.closed_loop",
]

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

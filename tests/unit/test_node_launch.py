"""``rotor_sim.ros.node_launch``: a stop signal during a node's imports is held, and ``run_node`` ends
the node with it before anything starts; without one the module runs as ``python -m`` would run it.
Plain subprocesses, no ROS: ~5 s."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

TESTS = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(TESTS), SLOW_IMPORT_S="1.5")


def launch(*args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "rotor_sim.ros.node_launch", "support.slow_import", *args],
                            env=ENV, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_without_a_signal_the_module_runs_as_main_with_its_arguments():
    proc = launch("--ros-args", "-p", "x:=1")
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out
    assert out.splitlines()[-1] == "main --ros-args -p x:=1", out  # once: the module is not imported twice
    assert out.count("importing") == 1 and "Warning" not in out, out


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_the_imports_ends_it_after_them_before_main(sig):
    proc = launch("--ros-args")
    assert proc.stdout.readline().strip() == "importing"  # in the 1.5 s import now
    t0 = time.monotonic()
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=60)
    waited = time.monotonic() - t0
    assert proc.returncode == 128 + sig, out  # run_node ended it: neither swallowed nor a traceback
    assert "Traceback" not in out and "Warning" not in out, out
    assert waited < 1.5 + 5.0, waited  # the rest of the import, then at once (5 s: a loaded machine)

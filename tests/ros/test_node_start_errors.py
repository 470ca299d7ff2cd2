"""A node started the ROS way (``--ros-args --params-file``) refuses, before it starts, a parameter
it does not have (a misspelling would otherwise be ignored silently), and a missing or broken
parameters file is one line on stderr and exit code 2, never a traceback."""

from __future__ import annotations

import subprocess
import sys

import pytest
from rotor_monitor.launch.params_file import NODES, write_params_file
from rotor_sim.model.params import TwinParams
from support.ros_harness import fresh_domain_id, ros_env

pytestmark = pytest.mark.ros


def start(module: str, params_file, tmp_path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", module, "--ros-args", "--params-file", str(params_file)],
                          env=ros_env(fresh_domain_id()), capture_output=True, text=True, timeout=60, cwd=tmp_path)


@pytest.mark.parametrize("node", sorted(NODES))
def test_a_misspelled_parameter_stops_the_node_with_its_name(node, tmp_path):
    path = write_params_file(tmp_path / "p.yaml", TwinParams(), {node: {"qos_dpeth": 5}})
    text = path.read_text().replace("      air_gap_m:", "      air_gapm:", 1)  # and a twin parameter under /**
    assert "air_gapm:" in text
    path.write_text(text)
    res = start(NODES[node], path, tmp_path)
    assert res.returncode == 2, res.stderr[-2000:]
    assert "Traceback" not in res.stderr
    line = next(ln for ln in res.stderr.splitlines() if "unknown parameter" in ln)
    assert "qos_dpeth (did you mean qos_depth?)" in line and "amb.air_gapm (did you mean amb.air_gap_m?)" in line


@pytest.mark.parametrize("content, needle", [(None, "Error opening YAML file"),
                                             ("rotor_sim:\n  ros__parameters:\n  bad: [\n", "Couldn't parse")])
def test_a_missing_or_broken_params_file_is_one_line_and_exit_2(content, needle, tmp_path):
    path = tmp_path / "p.yaml"
    if content is not None:
        path.write_text(content)
    res = start(NODES["rotor_sim"], path, tmp_path)
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr[-2000:]
    ours = [ln for ln in res.stderr.splitlines() if ln.startswith("sim_node: cannot start:")]
    assert len(ours) == 1 and needle in ours[0], res.stderr

"""A second twin on the same ROS domain (a user's second ``rotor-twin run``): every node of each twin sees
the other twin's simulator or controller as a second publisher of an expected name (a *duplicate*,
rotor_sim/ros/publisher_watch.py), and under ``input_policy: strict`` (rotor-twin run's default) refuses
the topic while it is there.  Neither rotor takes the other's answers unseen: while both twins are on the
domain each simulator refuses the answers, so at least one lockstep run stalls and stops (the other may go on
alone to its end once the stalled twin has left the graph), both runs are not ok, and each summary names the
newcomer's publishers as duplicates (docs/TOPICS.md, "Foreign publishers").  Measured: the first twin ran
alone to sample 7,888 (8,008 in another run), then stalled; the second had no answer accepted while the first
was there (with stall_s 10 it stalled too; with 3 it went on to its end after the first had stopped)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rotor_sim.model.params import to_ros_yaml
from rotor_sim.model.presets import preset
from rotor_sim.ros.topics import COIL_CURRENTS, DISPLACEMENT
from support.ros_harness import fresh_domain_id

pytestmark = [pytest.mark.ros, pytest.mark.timeout(240)]
ROTOR_TWIN = Path(sys.executable).with_name("rotor-twin")
DURATION_S = 15.0  # simulated: the first run is still going when the second comes (lockstep: ~1,000 periods/s)


def progress_s(out: Path) -> float:
    try:
        return float(json.loads((out / ".progress.json").read_text()).get("sim_time_s", 0.0))
    except (OSError, ValueError):
        return 0.0


def start(out: Path, domain: int, config: Path) -> subprocess.Popen:
    return subprocess.Popen([str(ROTOR_TWIN), "run", "--lockstep", "--duration", str(DURATION_S), "--rerun", "off",
                             "--no-record", "--out", str(out), "--domain-id", str(domain), "--config", str(config)],
                            env=dict(os.environ, RERUN_ANALYTICS="0"), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)


def test_a_second_twin_on_the_domain_is_refused_by_both(tmp_path):
    domain = fresh_domain_id()
    config = tmp_path / "stall.yaml"  # the default parameters; a stalled run stops after 3 s instead of 10
    config.write_text(to_ros_yaml(preset("default")) + "rotor_sim:\n  ros__parameters:\n    stall_s: 3.0\n")
    a_out, b_out = tmp_path / "a", tmp_path / "b"
    a = start(a_out, domain, config)
    runs = [a]
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline and a.poll() is None and progress_s(a_out) < 1.0:
            time.sleep(0.1)
        assert progress_s(a_out) >= 1.0, "the first twin did not run"
        runs.append(start(b_out, domain, config))
        texts = [r.communicate(timeout=180)[0] for r in runs]
    finally:
        for r in runs:
            if r.poll() is None:
                r.kill()
    stalled = []
    for out, r, text in zip((a_out, b_out), runs, texts):
        assert r.returncode == 1, text[-2000:]  # not ok
        s = json.loads((out / "summary.json").read_text())
        dup = [f for f in s["foreign_publishers"] if f["duplicate"]]
        assert {f["topic"] for f in dup} & {COIL_CURRENTS, DISPLACEMENT}, s["foreign_publishers"]
        assert "second publisher of an expected name" in text, text[-2000:]
        stalled.append("stalled" in (s["simulator"]["stopped_because"] or ""))
    assert any(stalled), "neither run stalled: both went on beside the other twin"

"""A reader of someone else's that stops taking does not hold the stop of a run: the simulator, on
its way out, waits for acknowledgements while one of the twin's own readers of a topic (the topic
table's) is listed, not while any reader is.  The reader here is a process of its own
(tests/support/listener.py), frozen with SIGSTOP once it takes samples; its DDS lease is made long
(120 s, a Fast DDS profile of its own) so the graph keeps listing it.  Before the rule an
interrupted run's simulator waited the whole 60 s of its ``exit_flush_s`` for it.  At a run's own
end the twin's readers are still there while the simulator flushes, so a frozen reader still holds
that end for the flush (docs/RELIABILITY.md).  ~20 s on the 2-core machine.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rotor_monitor.testing import twin

pytestmark = [pytest.mark.ros, pytest.mark.timeout(300)]
TESTS = Path(__file__).resolve().parents[1]
ROTOR_TWIN = Path(sys.executable).with_name("rotor-twin")
#: the listener's participant announces a 120 s lease: frozen, it stays on the graph for the whole run
LONG_LEASE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <participant profile_name="long_lease" is_default_profile="true">
    <rtps><builtin><discovery_config>
      <leaseDuration><sec>120</sec></leaseDuration>
    </discovery_config></builtin></rtps>
  </participant>
</profiles>
"""


def test_a_frozen_reader_of_someone_else_does_not_hold_the_stop_of_a_run(tmp_path):
    profile = tmp_path / "long_lease.xml"
    profile.write_text(LONG_LEASE)
    config = tmp_path / "config.yaml"  # the pd rig, the monitor draining 8 s at most (rotor-twin run: 30)
    twin_params = subprocess.run([str(ROTOR_TWIN), "params", "--preset", "pd", "--ros-params"], capture_output=True,
                                 text=True, check=True).stdout
    config.write_text(twin_params + "rotor_monitor:\n  ros__parameters:\n    drain_s: 8.0\n")
    with twin(preset=None, config=config, lockstep=True, duration_s=60, out_dir=tmp_path / "run", rerun="off",
              extra_args=["--run-up", "0"]) as run:
        assert run.wait_started(120), (tmp_path / "run" / "rotor-twin.log").read_text()
        env = dict(run.env, PYTHONPATH=str(TESTS), FASTRTPS_DEFAULT_PROFILES_FILE=str(profile))
        listener = subprocess.Popen([sys.executable, "-m", "support.listener"], env=env, stdout=subprocess.PIPE,
                                    stderr=subprocess.STDOUT, text=True, start_new_session=True)
        try:
            first = listener.stdout.readline()  # blocks until it took a sample (or died)
            assert first.startswith("heard"), first + listener.stdout.read()
            os.kill(listener.pid, signal.SIGSTOP)
            time.sleep(1.0)  # the loop goes on: samples the frozen reader will never acknowledge
            t0 = time.monotonic()
            r = run.stop()
            stopped_in = time.monotonic() - t0
        finally:
            os.killpg(listener.pid, signal.SIGKILL)
            listener.wait()
    sim_log = (tmp_path / "run" / "logs" / "rotor_sim.log").read_text()
    assert r.summary.get("interrupted") is True, r.explain()
    assert r.summary["stopping"]["rotor_sim"]["by"] == "SIGINT", r.summary["stopping"]
    assert "had not taken" not in sim_log, sim_log[-2000:]
    # the monitor's drain (8 s: it waits while the simulator is there) and the end of the files: ~10 s
    # here; 60 s (the simulator's exit_flush_s) when the simulator waited for the frozen reader
    assert stopped_in < 30, f"the run took {stopped_in:.1f} s to stop: {r.summary['stopping']}\n{sim_log[-2000:]}"

"""A reader of someone else's that stops taking does not hold the twin's end: the simulator, on its
way out, waits for its own readers (the topic table's) to acknowledge its samples, not for every
reader the graph lists.  The reader here is a process of its own (tests/support/listener.py),
frozen with SIGSTOP once it takes samples; its DDS lease is made long (120 s, a Fast DDS profile of
its own) so the graph keeps listing it.  Before the rule the simulator waited the whole 60 s of
its ``exit_flush_s`` for it.  ~15 s on the 2-core machine.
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


def test_a_frozen_reader_of_someone_else_does_not_hold_the_end_of_the_run(tmp_path):
    profile = tmp_path / "long_lease.xml"
    profile.write_text(LONG_LEASE)
    with twin(preset="pd", lockstep=True, duration_s=3, out_dir=tmp_path / "run", rerun="off",
              extra_args=["--run-up", "0"]) as run:
        assert run.wait_started(120), (tmp_path / "run" / "rotor-twin.log").read_text()
        env = dict(run.env, PYTHONPATH=str(TESTS), FASTRTPS_DEFAULT_PROFILES_FILE=str(profile))
        listener = subprocess.Popen([sys.executable, "-m", "support.listener"], env=env, stdout=subprocess.PIPE,
                                    stderr=subprocess.STDOUT, text=True, start_new_session=True)
        try:
            first = listener.stdout.readline()  # blocks until it took a sample (or died)
            assert first.startswith("heard"), first + listener.stdout.read()
            os.kill(listener.pid, signal.SIGSTOP)
            frozen_at = time.monotonic()
            r = run.wait()
            ended_in = time.monotonic() - frozen_at
        finally:
            os.killpg(listener.pid, signal.SIGKILL)
            listener.wait()
    sim_log = (tmp_path / "run" / "logs" / "rotor_sim.log").read_text()
    assert r.ok, r.explain()
    assert "had not taken" not in sim_log, sim_log[-2000:]
    # the rest of a 3 s lockstep run, the monitor's drain and the end of its files: ~5 s here, 60 s
    # (the simulator's exit_flush_s) when the simulator waited for the frozen reader
    assert ended_in < 40, f"the run ended {ended_in:.1f} s after the reader froze\n{sim_log[-2000:]}"

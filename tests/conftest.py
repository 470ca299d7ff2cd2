"""Shared fixtures.  Integration tests get an isolated DDS domain, node processes that are
all gone when the test ends (pass or fail), and recorders that are shut down."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("RERUN_ANALYTICS", "0")  # rerun: no analytics in tests

from support.ros_harness import Processes, Recorder, fresh_domain_id, ros_env

REPO = Path(__file__).resolve().parents[1]


class RosSession:
    def __init__(self, tmp_path: Path):
        self.domain_id = fresh_domain_id()
        self.env = ros_env(self.domain_id)
        self.tmp = tmp_path
        self.procs = Processes(self.env, tmp_path)
        self.recorders: list[Recorder] = []

    def recorder(self, topics: dict) -> Recorder:
        r = Recorder(self.domain_id, topics)
        self.recorders.append(r)
        return r


@pytest.fixture
def ros(tmp_path):
    session = RosSession(tmp_path)
    try:
        yield session
    finally:
        session.procs.stop_all()
        for r in session.recorders:
            r.close()
    assert session.procs.all_gone(), "a node process outlived its test"

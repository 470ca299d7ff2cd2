"""Shared fixtures.  Integration tests get an isolated DDS domain, node processes (started by the
product's own launcher, as ``rotor-twin run`` starts them) that are all gone when the test ends
(pass or fail), and recorders that are shut down."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("RERUN_ANALYTICS", "0")  # rerun: no analytics in tests

from support.ros_harness import Nodes, Recorder, fresh_domain_id, ros_env

REPO = Path(__file__).resolve().parents[1]


class RosSession:
    """What the ``ros`` fixture gives a test: its domain, its nodes, its recorders."""

    def __init__(self, tmp_path: Path):
        self.domain_id = fresh_domain_id()
        self.env = ros_env(self.domain_id)  # discovery on localhost, this test's domain
        self.tmp = tmp_path
        self.nodes = Nodes(self.env, tmp_path)
        self.recorders: list[Recorder] = []

    def recorder(self, topics: dict, **kw) -> Recorder:
        """An in-process subscriber on this test's domain (each one its own DDS participant)."""
        r = Recorder(self.domain_id, topics, **kw)
        self.recorders.append(r)
        return r


@pytest.fixture
def ros(tmp_path):
    session = RosSession(tmp_path)
    try:
        yield session
    finally:
        session.nodes.stop_all()
        for r in session.recorders:
            r.close()
    assert session.nodes.all_gone(), "a node process outlived its test:" + session.nodes.logs()

"""How the supervisor stops a run's nodes, and what the run summary says of it: each node keeps the
seconds from its SIGINT to its exit and the last signal it was sent; a slow or deaf node is named.
Plain subprocesses, no ROS: ~3 s."""

from __future__ import annotations

import sys
import time

from rotor_monitor.cli import run_summary
from rotor_monitor.launch.supervisor import NodeProcess, Supervisor, isolated_env

#: takes SIGINT after a delay: it sleeps ``argv[1]`` s in its handler before it exits
SLOW = ("import signal, sys, time\n"
        "def on(*_):\n    time.sleep(float(sys.argv[1])); sys.exit(0)\n"
        "signal.signal(signal.SIGINT, on)\nprint('up', flush=True)\ntime.sleep(60)\n")
DEAF = "import signal, time\nsignal.signal(signal.SIGINT, signal.SIG_IGN)\nprint('up', flush=True)\ntime.sleep(60)\n"


def started(sup: Supervisor, name: str, code: str, *args: str, tmp_path) -> NodeProcess:
    node = NodeProcess(name, [sys.executable, "-c", code, *args], tmp_path / f"{name}.log")
    sup.start(node)
    while "up" not in node.read_log():  # its handler is in place
        assert node.returncode is None, node.read_log()
        time.sleep(0.02)
    return node


def test_each_node_keeps_how_long_it_took_and_the_signal_that_ended_it(tmp_path):
    sup = Supervisor(isolated_env(), grace_s=1.5)
    quick = started(sup, "quick", SLOW, "0", tmp_path=tmp_path)
    slow = started(sup, "slow", SLOW, "0.8", tmp_path=tmp_path)
    deaf = started(sup, "deaf", DEAF, tmp_path=tmp_path)
    sup.stop_all()
    assert sup.all_gone()
    assert quick.stopped_by == "SIGINT" and quick.stopped_in_s < 0.6
    # 0.8 s in its handler: the poll is 50 ms, a loaded machine adds its start-up of Python's exit
    assert slow.stopped_by == "SIGINT" and 0.8 <= slow.stopped_in_s < 1.5
    # SIGINT ignored: SIGTERM after the 1.5 s grace ends it
    assert deaf.stopped_by == "SIGTERM" and 1.5 <= deaf.stopped_in_s < 3.0
    summary = run_summary.stopping({"quick": quick, "slow": slow, "deaf": deaf})
    assert summary["deaf"] == {"s": deaf.stopped_in_s, "by": "SIGTERM"}
    assert set(summary) == {"quick", "slow", "deaf"}


def test_a_node_that_ended_by_itself_is_not_in_the_stopping_summary(tmp_path):
    sup = Supervisor(isolated_env())
    done = NodeProcess("done", [sys.executable, "-c", "pass"], tmp_path / "done.log")
    sup.start(done)
    done.proc.wait()
    sup.stop_all()
    assert done.stopped_by is None and run_summary.stopping({"done": done}) == {}

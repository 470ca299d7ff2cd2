"""Start the twin's nodes as separate processes and stop every one of them (what
``ros2 launch`` does), without ROS: plain subprocesses, argument lists only (no shell)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class NodeProcess:
    name: str
    argv: list[str]
    log: Path
    proc: subprocess.Popen | None = None
    stopped_by_us: bool = False
    #: seconds it may take after SIGINT beyond the supervisor's grace (a recording monitor's ``drain_s``)
    extra_grace_s: float = 0.0
    #: how :meth:`Supervisor.stop_all` ended it: seconds from its SIGINT to its exit, and the last signal sent
    stopped_in_s: float | None = None
    stopped_by: str | None = None

    @property
    def returncode(self) -> int | None:
        return None if self.proc is None else self.proc.poll()

    @property
    def pid(self) -> int | None:
        return None if self.proc is None else self.proc.pid

    def read_log(self) -> str:
        """What the node has written so far (stdout and stderr), "" before it wrote anything."""
        try:
            return self.log.read_text(errors="replace")
        except FileNotFoundError:
            return ""


def isolated_env(domain_id: int | None = None) -> dict[str, str]:
    """The environment for the nodes: discovery on localhost unless the user chose otherwise."""
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    env.setdefault("RCUTILS_COLORIZED_OUTPUT", "0")
    return env


def node_argv(module: str, params_files: list[Path], overrides: dict[str, object] | None = None) -> list[str]:
    """``python -m rotor_sim.ros.node_launch <module> --ros-args --params-file F ... -p name:=value ...``:
    ``python -m <module>``, with a stop signal during its imports kept (:mod:`rotor_sim.ros.node_launch`)."""
    argv = [sys.executable, "-m", "rotor_sim.ros.node_launch", module, "--ros-args"]
    for f in params_files:
        argv += ["--params-file", str(f)]
    for k, v in (overrides or {}).items():
        argv += ["-p", f"{k}:={_ros_value(v)}"]
    return argv


def _ros_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


@dataclass
class Supervisor:
    """Runs a set of node processes; :meth:`stop_all` always leaves none behind."""

    env: dict[str, str]
    nodes: list[NodeProcess] = field(default_factory=list)
    grace_s: float = 10.0

    def start(self, node: NodeProcess) -> None:
        node.log.parent.mkdir(parents=True, exist_ok=True)
        fh = open(node.log, "wb")
        node.proc = subprocess.Popen(node.argv, stdout=fh, stderr=subprocess.STDOUT, env=self.env,
                                     stdin=subprocess.DEVNULL, start_new_session=True)
        fh.close()
        self.nodes.append(node)

    def failed(self) -> list[NodeProcess]:
        """Nodes that exited with an error we did not cause."""
        return [n for n in self.nodes if n.returncode not in (None, 0) and not n.stopped_by_us]

    def wait_for(self, node: NodeProcess, timeout_s: float, poll_s: float = 0.05) -> bool:
        """Wait until ``node`` exits (True) or any other node fails or time runs out (False)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if node.returncode is not None:
                return True
            if self.failed():
                return False
            time.sleep(poll_s)
        return False

    def node(self, name: str) -> NodeProcess:
        """The most recently started node called ``name``."""
        for n in reversed(self.nodes):
            if n.name == name:
                return n
        raise KeyError(f"no node {name!r} was started (started: {', '.join(n.name for n in self.nodes) or 'none'})")

    def send_signal(self, node: NodeProcess, sig: int = signal.SIGINT) -> None:
        """Send ``sig`` to the node's process group (the node and what it started), if it still runs.
        The node then counts as stopped by us: its exit code is not a failure."""
        if node.returncode is None:
            node.stopped_by_us = True
            try:
                os.killpg(node.proc.pid, sig)
            except ProcessLookupError:
                pass

    def wait_exit(self, node: NodeProcess, timeout_s: float) -> int:
        """The node's exit code once it has exited; :class:`subprocess.TimeoutExpired` after ``timeout_s``.
        Unlike :meth:`wait_for`, the other nodes do not matter."""
        return node.proc.wait(timeout=timeout_s)

    def kill(self, node: NodeProcess, sig: int = signal.SIGKILL, timeout_s: float = 10.0) -> int:
        """Send ``sig`` (:meth:`send_signal`) and wait for the node to exit: its exit code."""
        self.send_signal(node, sig)
        return self.wait_exit(node, timeout_s)

    def all_gone(self) -> bool:
        """True when no node process this supervisor started is running."""
        return all(n.returncode is not None for n in self.nodes if n.proc is not None)

    def stop_all(self) -> None:
        """SIGINT every running node, then SIGTERM, then SIGKILL after the grace period; each node
        keeps how long it took from the SIGINT (:attr:`NodeProcess.stopped_in_s`) and the last
        signal it was sent (:attr:`NodeProcess.stopped_by`)."""
        t_int = time.monotonic()
        for sig, wait in ((signal.SIGINT, self.grace_s), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            alive = [n for n in self.nodes if n.returncode is None]
            if not alive:
                return
            if sig == signal.SIGINT:
                wait += max(n.extra_grace_s for n in alive)
            for n in alive:
                n.stopped_by_us, n.stopped_by = True, signal.Signals(sig).name
                try:
                    os.killpg(n.proc.pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + wait
            while alive:
                for n in [n for n in alive if n.returncode is not None]:
                    n.stopped_in_s = time.monotonic() - t_int
                    alive.remove(n)
                if time.monotonic() >= deadline:
                    break
                time.sleep(0.05)

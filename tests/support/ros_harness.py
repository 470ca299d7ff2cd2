"""Helpers for the headless integration tests: isolated DDS domains, the twin's node processes
started and stopped by the product's own launcher (:mod:`rotor_monitor.launch`), and an
in-process recorder node that listens with a deadline.

The nodes are started exactly as ``rotor-twin run`` starts them: the parameters file comes from
:func:`~rotor_monitor.launch.params_file.write_params_file`, the command line from
:func:`~rotor_monitor.launch.supervisor.node_argv` and :data:`~rotor_monitor.launch.params_file.NODES`,
the processes (one process group each; SIGINT, SIGTERM, then SIGKILL) from
:class:`~rotor_monitor.launch.supervisor.Supervisor`.
"""

from __future__ import annotations

import itertools
import os
import signal
import threading
import time
from collections.abc import Iterable
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rotor_monitor.launch.params_file import NODES, write_params_file
from rotor_monitor.launch.supervisor import NodeProcess, Supervisor, isolated_env, node_argv
from rotor_sim.model.params import TwinParams
from rotor_sim.ros.topics import qos_profile

#: the node names (the keys of :data:`NODES`, the names the parameters file uses)
CONTROLLER, MONITOR, SIM = "rotor_controller", "rotor_monitor", "rotor_sim"
assert set(NODES) == {CONTROLLER, MONITOR, SIM}, NODES

_counter = itertools.count()
_recorders = itertools.count()


def fresh_domain_id() -> int:
    """A ROS_DOMAIN_ID no other test of this session (or a parallel session) is using."""
    # 1..101: higher ids can reach into Linux's ephemeral port range (ROS 2 domain-id guidance)
    return 1 + (os.getpid() * 7 + next(_counter)) % 101


def ros_env(domain_id: int) -> dict[str, str]:
    """The nodes' environment (:func:`isolated_env`), with discovery forced onto localhost and
    unbuffered, uncoloured logs (a test reads them while the node runs)."""
    env = isolated_env(domain_id)
    env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", RCUTILS_COLORIZED_OUTPUT="0", PYTHONUNBUFFERED="1",
               RCUTILS_LOGGING_BUFFERED_STREAM="0")
    return env


def _group_alive(pid: int) -> bool:
    try:
        os.killpg(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # pragma: no cover - the id now belongs to someone else's group
        return False
    return True


class Nodes:
    """The node processes of one test, run by the product's :class:`Supervisor`.

    Nodes are looked up by the name they were started under (``start(SIM, params, name="sim2")``);
    each writes ``<log_dir>/<name>.log``."""

    def __init__(self, env: dict[str, str], log_dir: Path, grace_s: float = 5.0):
        self.sup = Supervisor(dict(env), grace_s=grace_s)
        self.log_dir = Path(log_dir)

    @property
    def env(self) -> dict[str, str]:
        return self.sup.env

    @env.setter
    def env(self, env: dict[str, str]) -> None:
        self.sup.env = dict(env)

    def params(self, p: TwinParams, options: dict[str, dict] | None = None, name: str = "params.yaml") -> Path:
        """The run's parameters file (``rotor-twin run``'s writer): ``p`` under ``/**``, ``options`` by node."""
        return write_params_file(self.log_dir / name, p, options)

    def start(self, node: str, params_file: Path, *, name: str | None = None, prefix: Iterable[str] = (),
              overrides: dict[str, object] | None = None, ros_args: Iterable[str] = ()) -> NodeProcess:
        """Start the twin node ``node`` (a key of :data:`NODES`) on ``params_file``, as ``rotor-twin run``
        does; ``prefix`` goes before the command (``nice -n 10``, ``ip netns exec``), ``ros_args``
        after it (``-r from:=to``)."""
        if node not in NODES:
            raise KeyError(f"{node!r}: not a twin node ({', '.join(NODES)})")
        argv = [*prefix, *node_argv(NODES[node], [params_file], overrides), *ros_args]
        return self.start_argv(name or node, argv)

    def start_argv(self, name: str, argv: list[str]) -> NodeProcess:
        """Start any process (a fault relay, a probe) under the same supervision."""
        proc = NodeProcess(name, list(argv), self.log_dir / f"{name}.log")
        self.sup.start(proc)
        return proc

    def __getitem__(self, name: str) -> NodeProcess:
        return self.sup.node(name)

    def __iter__(self):
        return iter(self.sup.nodes)

    def log(self, name: str) -> str:
        return self[name].read_log()

    def logs(self, *names: str) -> str:
        """Every named node's log (all nodes' without names), each under a header: for assertion messages."""
        return "".join(f"\n--- {n.name}.log ---\n{n.read_log()}" for n in self.sup.nodes
                       if not names or n.name in names)

    def running(self, name: str) -> bool:
        return self[name].returncode is None

    def send_signal(self, name: str, sig: int = signal.SIGINT) -> None:
        """Send ``sig`` to the node's process group without waiting."""
        self.sup.send_signal(self[name], sig)

    def kill(self, name: str, sig: int = signal.SIGKILL, timeout: float = 10.0) -> int:
        """Send ``sig`` to the node's process group and wait for it: its exit code."""
        return self.sup.kill(self[name], sig, timeout)

    def wait(self, name: str, timeout: float) -> int:
        """Its exit code once it exits by itself; ``subprocess.TimeoutExpired`` after ``timeout``."""
        return self.sup.wait_exit(self[name], timeout)

    def stop_all(self) -> None:
        self.sup.stop_all()

    def all_gone(self, grace_s: float = 3.0) -> bool:
        """True when every process started here has exited, the processes they started included
        (their process groups are empty); waits up to ``grace_s`` for a group to empty."""
        if not self.sup.all_gone():
            return False
        deadline = time.monotonic() + grace_s
        while any(_group_alive(n.pid) for n in self.sup.nodes):
            if time.monotonic() > deadline:
                return False
            time.sleep(0.05)
        return True


class Recorder:
    """An rclpy node in the test process, spinning in a thread, keeping what it receives and when.

    ``received_at[topic][i]`` is the ``time.monotonic()`` at which message ``i`` of ``topic`` was
    taken by the test.  Each recorder is its own DDS participant with its own executor thread.
    On a loaded machine a recorder of the 1 kHz sample streams falls behind them by seconds, and
    every topic it takes lags with them (a /diagnostics report stamped 1.1 s after a kill was
    taken 5.3 s after it): a test that times a low-rate topic gives it a recorder of its own."""

    def __init__(self, domain_id: int, topics: dict[str, type], depth: int = 10000):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        # a name of its own: two nodes of one name in a process share (and unregister) one rosout publisher
        self.node = rclpy.create_node(f"test_recorder_{next(_recorders)}", context=self.context)
        self.msgs: dict[str, list] = {t: [] for t in topics}
        self.received_at: dict[str, list[float]] = {t: [] for t in topics}
        self.lock = threading.Lock()
        qos = qos_profile(depth)
        for topic, typ in topics.items():
            self.node.create_subscription(typ, topic, self._keeper(topic), qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _keeper(self, topic):
        msgs, times = self.msgs[topic], self.received_at[topic]

        def keep(msg):
            now = time.monotonic()
            with self.lock:
                msgs.append(msg)
                times.append(now)
        return keep

    def _spin(self):
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def get(self, topic: str) -> list:
        with self.lock:
            return list(self.msgs[topic])

    def get_timed(self, topic: str) -> list[tuple[float, object]]:
        """(receive time, message) of every message of ``topic`` so far."""
        with self.lock:
            return list(zip(self.received_at[topic], self.msgs[topic]))

    def wait_for(self, predicate, timeout: float, poll: float = 0.05) -> bool:
        """True once ``predicate(self)`` holds, False at the deadline."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if predicate(self):
                return True
            time.sleep(poll)
        return predicate(self)

    def drained(self, topic: str, quiet_s: float = 0.5, timeout: float = 10.0) -> bool:
        """True once no message arrived on ``topic`` for ``quiet_s`` (its queue is drained)."""
        deadline = time.monotonic() + timeout
        n, since = len(self.get(topic)), time.monotonic()
        while time.monotonic() < deadline:
            time.sleep(0.05)
            m = len(self.get(topic))
            if m != n:
                n, since = m, time.monotonic()
            elif time.monotonic() - since >= quiet_s:
                return True
        return False

    def close(self):
        self._stop = True
        self.thread.join(timeout=5)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

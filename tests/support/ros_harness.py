"""Helpers for the headless integration tests: isolated DDS domains, node processes that are
always cleaned up, and an in-process recorder node that listens with a deadline."""

from __future__ import annotations

import itertools
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import rclpy
import yaml
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rotor_sim.model.params import TwinParams, to_ros_yaml

_counter = itertools.count()


def fresh_domain_id() -> int:
    """A ROS_DOMAIN_ID no other test of this session (or a parallel session) is using."""
    # 1..101: higher ids can reach into Linux's ephemeral port range (ROS 2 domain-id guidance)
    return 1 + (os.getpid() * 7 + next(_counter)) % 101


def ros_env(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               RCUTILS_COLORIZED_OUTPUT="0", PYTHONUNBUFFERED="1",
               RCUTILS_LOGGING_BUFFERED_STREAM="0")
    return env


def write_params(path: Path, p: TwinParams, nodes: dict | None = None) -> Path:
    """A ROS 2 parameters file: the twin's set under /** and per-node options."""
    body = to_ros_yaml(p)
    if nodes:
        body += yaml.safe_dump({n: {"ros__parameters": o} for n, o in nodes.items()}, sort_keys=False)
    path.write_text(body)
    return path


MODULES = {"sim": "rotor_sim.sim_node", "controller": "rotor_controller.controller_node",
           "monitor": "rotor_monitor.monitor_node"}


class Processes:
    """Start node processes (own process group each); :meth:`stop_all` kills every one."""

    def __init__(self, env: dict[str, str], log_dir: Path):
        self.env = env
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen] = {}

    def start(self, name: str, argv: list[str]) -> subprocess.Popen:
        log = open(self.log_dir / f"{name}.log", "ab")
        p = subprocess.Popen(argv, env=self.env, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                             start_new_session=True)
        log.close()
        self.procs[name] = p
        return p

    def node(self, name: str, kind: str, params_file: Path, *overrides: str) -> subprocess.Popen:
        argv = [sys.executable, "-m", MODULES[kind], "--ros-args", "--params-file", str(params_file)]
        for o in overrides:
            argv += ["-p", o]
        return self.start(name, argv)

    def log(self, name: str) -> str:
        return (self.log_dir / f"{name}.log").read_text(errors="replace")

    def kill(self, name: str, sig=signal.SIGKILL) -> None:
        p = self.procs[name]
        if p.poll() is None:
            os.killpg(p.pid, sig)
        p.wait(timeout=10)

    def wait(self, name: str, timeout: float) -> int:
        return self.procs[name].wait(timeout=timeout)

    def stop_all(self) -> None:
        for sig, grace in ((signal.SIGINT, 5.0), (signal.SIGKILL, 5.0)):
            alive = [p for p in self.procs.values() if p.poll() is None]
            for p in alive:
                try:
                    os.killpg(p.pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + grace
            while time.monotonic() < deadline and any(p.poll() is None for p in alive):
                time.sleep(0.05)

    def all_gone(self) -> bool:
        return all(p.poll() is not None for p in self.procs.values())


class Recorder:
    """An rclpy node in the test process, spinning in a thread, keeping what it receives."""

    def __init__(self, domain_id: int, topics: dict[str, type], depth: int = 10000):
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node("test_recorder", context=self.context)
        self.msgs: dict[str, list] = {t: [] for t in topics}
        self.lock = threading.Lock()
        qos = QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        for topic, typ in topics.items():
            self.node.create_subscription(typ, topic, self._keeper(topic), qos)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = False
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _keeper(self, topic):
        def keep(msg):
            with self.lock:
                self.msgs[topic].append(msg)
        return keep

    def _spin(self):
        while not self._stop and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def get(self, topic: str) -> list:
        with self.lock:
            return list(self.msgs[topic])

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

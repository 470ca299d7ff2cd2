"""The ``main()`` shared by the three nodes: ``--help``, start-up errors, clean shutdown."""

from __future__ import annotations

import re
import signal
import sys
import time
from collections.abc import Iterable

import rclpy
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.experimental import EventsExecutor  # rclpy 7.1 (Jazzy): the C++ executor, cheaper per callback
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from rotor_sim.model.params import ParameterError, describe_range, field_specs
from rotor_sim.ros import node_launch
from rotor_sim.ros.parameters import Option
from rotor_sim.ros.twin_node import TwinNode


class _StopSignals:
    """SIGINT and SIGTERM handlers that only take note, and complete :attr:`done`, the future the
    spin loop waits on.

    A handler never raises into a callback (an exception thrown through the C++ events executor
    is not a KeyboardInterrupt any more), and a signal that came while the node was being built
    is kept until the node is up.  The spin must end on the future, not only between slices of
    its timeout: under a flood of messages the events executor never runs out of work, and its
    timeout never came (a monitor that ignored SIGINT for 8 s was killed, its bag unclosed)."""

    def __init__(self):
        self.pending: list[int] = list(node_launch.HELD)  # what came during the imports (node_launch)
        self.done = Future()  # set on a signal, or when the node's ``finished`` is
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum, _frame):
        self.pending.append(signum)
        if not self.done.done():
            self.done.set_result(signum)

    def follow(self, finished: Future) -> None:
        """Complete :attr:`done` when ``finished`` is (or at once, after a signal during start-up)."""
        if self.pending and not self.done.done():
            self.done.set_result(self.pending[0])
        finished.add_done_callback(lambda _f: self.done.done() or self.done.set_result(None))


def init_error(exc: Exception) -> str:
    """rcl's start-up error in one line: what failed, without the C source locations."""
    text = " ".join(str(exc).split())
    text = text.removeprefix("failed to initialize rcl: ")
    return re.sub(r",? at /\S+:\d+", "", text).strip().rstrip(",")


def flush_publishers(node: TwinNode, timeout_s: float, stop: _StopSignals) -> list[str]:
    """Wait up to ``timeout_s`` (cut short by a second signal) until every reader acknowledged what
    ``node`` published: a reliable writer that is destroyed loses the samples a slow reader has not
    taken yet (a recorder behind a flood lost the run's last 220 coil currents so).  Every reader
    counts, a user's own recorder as the monitor: a reader that never acknowledges (frozen) holds
    the exit for the whole ``timeout_s``, and the warning names the readers listed then.  Returns
    the topics still unacknowledged."""
    pending = list(node.publishers)
    deadline = time.monotonic() + timeout_s
    while pending and time.monotonic() < deadline and len(stop.pending) < 2:
        pending = [p for p in pending if not p.wait_for_all_acked(Duration(seconds=0.1))]
    return sorted({p.topic_name for p in pending})


def release_readers(node: TwinNode) -> None:
    """Destroy the node's subscriptions once it takes no more messages: a reliable writer waiting on
    its way out for this node's acknowledgements (the simulator's ``exit_flush_s``) is let go now,
    not only when this node has finished its files and is destroyed."""
    for sub in list(node.subscriptions):
        try:
            node.destroy_subscription(sub)
        except Exception:  # the context may already be shut down: destroy_node does the rest
            pass


def readers(node: TwinNode, topics: Iterable[str]) -> str:
    """The nodes that read ``topics``, as the graph lists them now (a flush that timed out names them)."""
    names = sorted({f"{i.node_namespace.rstrip('/')}/{i.node_name}" for t in topics
                    for i in node.get_subscriptions_info_by_topic(t)})
    return ", ".join(names) or "none listed"


def usage(prog: str, doc: str, options: Iterable[Option]) -> str:
    lines = [f"usage: {prog} [--help] [--ros-args --params-file FILE [-p NAME:=VALUE ...]]", "",
             (doc or "").strip(), "", "node options (ROS parameters):"]
    for o in options:
        lines.append(f"  {o.name:28s} default {o.default!r:12} {o.description}; accepted: {o.accepted()}")
    lines.append("")
    lines.append("twin parameters (ROS parameters 'section.field', shared by all nodes; docs/PARAMETERS.md):")
    for sec, f in field_specs():
        lines.append(f"  {sec + '.' + f.name:42s} {describe_range(f)}")
    return "\n".join(lines)


def run_node(node_class: type[TwinNode], prog: str, doc: str, args=None) -> int:
    """Create the node, spin it until its ``finished`` is done or it is shut down, then call its
    ``on_exit()`` (once, before the node is destroyed, e.g. to finish files) and clean up.
    ``--help`` prints ``doc`` and the class's ``OPTIONS``."""
    argv = list(sys.argv if args is None else args)
    own = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if "-h" in own or "--help" in own:
        print(usage(prog, doc, node_class.OPTIONS))
        return 0
    # SIGINT/SIGTERM are ours, not rclpy's: they end the spin loop below within one slice; one that
    # comes while the node is being built waits until it is up (a node that opened files in its
    # constructor then still finishes them on the way out), and a second one cannot cut on_exit short
    stop = _StopSignals()
    if stop.pending:  # asked to stop while the node's modules were imported: nothing is started yet
        return 128 + stop.pending[0]
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # rclpy's RCLError: a missing or broken --params-file, a bad --ros-args
        print(f"{prog}: cannot start: {init_error(exc)}", file=sys.stderr)
        return 2
    try:
        node = node_class()
    except ParameterError as exc:
        print(f"{prog}: parameter error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = EventsExecutor()
    executor.add_node(node)
    code = 0
    finished = node.finished
    stop.follow(finished)
    try:
        # short slices: a SIGINT/SIGTERM (also one that came during start-up) ends the loop promptly
        while rclpy.ok() and not finished.done() and not stop.pending:
            executor.spin_until_future_complete(stop.done, timeout_sec=0.2)
        while stop.pending and len(stop.pending) < 2 and rclpy.ok() and node.draining():  # a 2nd signal: now
            executor.spin_once(timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():  # a real failure, not a callback cut short by the shutdown
            code = 1
            raise
    finally:
        release_readers(node)
        flush_s = float(getattr(node, "opt", {}).get("exit_flush_s", 0.0))
        if flush_s > 0 and rclpy.ok():
            late = flush_publishers(node, flush_s, stop)
            if late:
                node.get_logger().warning(f"stopping: a reader had not taken all of {', '.join(late)} after "
                                          f"exit_flush_s = {flush_s:g} s (readers: {readers(node, late)})")
        node.on_exit()
        node.destroy_node()
        rclpy.try_shutdown()
    return code

"""The ``main()`` shared by the three nodes: ``--help``, start-up errors, clean shutdown."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable, Iterable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

try:  # rclpy 7.1 (Jazzy) ships the C++ events executor as experimental; it cuts the per-callback cost
    from rclpy.experimental import EventsExecutor
except ImportError:  # pragma: no cover
    EventsExecutor = None

from rotor_sim.model.params import ParameterError, describe_range, field_specs
from rotor_sim.ros.parameters import Option


class _StopSignals:
    """SIGINT and SIGTERM handlers that only take note: the spin loop checks between slices.

    A handler never raises into a callback (an exception thrown through the C++ events executor
    is not a KeyboardInterrupt any more), and a signal that came while the node was being built
    is kept until the node is up."""

    def __init__(self):
        self.pending: list[int] = []
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, self._on_signal)

    def _on_signal(self, signum, _frame):
        self.pending.append(signum)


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


def run_node(factory: Callable, prog: str, doc: str, options: Iterable[Option], args=None) -> int:
    """Create the node, spin it until it is finished or shut down, then clean up.

    A node may expose ``finished`` (an rclpy Future: spin until done) and ``on_exit()``
    (called once, before the node is destroyed, e.g. to finish files).
    """
    argv = list(sys.argv if args is None else args)
    own = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if "-h" in own or "--help" in own:
        print(usage(prog, doc, options))
        return 0
    # SIGINT/SIGTERM are ours, not rclpy's: they end the spin loop below within one slice; one that
    # comes while the node is being built waits until it is up (a node that opened files in its
    # constructor then still finishes them on the way out), and a second one cannot cut on_exit short
    stop = _StopSignals()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = factory()
    except ParameterError as exc:
        print(f"{prog}: parameter error: {exc}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    import os

    use_events = EventsExecutor is not None and os.environ.get("ROTOR_TWIN_EXECUTOR", "events") == "events"
    executor = EventsExecutor() if use_events else SingleThreadedExecutor()
    executor.add_node(node)
    code = 0
    finished = getattr(node, "finished", None) or Future()
    try:
        # short slices: a SIGINT/SIGTERM (also one that came during start-up) ends the loop promptly
        while rclpy.ok() and not finished.done() and not stop.pending:
            executor.spin_until_future_complete(finished, timeout_sec=0.2)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok():  # a real failure, not a callback cut short by the shutdown
            code = 1
            raise
    finally:
        on_exit = getattr(node, "on_exit", None)
        if on_exit is not None:
            on_exit()
        node.destroy_node()
        rclpy.try_shutdown()
    return code

"""``python -m rotor_sim.ros.node_launch MODULE [ARG ...]``: run a node module as ``python -m MODULE
[ARG ...]`` would, with SIGINT and SIGTERM held from the first instruction.

A node's imports take the first second or more of its life (numpy, numba, rclpy).  A stop signal
that comes then may be swallowed by Python's import machinery ("Exception ignored in ...
_get_module_lock"), and the node ran on as if it had never been asked to stop: in CI a controller
SIGINTed 0.2 s after its start outlived the run that stopped it by a minute.  Here the signal is
only noted (:data:`HELD`); the node's ``run_node`` (:mod:`rotor_sim.ros.node_main`) takes it over
and ends the process before it starts anything (exit 128 + the signal's number).  MODULE must start
its node with ``run_node``, which replaces these handlers with its own.  ``rotor-twin run`` and the
test harness start every node so (``launch.supervisor.node_argv``).
"""

from __future__ import annotations

import importlib
import runpy
import signal
import sys

#: the stop signals that came before ``run_node`` took the handlers over, in order
HELD: list[int] = []


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    if len(argv) < 2 or argv[1] in ("-h", "--help"):
        print(__doc__.strip().split("\n\n")[0])
        return 0 if len(argv) >= 2 else 2
    # run as ``-m``, this file is ``__main__``: note into the list of the module the nodes import by name
    held = importlib.import_module("rotor_sim.ros.node_launch").HELD
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda signum, _frame: held.append(signum))
    sys.argv = [argv[1], *argv[2:]]  # run_module puts the module's path first, as -m does
    runpy.run_module(argv[1], run_name="__main__", alter_sys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""``python -m rotor_sim.ros.node_launch MODULE [ARG ...]``: run a node module as ``python -m MODULE
[ARG ...]`` would, with SIGINT and SIGTERM held while the module is imported.

A node's imports take the first second or more of its life (numpy, numba, rclpy).  A stop signal
that comes then may be swallowed by Python's import machinery ("Exception ignored in ...
_get_module_lock"), and the node ran on as if it had never been asked to stop: in CI a controller
SIGINTed 0.2 s after its start outlived the run that stopped it by a minute.  Held here, the
signal ends the process as soon as the imports are done (exit 128 + its number), before anything
was started; without one, the module runs as ``__main__`` with the handlers it would have had.
``rotor-twin run`` and the test harness start every node so (``launch.supervisor.node_argv``).
"""

from __future__ import annotations

import importlib
import runpy
import signal
import sys


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv if argv is None else argv)
    if len(argv) < 2 or argv[1] in ("-h", "--help"):
        print(__doc__.strip().split("\n\n")[0])
        return 0 if len(argv) >= 2 else 2
    module = argv[1]
    came: list[int] = []
    old = {s: signal.signal(s, lambda signum, _frame: came.append(signum)) for s in (signal.SIGINT, signal.SIGTERM)}
    importlib.import_module(module)
    if came:
        return 128 + came[0]
    for s, handler in old.items():
        signal.signal(s, handler)
    sys.argv = [module, *argv[2:]]  # run_module puts the module's path first, as -m does
    runpy.run_module(module, run_name="__main__", alter_sys=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

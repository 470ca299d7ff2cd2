"""``rotor-twin``: the command line of the rotor-on-AMB digital twin.

Every command is a module of this package (``add_args(parser)``, ``run(args) -> int``, its
docstring the description); :data:`COMMANDS` is the one table of them.  Bad input (a flag, a
file, a damaged bag) is one line on stderr and exit code 2 (:func:`.common.invoke`).
"""

from __future__ import annotations

import argparse
import sys

from rotor_monitor.cli import (
    bag,
    bifurcation,
    classify,
    commission,
    docs,
    orbit,
    params,
    regime_map,
    replay,
    run,
    simulate,
    to_rerun,
    waterfall,
)
from rotor_monitor.cli.common import add_command, invoke

#: command name -> module, in the order ``rotor-twin --help`` lists them
COMMANDS = {
    "params": params,
    "run": run,
    "replay": replay,
    "to-rerun": to_rerun,
    "bag": bag,
    "simulate": simulate,
    "bifurcation": bifurcation,
    "map": regime_map,
    "orbit": orbit,
    "waterfall": waterfall,
    "classify": classify,
    "commission": commission,
    "docs": docs,
}


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="rotor-twin",
        description="Digital twin of an asymmetric rotor on a four-pole active magnetic bearing "
                    "(ROS 2 Jazzy). Parameters are SI; see docs/PARAMETERS.md.")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, command in COMMANDS.items():
        add_command(sub, name, command)
    return ap


def main(argv: list[str] | None = None) -> int:
    return invoke(build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())

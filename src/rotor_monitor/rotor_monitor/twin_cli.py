"""``rotor-twin``: the command line of the rotor-on-AMB digital twin."""

from __future__ import annotations

import argparse
import sys

from rotor_sim.params import ParameterError

from . import cli_params, cli_simulate
from .param_source import add_param_args, params_from_args


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="rotor-twin",
        description="Digital twin of an asymmetric rotor on a four-pole active magnetic bearing "
                    "(ROS 2 Jazzy). Parameters are SI; see docs/PARAMETERS.md.")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sp = sub.add_parser("params", help="print the parameter set and everything derived from it",
                        description="Print the whole parameter set, the dimensionless groups of "
                                    "MODEL.md §2, the static sag, natural frequencies, the "
                                    "linearised bearing and the stability margin of the gains.")
    add_param_args(sp)
    out = sp.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="machine-readable JSON (SI keys)")
    out.add_argument("--ros-params", action="store_true",
                     help="the set as a ROS 2 parameters YAML file (for --params-file)")

    ss = sub.add_parser("simulate", help="run the closed loop offline and summarise it",
                        description="Integrate the plant under the PD law offline with the same "
                                    "library the nodes use, and print a summary.")
    add_param_args(ss)
    ss.add_argument("--duration", type=float, default=2.0, metavar="S", help="simulated seconds (default 2)")
    ss.add_argument("--law", choices=("sampled", "continuous"), default="sampled",
                    help="sampled: the twin's ZOH+delay PD (default); continuous: the paper's")
    ss.add_argument("--json", action="store_true", help="machine-readable JSON")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        p, source = params_from_args(args)
        if args.command == "params":
            return cli_params.run(p, source, args.json, args.ros_params)
        if args.command == "simulate":
            if not (args.duration > 0):
                raise ParameterError(f"--duration: expected a positive number of seconds, got {args.duration}")
            return cli_simulate.run(p, source, args.duration, args.law, args.json)
    except ParameterError as exc:
        print(f"rotor-twin: error: {exc}", file=sys.stderr)
        return 2
    return 1


if __name__ == "__main__":
    sys.exit(main())

"""``rotor-twin``: the command line of the rotor-on-AMB digital twin."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from rotor_sim.model.params import ParameterError

from rotor_monitor.cli import bifurcation as cli_bifurcation
from rotor_monitor.cli import orbit as cli_orbit
from rotor_monitor.cli import params as cli_params
from rotor_monitor.cli import replay as cli_replay
from rotor_monitor.cli import run as cli_run
from rotor_monitor.cli import simulate as cli_simulate
from rotor_monitor.cli import to_rerun as cli_to_rerun
from rotor_monitor.cli.param_source import add_param_args, params_from_args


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

    sr = sub.add_parser("run", help="run the twin: simulator, controller and monitor nodes over DDS",
                        description="Start the three nodes as separate processes over Fast DDS (what "
                                    "ros2 launch does), headless, for a bounded simulated time; stop "
                                    "them all on exit or on SIGINT/SIGTERM; exit non-zero when a node failed.")
    add_param_args(sr)
    sr.add_argument("--duration", type=float, default=10.0, metavar="S",
                    help="simulated seconds (default 10)")
    sr.add_argument("--lockstep", action="store_true",
                    help="deterministic: the simulator waits for the controller each control period")
    sr.add_argument("--out", metavar="DIR", default=None,
                    help="output directory (created; default runs/<date-time>-<preset>)")
    sr.add_argument("--real-time-factor", type=float, default=1.0, metavar="R",
                    help="simulated seconds per wall second in real-time mode (default 1)")
    sr.add_argument("--run-up", type=float, default=1.0, metavar="S",
                    help="start at rest and run up to speed in S simulated seconds (default 1; 0 = start at speed)")
    sr.add_argument("--domain-id", type=int, default=None, metavar="N",
                    help="ROS_DOMAIN_ID for the nodes (default: the environment's)")
    sr.add_argument("--allow-unstable", action="store_true",
                    help="run even when the linearised loop is unstable")
    sr.add_argument("--no-record", action="store_true",
                    help="do not record the topics to OUT/bag (rosbag2 MCAP, docs/RECORDING.md)")
    sr.add_argument("--rerun", choices=("spawn", "connect", "save", "serve", "off"), default="save",
                    help="stream to Rerun: save OUT/twin.rrd (default), serve on 127.0.0.1:9876, connect to a "
                         "viewer, spawn one, or off")

    sp_replay = sub.add_parser("replay", help="republish a recorded bag with its original timing and /clock",
                               description="Publish every message of a rosbag2 bag (OUT/bag of a run) with the "
                                           "recorded timing, scaled by --rate; /clock included.")
    sp_replay.add_argument("bag", help="bag directory")
    sp_replay.add_argument("--rate", type=float, default=1.0, metavar="R", help="speed factor (default 1)")
    sp_replay.add_argument("--topics", nargs="+", metavar="TOPIC", help="replay only these topics")
    sp_replay.add_argument("--loop", action="store_true", help="start over at the end, until interrupted")
    sp_replay.add_argument("--wait", type=float, default=5.0, metavar="S",
                           help="wait up to S s for a subscriber on every topic before starting (default 5)")
    sp_replay.add_argument("--domain-id", type=int, default=None, metavar="N", help="ROS_DOMAIN_ID to publish on")

    sp_rr = sub.add_parser("to-rerun", help="convert a recorded bag into a Rerun recording (.rrd)",
                           description="Write the Rerun recording of a bag: the entities and layout of a live run.")
    sp_rr.add_argument("bag", help="bag directory")
    sp_rr.add_argument("--out", metavar="FILE", default=None, help="the .rrd to write (default BAG.rrd)")

    sb = sub.add_parser("bifurcation", help="continuation sweep of a dimensionless group: diagram and data",
                        description="Sweep one group of MODEL.md §2 on a preset's rig (continuous PD law, each "
                                    "point continued from the previous one), label every point (periodic-n, "
                                    "quasi-periodic, chaotic, unbounded) and draw r/c0 of the Poincaré points.")
    add_param_args(sb)
    cli_bifurcation.add_args(sb)

    so = sub.add_parser("orbit", help="one point: time series, orbit, Poincaré map and spectrum in one PNG",
                        description="Integrate a preset (continuous PD law) past its transient and draw it, "
                                    "titled with its reference label.")
    add_param_args(so)
    cli_orbit.add_args(so)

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
        if args.command == "replay":
            return cli_replay.run(args.bag, args.rate, args.topics, args.loop, args.wait, args.domain_id)
        if args.command == "to-rerun":
            return cli_to_rerun.run(args.bag, args.out)
        p, source = params_from_args(args)
        if args.command == "params":
            return cli_params.run(p, source, args.json, args.ros_params)
        if args.command == "run":
            if not (args.duration > 0):
                raise ParameterError(f"--duration: expected a positive number of seconds, got {args.duration}")
            if not (0.01 <= args.real_time_factor <= 100):
                raise ParameterError(f"--real-time-factor: accepted 0.01 to 100, got {args.real_time_factor}")
            if args.run_up < 0:
                raise ParameterError(f"--run-up: expected >= 0 s, got {args.run_up}")
            if args.domain_id is not None and not (0 <= args.domain_id <= 232):
                raise ParameterError(f"--domain-id: accepted 0 to 232, got {args.domain_id}")
            label = Path(args.config).stem if args.config else (args.preset or "default")
            out = Path(args.out) if args.out else Path("runs") / f"{time.strftime('%Y%m%d-%H%M%S')}-{label}"
            return cli_run.run(p, source, args.duration, args.lockstep, out, args.real_time_factor, args.run_up,
                               args.allow_unstable, args.domain_id, record=not args.no_record, rerun=args.rerun,
                               config=args.config)
        if args.command == "bifurcation":
            return cli_bifurcation.run(p, source, args)
        if args.command == "orbit":
            return cli_orbit.run(p, source, args)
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

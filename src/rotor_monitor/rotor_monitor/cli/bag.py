"""Check a rosbag2 MCAP bag, or rewrite a readable copy of a damaged one.

  rotor-twin bag check BAG                report each MCAP file; exit 1 when one is damaged
  rotor-twin bag recover BAG [--out DIR]  rewrite everything up to the last complete chunk
                                          as a new bag (default BAG_recovered next to it)

A bag whose recorder was killed (SIGKILL, power loss) ends without its summary, possibly in the
middle of a chunk; every chunk before is complete and checksummed.  Schemas, channels (QoS,
type hashes), metadata records, custom_data (plus recovered_from) and all message times are
carried over; nothing in it is specific to the twin (docs/RECORDING.md, "Crashes and
recovery").  Exit codes: 0 good (check) or written (recover), 1 damaged (check), 2 bad input.
"""

from __future__ import annotations

import argparse

from rotor_sim.model.params import ParameterError

from rotor_monitor.record.bag_recovery import bag_files, recover_bag, scan_mcap
from rotor_monitor.record.bag_writer import BagExistsError


def add_args(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="bag_command", required=True, metavar="ACTION")
    check = sub.add_parser("check", help="report each MCAP file of the bag; exit 1 when one is damaged",
                           description="Scan every MCAP file of a bag (every chunk against its checksum) and "
                                       "say whether it is complete, or what can be recovered.")
    check.add_argument("bag", metavar="BAG", help="bag directory (or a single .mcap file)")
    rec = sub.add_parser("recover", help="rewrite the readable part of a damaged bag as a new bag",
                         description="Rewrite everything up to the last complete chunk of a truncated or damaged "
                                     "bag as a new, finished bag.")
    rec.add_argument("bag", metavar="BAG", help="bag directory (or a single .mcap file)")
    rec.add_argument("--out", metavar="DIR", default=None,
                     help="directory of the rewritten bag (default BAG_recovered; never overwritten)")


def check(bag: str) -> int:
    """Print the report of each file; 0 when all are complete, 1 when one is damaged."""
    scans = [scan_mcap(f) for f in bag_files(bag)]
    for s in scans:
        print(s.describe())
    return 0 if all(s.complete for s in scans) else 1


def recover(bag: str, out: str | None = None) -> int:
    """Print the report, rewrite the readable part; 0 when the new bag is written."""
    for f in bag_files(bag):
        print(scan_mcap(f).describe())
    try:
        rep = recover_bag(bag, out)
    except BagExistsError as exc:
        raise ParameterError(f"{'--out ' if out else ''}{exc} (choose another --out)") from None
    print(f"wrote {rep.target}: {rep.messages} messages")
    return 0


def run(args: argparse.Namespace) -> int:
    try:
        if args.bag_command == "check":
            return check(args.bag)
        return recover(args.bag, args.out)
    except OSError as exc:  # a file that cannot be read, a directory that cannot be written
        raise ParameterError(f"{exc.filename or args.bag}: {exc.strerror or exc}") from None

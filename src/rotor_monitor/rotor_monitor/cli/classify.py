"""Classify the motion in a recorded orbit.

Classify a recorded orbit (CSV, NPZ or an MCAP bag) as periodic-n, quasi-periodic,
chaotic, transient or unbounded, per sliding window and for the whole series
(docs/CLASSIFIER.md).  The same command is `rotor-monitor classify FILE` and
`rotor-twin classify FILE`.

Exit codes: 0 classified, 2 bad input (unreadable or invalid file, bad option).
"""

from __future__ import annotations

import argparse
import json
import math
import sys

from rotor_sim.model.params import ParameterError
from rotor_sim.ros.topics import DISPLACEMENT, SHAFT, VELOCITY

from rotor_monitor.cli.common import add_command, invoke, json_safe, require_positive
from rotor_monitor.motion.classifier import HOP_REV, WINDOW_REV, Verdict, classify_series
from rotor_monitor.motion.series import SeriesError
from rotor_monitor.motion.series_files import load_series
from rotor_monitor.motion.window_vote import class_name

EPILOG = (f"FILE: CSV with a header 't,x,y[,phase]' (SI units; optional columns omega, vx, vy); NPZ with arrays t, "
          f"x, y and optional phase (rad per sample), omega (rad/s), vx, vy, air_gap_m; or an MCAP bag (file or "
          f"rosbag2 directory) with {DISPLACEMENT} and optionally {SHAFT} and {VELOCITY}. Without a phase or omega "
          f"the forcing period is unknown: windows are then counted in periods of the dominant frequency, and so is "
          f"the period n.")


def add_args(sc: argparse.ArgumentParser) -> None:
    sc.add_argument("file", metavar="FILE", help="CSV, NPZ or MCAP file (or a rosbag2 directory)")
    sc.add_argument("--json", action="store_true", help="print JSON: {class, period, windows: [...], ...}")
    sc.add_argument("--window", type=float, default=WINDOW_REV, metavar="N",
                    help=f"window length in revolutions (default {WINDOW_REV})")
    sc.add_argument("--hop", type=float, default=HOP_REV, metavar="H",
                    help=f"hop between windows in revolutions (default {HOP_REV})")
    sc.add_argument("--air-gap", type=float, default=None, metavar="M",
                    help="air gap c0 in m: adds the rub fraction (share of samples with r/c0 > 1)")
    sc.add_argument("--section-phase", type=float, default=0.0, metavar="RAD",
                    help="shaft phase of the Poincaré section (default 0)")


def build_parser() -> argparse.ArgumentParser:
    """``rotor-monitor``: this command alone."""
    ap = argparse.ArgumentParser(prog="rotor-monitor", description="Offline tools of the rotor twin's monitor.")
    sub = ap.add_subparsers(dest="command", required=True, metavar="COMMAND")
    add_command(sub, "classify", sys.modules[__name__])
    return ap


def _fmt(v, spec: str) -> str:
    return "-" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def summary(path: str, n_samples: int, v: Verdict) -> str:
    """The human-readable report of a verdict."""
    cls = class_name(v.cls, v.period)
    unit = "revolutions" if v.forced else "dominant periods"
    lines = [
        f"# {path}: {n_samples} samples, "
        f"{'shaft phase known' if v.forced else 'no shaft phase (forcing period unknown)'}",
        f"class            {cls}",
        f"confidence       {v.confidence:.2f}",
        f"why              {v.reason}",
        f"rub fraction     {_fmt(v.rub_fraction, '.4f')}" + ("" if v.rub_fraction is not None else
                                                            "  (give --air-gap)"),
        f"windows          {len(v.windows)} of {v.window_rev:g} {unit}, hop {v.hop_rev:g}; "
        f"{v.skipped_transient} leading transient skipped",
        "",
        f"{'t0 s':>9} {'t1 s':>9}  {'class':<15} {'conf':>4} {'clusters':>8} {'return':>7} {'K':>5} "
        f"{'broadband':>9} {'rub':>6}  peaks",
    ]
    for w in v.windows:
        e = w.evidence
        name = class_name(w.cls, w.period)
        peaks = " ".join(f"{p.label}" for p in e.spectrum.peaks[:4])
        lines.append(f"{w.t_start:9.3f} {w.t_end:9.3f}  {name:<15} {w.confidence:4.2f} {e.cluster_count:8d} "
                     f"{_fmt(e.return_distance, '7.3f')} {_fmt(e.zero_one_K, '5.2f')} {e.broadband:9.2e} "
                     f"{_fmt(e.rub_fraction, '6.3f')}  {peaks}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    for name in ("window", "hop", "air_gap"):
        require_positive(f"--{name.replace('_', '-')}", getattr(args, name))
    if not math.isfinite(args.section_phase):
        raise ParameterError(f"--section-phase: expected a finite angle in rad, got {args.section_phase!r}")
    series = load_series(args.file, air_gap_m=args.air_gap)
    try:
        v = classify_series(series, args.window, args.hop, args.section_phase)
    except SeriesError as exc:
        raise SeriesError(f"{args.file}: {exc}") from None
    if args.json:
        doc = {"file": str(args.file), "n_samples": len(series), **v.to_dict()}
        print(json.dumps(json_safe(doc)))
    else:
        print(summary(str(args.file), len(series), v))
    return 0


def main(argv: list[str] | None = None) -> int:
    """The ``rotor-monitor`` entry point."""
    return invoke(build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())

"""Waterfall: spectra over a swept parameter or over the spin speed of a recorded run.

With --param, every point of a continuation sweep of that group (as rotor-twin bifurcation, one
direction) settles, and the spectrum of --revs whole revolutions of its steady state is taken.
With --bag, a recorded run-up or coast-down (rotor-twin run --run-up S, or the simulator's
speed_ramp_rad_s2; also a CSV/NPZ series as rotor-twin classify reads) is cut into windows of
--window seconds every --hop, each spectrum against the window's mean spin speed.  Spectra are
of the whirl x + i y (forward and backward).  Writes into --out DIR: <stem>.png (the colour
map with the order lines), <stem>.csv (the amplitudes at the orders 1/6X ... 5X and -1/2X ... -3X,
the largest non-synchronous line, the components of every spectrum), <stem>.npz (every
spectrum), <stem>-components.md (the table of components per interval, also printed), and
with --bag <stem>.rrd (the waterfall in Rerun).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from rotor_sim.model.params import ParameterError
from rotor_sim.ros.topics import SHAFT

from rotor_monitor.cli.bifurcation import parse_sets
from rotor_monitor.cli.common import add_param_args, out_dir, params_from_args, run_label, with_ext
from rotor_monitor.cli.progress import TerminalProgress
from rotor_monitor.sweeps.bifurcation import SWEEPABLE, group_name


def add_args(sp: argparse.ArgumentParser) -> None:
    add_param_args(sp)
    src = sp.add_mutually_exclusive_group(required=True)
    src.add_argument("--param", metavar="NAME",
                     help=f"group to sweep: {', '.join(SWEEPABLE)} (kp = p, kd = d), or an SI parameter "
                          "section.field (e.g. motor.field_current_a); needs --range and --points")
    src.add_argument("--bag", metavar="BAG",
                     help="a recorded run (rosbag2 directory or .mcap; or a CSV/NPZ series with omega or phase)")
    sp.add_argument("--range", nargs=2, type=float, metavar=("A", "B"), help="with --param: from A to B")
    sp.add_argument("--points", type=int, metavar="N", help="with --param: number of values (>= 2)")
    sp.add_argument("--sweep", choices=("up", "down"), default="up",
                    help="with --param: direction, each point continued from the previous one (default up)")
    sp.add_argument("--set", action="append", default=[], metavar="GROUP=VALUE",
                    help="with --param: hold a group at a value on top of the preset (repeatable)")
    sp.add_argument("--transient", type=int, default=200, metavar="REV",
                    help="with --param: revolutions discarded after each step (default 200; 500 at the start)")
    sp.add_argument("--record", type=int, default=200, metavar="REV",
                    help="with --param: revolutions of each point's reference label (default 200)")
    sp.add_argument("--revs", type=int, default=120, metavar="REV",
                    help="with --param: revolutions of each spectrum (default 120: every order p/q, q <= 6, on a bin)")
    sp.add_argument("--samples-per-rev", type=int, default=40, metavar="N",
                    help="with --param: samples per revolution (default 40: orders up to 20X); divides 400")
    sp.add_argument("--window", type=float, default=0.5, metavar="S", help="with --bag: window length (default 0.5 s)")
    sp.add_argument("--hop", type=float, default=0.1, metavar="S",
                    help="with --bag: hop between windows (default 0.1 s)")
    sp.add_argument("--min-revs", type=float, default=4.0, metavar="N",
                    help="with --bag: windows holding fewer shaft revolutions are left out (default 4)")
    sp.add_argument("--out", metavar="DIR", default="waterfall", help="directory of the outputs (default ./waterfall)")
    sp.add_argument("--name", metavar="STEM", default=None,
                    help="file name stem (default waterfall-<preset>-<param>, or waterfall-<bag name>)")
    sp.add_argument("--no-progress", action="store_true", help="no progress bar (drawn only on a terminal)")


def _require(cond: bool, msg: str) -> None:
    if not cond:
        raise ParameterError(msg)


def run(args: argparse.Namespace) -> int:
    from rotor_monitor.sweeps.waterfall import component_table, table_markdown
    from rotor_monitor.sweeps.waterfall_figure import waterfall_figure

    t0 = time.time()
    if args.param is not None:
        wf, stem_name, title = _from_sweep(args)
    else:
        wf, stem_name, title = _from_bag(args)
    out = out_dir(args.out)
    stem = out / (args.name or stem_name)
    waterfall_figure(wf, with_ext(stem, ".png"), title)
    wf.to_csv(with_ext(stem, ".csv"))
    wf.to_npz(with_ext(stem, ".npz"))
    table = table_markdown(wf, component_table(wf))
    (out / f"{stem.name}-components.md").write_text(table)
    written = [".png", ".csv", ".npz", "-components.md"]
    if wf.times_s is not None:
        from rotor_monitor.viz.waterfall_view import save_waterfall_rrd

        save_waterfall_rrd(wf, with_ext(stem, ".rrd"))
        written.append(".rrd")
    print(f"# waterfall: {title.splitlines()[0]}, {len(wf.axis)} spectra, {time.time() - t0:.1f} s")
    print(table, end="")
    print(f"wrote {stem}{written[0]}, " + ", ".join(written[1:]))
    return 0


def _from_sweep(args: argparse.Namespace):
    from rotor_monitor.sweeps.waterfall_sources import planned_sweep_revolutions, sweep_waterfall

    p, source = params_from_args(args)
    _require(args.range is not None and args.points is not None, "--param: needs --range A B and --points N")
    _require(args.points >= 2, f"--points: expected at least 2, got {args.points}")
    _require(args.transient >= 0, f"--transient: expected >= 0, got {args.transient}")
    _require(args.record >= 20, f"--record: expected at least 20 revolutions, got {args.record}")
    _require(args.revs >= 8, f"--revs: expected at least 8 revolutions, got {args.revs}")
    _require(args.samples_per_rev >= 4 and 400 % args.samples_per_rev == 0,
             f"--samples-per-rev: expected a divisor of 400 of at least 4, got {args.samples_per_rev}")
    a, b = args.range
    _require(math.isfinite(a) and math.isfinite(b), f"--range: expected two finite numbers A B, got {a} {b}")
    g = group_name(args.param)
    fixed = parse_sets(args.set)
    values = np.linspace(min(a, b), max(a, b), args.points)
    label = run_label(args)
    if p.rotor.spin_speed_rad_s <= 0 and g not in ("Omega", "sigma"):
        raise ParameterError("rotor.spin_speed_rad_s: a waterfall over a parameter needs a turning shaft")
    total = planned_sweep_revolutions(args.points, args.transient, args.record, args.revs)
    with TerminalProgress(total, f"waterfall {g}", "simulated revolutions", enabled=not args.no_progress) as bar:
        wf = sweep_waterfall(g, values, p, args.sweep, fixed, n_transient=args.transient, n_record=args.record,
                             n_rev=args.revs, samples_per_rev=args.samples_per_rev, preset_name=label,
                             progress=bar if bar.active else None)
    extra = "".join(f", {k}={v:g}" for k, v in fixed.items())
    title = (f"{label} ({p.controller.mode}{extra}): {g} from {values[0]:g} to {values[-1]:g}, {args.points} points, "
             f"sweep {args.sweep}\nsteady-state spectra of {args.revs} revolutions after "
             f"{args.transient} + {args.record}; source {source}")
    return wf, f"waterfall-{label}-{g}", title


def _from_bag(args: argparse.Namespace):
    from pathlib import Path

    from rotor_monitor.motion.series import SeriesError
    from rotor_monitor.motion.series_files import load_series
    from rotor_monitor.sweeps.waterfall_sources import run_waterfall

    for name in ("window", "hop", "min_revs"):
        v = getattr(args, name)
        _require(math.isfinite(v) and v > 0, f"--{name.replace('_', '-')}: expected a positive number, got {v}")
    try:
        series = load_series(args.bag)
    except SeriesError as exc:
        raise ParameterError(f"--bag: {exc}") from None
    _require(series.phase is not None, f"--bag: {args.bag} has no shaft phase (the {SHAFT} topic, or a phase "
                                       "or omega column): a waterfall needs the spin speed")
    gap = series.air_gap_m if series.air_gap_m else params_from_args(args)[0].amb.air_gap_m
    omega = np.gradient(series.phase, series.t)  # the spin speed of every sample [rad/s]
    wf = run_waterfall(series.t, series.x, series.y, omega, args.window, args.hop, gap, args.min_revs)
    bag = Path(args.bag).resolve()
    name = bag.parent.name if bag.name == "bag" else bag.stem  # a run's bag/ is named after its run
    w = wf.axis
    title = (f"{args.bag}: spin speed {w.min():.4g} to {w.max():.4g} rad/s\nshort-time spectra of {args.window:g} s "
             f"every {args.hop:g} s, {len(w)} windows")
    return wf, f"waterfall-{name}", title

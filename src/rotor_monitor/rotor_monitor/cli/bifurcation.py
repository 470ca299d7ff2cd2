"""Continuation sweep of a dimensionless group: diagram and data.

Sweep one group of MODEL.md §2 on a preset's rig (continuous PD law, each point continued from
the previous one), label every point (periodic-n, quasi-periodic, chaotic, transient, unbounded)
and draw r/c0 of the Poincaré points.  Writes three files into the directory --out DIR:
bifurcation-<preset>-<param>.png (the diagram; --name sets the stem), .npz (everything,
including the section points and the labels) and .csv (one row per point and direction); with
--classes window a fourth, <stem>-window-classes.csv (the window classifier's class of every
point, one column per direction).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from rotor_sim.model.params import ParameterError

from rotor_monitor.cli.common import add_param_args, check_revolutions, out_dir, params_from_args, run_label, with_ext
from rotor_monitor.cli.progress import TerminalProgress
from rotor_monitor.sweeps.bifurcation import SWEEPABLE, group_name, planned_revolutions, sweep


def add_args(sp: argparse.ArgumentParser) -> None:
    add_param_args(sp)
    sp.add_argument("--param", required=True, metavar="NAME",
                    help=f"group to sweep: {', '.join(SWEEPABLE)} (kp = p, kd = d), or a real-valued SI parameter "
                         "section.field of docs/PARAMETERS.md (e.g. motor.field_current_a)")
    sp.add_argument("--range", nargs=2, type=float, required=True, metavar=("A", "B"), help="from A to B")
    sp.add_argument("--points", type=int, required=True, metavar="N", help="number of values (>= 2)")
    sp.add_argument("--sweep", choices=("up", "down", "both"), default="both",
                    help="direction(s), each point continued from the previous one (default both)")
    sp.add_argument("--out", metavar="DIR", default="bifurcation",
                    help="directory the .png, .npz and .csv are written into (created; default ./bifurcation)")
    sp.add_argument("--name", metavar="STEM", default=None,
                    help="file name stem of the outputs (default bifurcation-<preset>-<param>)")
    sp.add_argument("--set", action="append", default=[], metavar="GROUP=VALUE",
                    help="hold a group at a value on top of the preset (repeatable), e.g. --set mu_r=0.05")
    sp.add_argument("--transient", type=int, default=200, metavar="REV",
                    help="revolutions discarded after each parameter step (default 200; 500 at a branch start)")
    sp.add_argument("--record", type=int, default=1000, metavar="REV",
                    help="revolutions recorded per point for the section and the Lyapunov exponent (default 1000)")
    sp.add_argument("--dense", type=int, default=50, metavar="REV",
                    help="revolutions checked at every step for contact (default 50)")
    sp.add_argument("--keep", type=int, default=200, metavar="REV", help="section points drawn per point (default 200)")
    sp.add_argument("--steps-per-rev", type=int, default=400, metavar="N", help="RK4 steps per revolution (400)")
    sp.add_argument("--classes", choices=("reference", "window"), default="reference",
                    help="colour by the reference labels (default) or by the sliding-window classifier")
    sp.add_argument("--no-progress", action="store_true",
                    help="no progress bar (there is one on stderr only when it is a terminal)")


def parse_sets(items: list[str]) -> dict[str, float]:
    out = {}
    for it in items:
        name, eq, val = it.partition("=")
        if not eq:
            raise ParameterError(f"--set: expected GROUP=VALUE, got {it!r}")
        try:
            group = group_name(name.strip())
        except ParameterError as exc:  # it speaks of --param: say --set
            raise ParameterError(str(exc).replace("--param:", f"--set {it!r}:", 1)) from None
        try:
            out[group] = float(val)
        except ValueError:
            raise ParameterError(f"--set {name}: {val!r} is not a number") from None
    return out


def run(args: argparse.Namespace) -> int:
    p, source = params_from_args(args)
    if args.points < 2:
        raise ParameterError(f"--points: expected at least 2, got {args.points}")
    check_revolutions(args, ("transient", "dense", "keep"))
    g = group_name(args.param)
    fixed = parse_sets(args.set)
    a, b = args.range
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ParameterError(f"--range: expected two finite numbers A B, got {a} {b}")
    values = np.linspace(min(a, b), max(a, b), args.points)
    label = run_label(args)
    from rotor_monitor.sweeps import figures as plots  # matplotlib: only when drawing
    from rotor_monitor.sweeps import window_classes

    out = out_dir(args.out)  # created before the sweep, not refused after it
    t0 = time.time()
    n_branch = 2 if args.sweep == "both" else 1
    with _bar(args, planned_revolutions(args.points, n_branch, args.transient, args.record, args.dense),
              f"sweep {g}") as bar:
        res = sweep(g, values, p, args.sweep, fixed, n_transient=args.transient, n_record=args.record,
                    n_dense=args.dense, n_keep=args.keep, steps_per_rev=args.steps_per_rev, preset_name=label,
                    progress=bar if bar.active else False)
    names = None
    if args.classes == "window":
        with _bar(args, n_branch * args.points, "window classes", "points") as bar:
            names = window_classes.sweep_window_classes(res, p, progress=bar.update if bar.active else None)
    stem = out / (args.name or f"bifurcation-{label}-{g}")
    extra = "".join(f", {k}={v:g}" for k, v in fixed.items())
    title = (f"{label} ({p.controller.mode}{extra}): {g} from {values[0]:g} to {values[-1]:g}, {args.points} points, "
             f"sweep {args.sweep}\nclasses: {args.classes}; {args.transient} + {args.record} revolutions per point, "
             f"last {min(args.keep, args.record)} drawn")
    plots.bifurcation_figure(res, with_ext(stem, ".png"), title, names)
    res.to_npz(with_ext(stem, ".npz"))
    res.to_csv(with_ext(stem, ".csv"))
    if names is not None:
        np.savetxt(str(stem) + "-window-classes.csv", names.T, fmt="%s", delimiter=",",
                   header=",".join(res.directions))
    print(f"# bifurcation sweep of {g} on {source} ({p.controller.mode}), {time.time() - t0:.1f} s")
    for bi, d in enumerate(res.directions):
        counts: dict[str, int] = {}
        for lab in res.labels[bi]:
            counts[lab.name] = counts.get(lab.name, 0) + 1
        rub = sum(lab.rub for lab in res.labels[bi])
        print(f"{d:5s}: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) + f"; rub at {rub} points")
    print(f"wrote {stem}.png, .npz, .csv" + (", -window-classes.csv" if names is not None else ""))
    return 0


def _bar(args: argparse.Namespace, total: float, desc: str, what: str = "simulated revolutions") -> TerminalProgress:
    """A progress bar on a terminal unless --no-progress (then one that draws nothing)."""
    return TerminalProgress(total, desc, what, enabled=not args.no_progress)

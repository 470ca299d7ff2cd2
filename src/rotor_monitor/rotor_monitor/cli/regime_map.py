"""Regime map over two dimensionless groups: class, period, λ and peak r/c0 (figure and data).

Label every point of an N × M grid of two groups of MODEL.md §2 on a preset's rig (continuous PD
law, each point from rest): periodic-n, quasi-periodic, chaotic, transient or unbounded, with the
period, the largest Lyapunov exponent λ and the peak r/c0.  The points run on all local cores by
default (a process pool, no Dask needed), or on an existing Dask distributed cluster with
--scheduler tcp://HOST:PORT (docs/SCALING.md), in batches of about a second of work each.
Writes into --out DIR: map-<preset>-<x>-<y>.png (class map and λ map; --name sets the stem),
.npz (every array, (M, N): rows are y values), .csv (one row per point) and .checkpoint.jsonl
(the finished points: an interrupted map resumes where it stopped when run again).
"""

from __future__ import annotations

import argparse
import sys

from rotor_sim.model.params import ParameterError

from rotor_monitor.cli.bifurcation import parse_sets
from rotor_monitor.cli.common import add_param_args, check_revolutions, out_dir, params_from_args, run_label, with_ext
from rotor_monitor.cli.progress import TerminalProgress
from rotor_monitor.sweeps.bifurcation import SWEEPABLE
from rotor_monitor.sweeps.regime_map import Checkpoint, axis_values, compute_map, make_spec


def add_args(sp: argparse.ArgumentParser) -> None:
    add_param_args(sp)
    groups = f"{', '.join(SWEEPABLE)} (kp = p, kd = d)"
    sp.add_argument(
        "--x",
        nargs=4,
        required=True,
        metavar=("NAME", "A", "B", "N"),
        help=f"x axis: N values of group NAME from A to B; groups: {groups}",
    )
    sp.add_argument(
        "--y",
        nargs=4,
        required=True,
        metavar=("NAME", "A", "B", "M"),
        help="y axis: M values of group NAME from A to B",
    )
    sp.add_argument(
        "--out",
        metavar="DIR",
        required=True,
        help="directory the .png, .npz, .csv and the checkpoint are written into (created)",
    )
    sp.add_argument("--name", metavar="STEM", default=None, help="file name stem (default map-<preset>-<x>-<y>)")
    sp.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="GROUP=VALUE",
        help="hold a group at a value on top of the preset (repeatable), e.g. --set f=0.5",
    )
    sp.add_argument(
        "--scheduler",
        default="local",
        metavar="local|tcp://HOST:PORT",
        help="local (default: a process pool on this machine) or the address of a running Dask "
        "scheduler (dask scheduler; dask worker tcp://HOST:PORT)",
    )
    sp.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="K",
        help="local: processes (default one per core; 1 runs in this process); with a Dask "
        "scheduler: wait until K workers have joined (default 1)",
    )
    sp.add_argument(
        "--batch",
        type=int,
        default=None,
        metavar="POINTS",
        help="points per task (default: chosen so that a task is about 1 s of work)",
    )
    sp.add_argument(
        "--timeout",
        type=float,
        default=10.0,
        metavar="S",
        help="seconds to wait for the Dask scheduler and its workers (default 10)",
    )
    sp.add_argument(
        "--transient",
        type=int,
        default=500,
        metavar="REV",
        help="revolutions discarded from rest at each point (default 500)",
    )
    sp.add_argument(
        "--record",
        type=int,
        default=1000,
        metavar="REV",
        help="revolutions recorded per point for the section and the Lyapunov exponent (default 1000; "
        "a transient point is run on up to 4 records)",
    )
    sp.add_argument(
        "--dense",
        type=int,
        default=50,
        metavar="REV",
        help="revolutions checked at every step for contact (default 50)",
    )
    sp.add_argument("--steps-per-rev", type=int, default=400, metavar="N", help="RK4 steps per revolution (400)")
    sp.add_argument(
        "--no-progress", action="store_true", help="no progress bar (there is one on stderr only when it is a terminal)"
    )


def _axis(flag: str, items: list[str]):
    name, a, b, n = items
    try:
        lo, hi = float(a), float(b)
    except ValueError:
        raise ParameterError(f"{flag} {name}: A and B must be numbers, got {a!r} {b!r}") from None
    try:
        count = int(n)
    except ValueError:
        raise ParameterError(f"{flag} {name}: N: expected a whole number >= 1, got {n!r}") from None
    return axis_values(flag, name, lo, hi, count)


def _check(args: argparse.Namespace) -> None:
    check_revolutions(args)
    if args.batch is not None and args.batch < 1:
        raise ParameterError(f"--batch: expected at least 1 point, got {args.batch}")
    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers: expected at least 1, got {args.workers}")
    if not args.timeout > 0:
        raise ParameterError(f"--timeout: expected a positive number of seconds, got {args.timeout}")


def run(args: argparse.Namespace) -> int:
    p, source = params_from_args(args)
    _check(args)
    x, y = _axis("--x", args.x), _axis("--y", args.y)
    label = run_label(args)
    spec = make_spec(
        p,
        x,
        y,
        parse_sets(args.set),
        n_transient=args.transient,
        n_record=args.record,
        n_dense=args.dense,
        steps_per_rev=args.steps_per_rev,
        preset=label,
    )
    from rotor_monitor.sweeps.map_cluster import executor

    out = out_dir(args.out)  # created before the work, not refused after it
    stem = out / (args.name or f"map-{label}-{spec.x}-{spec.y}")
    checkpoint = Checkpoint(str(stem) + ".checkpoint.jsonl", spec)
    ex = executor(args.scheduler, args.workers, args.timeout)  # a bad scheduler is refused now
    try:
        with TerminalProgress(spec.n_points, f"map {spec.x} × {spec.y}", "points", enabled=not args.no_progress) as bar:
            result, st = compute_map(spec, ex, checkpoint, args.batch, progress=bar.update)
        ex.close()
        _write(args, p, source, spec, result, st, stem, ex.name)
    except KeyboardInterrupt:
        ex.close(wait=False)
        print(
            f"rotor-twin map: interrupted; the finished points are in {checkpoint.path}: run the same command "
            "again to resume",
            file=sys.stderr,
        )
        return 130
    finally:
        ex.close()
    return 0


def _write(args, p, source, spec, result, st, stem, where: str) -> None:
    """The figure, the NPZ and the CSV, and the summary on stdout."""
    from rotor_monitor.sweeps import figures as plots  # matplotlib: only when drawing

    ny, nx = spec.shape
    extra = "".join(f", {k}={v:g}" for k, v in spec.fixed.items())
    title = (
        f"{spec.preset} ({p.controller.mode}{extra}): {spec.x} × {spec.y}, {nx} × {ny} points from rest; "
        f"{args.transient} + {args.record} revolutions per point"
    )
    plots.map_figure(result, with_ext(stem, ".png"), title)
    result.to_npz(with_ext(stem, ".npz"))
    result.to_csv(with_ext(stem, ".csv"))
    print(
        f"# regime map of {spec.x} × {spec.y} on {source} ({p.controller.mode}): {nx} × {ny} points, "
        f"{st.computed} computed, {st.resumed} from the checkpoint"
    )
    if st.computed:
        mean = st.compute_seconds / st.tasks
        print(
            f"# on {where}: {st.wall_seconds:.1f} s, {st.points_per_second:.2f} points/s, {st.tasks} tasks "
            f"of {st.batch_text} points, {mean:.2f} s each on average, "
            f"overhead {100 * st.overhead_share:.0f} %"
        )
    print(
        ", ".join(f"{k} {v}" for k, v in sorted(result.counts().items()))
        + f"; rub at {int(result.arrays['rub'].sum())} points"
    )
    print(f"wrote {stem}.png, .npz, .csv (checkpoint {stem.name}.checkpoint.jsonl)")

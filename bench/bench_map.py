#!/usr/bin/env python3
"""Points per second of ``rotor-twin map``: in this process, on the local default (a process pool
on all cores), and on a Dask distributed cluster of 1 and of 2 workers on 127.0.0.1 (issue 17).

    .venv/bin/python bench/bench_map.py [--nx 12] [--ny 8] [--preset off]

The map: σ from -0.3 to 0.3 by μ_r from 0 to 0.2 on the preset's rig with the command's default
revolutions (500 from rest, 1,000 recorded with the Lyapunov copy, 50 checked densely; 400 RK4
steps per revolution) and its default batching (a timed round of one point per slot, then
batches of about 1 s of work).  Each Dask run starts a fresh ``dask scheduler`` and fresh
``dask worker --nthreads 1`` processes from this environment (no dashboards, free ports),
waits for the workers to join, and stops them afterwards; kernel compilation in the workers is
part of the measured time, as it is for a user.  Every run's arrays are checked identical to the
first run's.

Per run: points per second (points / time from the first task submitted to the last result),
the mean compute seconds of a task, the compilation seconds summed over the slots, and the
overhead share: 1 - (seconds spent labelling points, summed over tasks) / (wall time x slots),
i.e. compilation, scheduling, transfer and idle slots.  The load average (os.getloadavg) is
printed before and after each run: the machine is shared.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--nx", type=int, default=12, help="σ values (default 12)")
    ap.add_argument("--ny", type=int, default=8, help="μ_r values (default 8)")
    ap.add_argument("--preset", default="off", help="rig and controller (default off: coils off)")
    ap.add_argument(
        "--runs",
        default="serial,local,dask1,dask2",
        help="comma-separated runs among serial, local, dask1, dask2 (default all)",
    )
    return ap.parse_args(argv)


def one_run(spec, make_executor):
    from rotor_monitor.sweeps.regime_map import compute_map

    load0 = os.getloadavg()[0]
    ex = make_executor()
    try:
        res, st = compute_map(spec, ex)
    finally:
        ex.close()
    return res, st, ex.name, load0, os.getloadavg()[0]


def main(argv=None) -> int:
    a = parse_args(argv)
    from rotor_monitor.sweeps.map_cluster import DaskCluster, InProcess, LocalPool
    from rotor_monitor.sweeps.regime_map import axis_values, make_spec
    from rotor_monitor.testing.dask_cluster import local_dask_cluster
    from rotor_sim.model.presets import preset

    spec = make_spec(
        preset(a.preset),
        axis_values("--x", "sigma", -0.3, 0.3, a.nx),
        axis_values("--y", "mu_r", 0.0, 0.2, a.ny),
        preset=a.preset,
    )
    print(
        f"# regime map σ x μ_r, {a.nx} x {a.ny} = {spec.n_points} points, preset {a.preset}, "
        f"{spec.n_transient} + {spec.n_record} + {spec.n_dense} revolutions per point; {os.cpu_count()} cores"
    )
    rows, first, ok = [], None, True
    with tempfile.TemporaryDirectory(prefix="bench-map-") as tmpd:
        tmp = Path(tmpd)
        for run in a.runs.split(","):
            if run == "serial":
                label, make = "this process (--workers 1)", InProcess
                res, st, name, l0, l1 = one_run(spec, make)
            elif run == "local":
                label, make = "local default (process pool)", LocalPool
                res, st, name, l0, l1 = one_run(spec, make)
            elif run in ("dask1", "dask2"):
                n = int(run[-1])
                label = f"Dask, {n} worker{'s' if n > 1 else ''} on 127.0.0.1"
                with local_dask_cluster(n, tmp / f"cluster-{n}") as address:
                    res, st, name, l0, l1 = one_run(spec, lambda: DaskCluster(address, n, timeout=60))  # noqa: B023
            else:
                raise SystemExit(f"--runs: unknown run {run!r}")
            if first is None:
                first = res
            same = all(
                np.array_equal(first.arrays[k], res.arrays[k], equal_nan=res.arrays[k].dtype.kind == "f")
                for k in res.arrays
            )
            later = [t for t in st.task_seconds[st.first_round :] if not np.isnan(t)]
            long_share = sum(t >= 1.0 for t in later) / len(later) if later else float("nan")
            rows.append(
                f"| {label} | {st.slots} | {st.batch_text} | {st.tasks} | {st.points_per_second:.2f} "
                f"| {st.compute_seconds / st.tasks:.2f} | {100 * long_share:.0f} % | {st.warm_seconds:.1f} "
                f"| {100 * st.overhead_share:.0f} % | {l0:.2f} → {l1:.2f} | {'yes' if same else 'NO'} |"
            )
            ok = ok and same
            print(
                f"{label} [{name}]: {st.wall_seconds:.1f} s, {st.points_per_second:.2f} points/s, "
                f"overhead {100 * st.overhead_share:.0f} %, load {l0:.2f} -> {l1:.2f}, identical: {same}",
                flush=True,
            )
    print(
        "\n| run | slots | points per task | tasks | points/s | mean task s | tasks >= 1 s (after the first round) "
        "| compile s (all slots) | overhead share | load before → after | arrays identical |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    print(f"\nclasses: {first.counts()}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

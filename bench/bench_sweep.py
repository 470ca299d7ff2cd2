#!/usr/bin/env python3
"""How a bifurcation sweep is batched, measured (docs/PHENOMENA.md §5).

Run from the repository root with the project's venv::

    .venv/bin/python bench/bench_sweep.py          # ~1 min on the shared 2-core machine

A. The cost of one kernel call of one revolution (what the Lyapunov renormalisation makes
   per revolution), 4 members (up and down, each with its perturbed copy) × 400 steps, with
   numba's threads as configured (2 here) and on one thread; and one call of 100 revolutions
   for the work itself.
B. A continuation sweep of 16 points (preset off_quasi, Ω̄ = 0.8 … 1.55) with 200 + 300
   revolutions per point: ``both`` (up and down as parallel members of one batch) against
   ``up`` followed by ``down``, with the thread choice of the one-revolution calls measured
   (``sweep(..., threads="auto")``, the default) and fixed at 1 and at 2 threads.

Timings are the best of 3 runs (load from other processes only adds time).
"""

from __future__ import annotations

import os
import time

import numba
import numpy as np
import rotor_monitor.sweeps.reference_labels as rl
from rotor_monitor.sweeps.bifurcation import point_at, sweep
from rotor_sim.model.presets import preset


def best(fn, repeat=3):
    out = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return min(out)


def main() -> None:
    base = preset("off_quasi")
    pts = [point_at(base, "Omega", om) for om in (1.0, 1.2)]
    pk = rl._Packed(pts)  # the kernel inputs of benettin() for 2 points = 4 members
    states = np.zeros((4, 4))
    out1 = np.empty((4, 1, 4))
    out100 = np.empty((4, 100, 4))
    rl._batch_kernel(states, pk.G, pk.phi, pk.omega, 400, 1, pk.P, out1)  # compile
    nthreads = numba.get_num_threads()
    print(f"A. one revolution per call, 4 members x 400 steps (numba threading layer "
          f"{numba.threading_layer()}, {nthreads} threads)")

    def calls(n=200):
        for _ in range(n):
            rl._batch_kernel(states, pk.G, pk.phi, pk.omega, 400, 1, pk.P, out1)

    t_par = best(calls) / 200
    numba.set_num_threads(1)
    t_one = best(calls) / 200
    t_work = best(lambda: rl._batch_kernel(states, pk.G, pk.phi, pk.omega, 400, 100, pk.P, out100)) / 100
    numba.set_num_threads(nthreads)
    print(f"   {nthreads} threads: {1e3 * t_par:.3f} ms per call;  1 thread: {1e3 * t_one:.3f} ms per call;  "
          f"1 thread, 100 revolutions in one call: {1e3 * t_work:.3f} ms per revolution")

    load0 = os.getloadavg()[0]
    vals = np.round(np.arange(0.8, 1.551, 0.05), 3)
    kw = dict(n_transient=200, n_record=300, n_dense=30, n_keep=10, n_transient_first=200)
    sweep("Omega", vals[:2], base, "both", **kw)  # compile the rest
    print(f"B. sweep of {vals.size} points, 200 + 300 revolutions each (+30 dense)")
    rows = []
    for rule, thr in (("threads measured (auto, the default)", "auto"), ("1 thread", 1),
                      (f"{nthreads} threads", nthreads)):
        k = dict(kw, threads=thr)
        t_both = best(lambda k=k: sweep("Omega", vals, base, "both", **k))
        t_sep = best(lambda k=k: (sweep("Omega", vals, base, "up", **k), sweep("Omega", vals, base, "down", **k)))
        rows.append((rule, t_both, t_sep))
    print(f"   load average before: {load0:.2f}, after: {os.getloadavg()[0]:.2f}")
    for rule, t_both, t_sep in rows:
        print(f"   {rule:40s} both: {t_both:6.2f} s   up then down: {t_sep:6.2f} s")


if __name__ == "__main__":
    main()

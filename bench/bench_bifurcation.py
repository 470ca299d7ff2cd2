#!/usr/bin/env python3
"""A 400-point bifurcation diagram against a per-point solve_ivp baseline (issue 4).

    .venv/bin/python bench/bench_bifurcation.py [--points 400] [--ivp-points 8] [--preset off_quasi]

The diagram: ``rotor_monitor.sweeps.bifurcation.sweep`` over σ (the detuning, Ω̄ = 1 + σ) with
``--sweep up`` on the preset's rig, the defaults of ``rotor-twin bifurcation`` (200 transient
revolutions per point, 500 at the first; 1,000 recorded with the Lyapunov copy; 50 checked
densely for contact; 400 RK4 steps per revolution), labels included: the whole command's work
but drawing.

The baseline does the same integration point by point with ``scipy.integrate.solve_ivp``: at
each point, from the previous point's final state (continuation), the fiducial trajectory and
its perturbed copy over the same revolutions, sampled at the Poincaré instants, on the same
compiled right-hand side (the continuous PD law, ``closed_loop.rk4_pd.deriv``, in a Python
wrapper).  Method and tolerance: DOP853 at rtol 1e-9 (atol scaled by the gap and gap × ω_s),
the cheapest setting that matches the RK4 batch's median accuracy at 400 steps per revolution
on rubbing points (bench_integrator.py, section B).  The baseline leaves out everything but
integration (no renormalisation restarts, no labelling), which favours it.  It is timed on
``--ivp-points`` points evenly spread over the range, each continued from its predecessor in
the subset, and extrapolated to the diagram's point count.

Prints both times and the ratio (target at least 30×).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=400, help="points of the diagram (default 400)")
    ap.add_argument("--ivp-points", type=int, default=8, help="points integrated with solve_ivp (default 8)")
    ap.add_argument("--preset", default="off_quasi", help="rig and controller (default off_quasi: coils off)")
    ap.add_argument("--range", nargs=2, type=float, default=(-0.15, 0.25), metavar=("A", "B"),
                    help="σ range (default -0.15 0.25: no rub, period-n, quasi-periodic and chaotic motion)")
    ap.add_argument("--rtol", type=float, default=1e-9, help="solve_ivp rtol (default 1e-9)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    return ap.parse_args(argv)


def diagram(base, values, progress=True):
    from rotor_monitor.sweeps.bifurcation import sweep

    t = time.perf_counter()
    c0 = time.process_time()
    res = sweep("sigma", values, base, direction="up", preset_name="bench", progress=progress)
    return res, time.perf_counter() - t, time.process_time() - c0


def ivp_points(base, values, rtol: float, n_transient_first=500, n_transient=200, n_record=1000, n_dense=50):
    """Per point: fiducial + perturbed copy with solve_ivp, continued from point to point."""
    from rotor_controller.law.pd_law import law_vector
    from rotor_controller.offline.closed_loop import rk4_pd
    from rotor_monitor.sweeps.bifurcation import point_at
    from rotor_monitor.sweeps.reference_labels import D0
    from rotor_sim.model.groups import natural_frequency
    from rotor_sim.physics.plant import pack_plant
    from scipy.integrate import solve_ivp

    deriv = rk4_pd.deriv
    state = np.zeros(4)
    per_point, nfev = [], 0
    for i, v in enumerate(values):
        q = point_at(base, "sigma", float(v))
        G, P, om = law_vector(q), pack_plant(q), q.rotor.spin_speed_rad_s
        c0, ws = q.amb.air_gap_m, natural_frequency(q)
        scale = np.array([c0, c0, c0 * ws, c0 * ws])
        revs = (n_transient_first if i == 0 else n_transient) + n_record + n_dense

        def rhs(t, s, G=G, om=om, P=P):  # this point's law, rig and speed
            return deriv(s[0], s[1], s[2], s[3], G, om * t, om, 0.0, P)

        t_eval = 2.0 * math.pi / om * np.arange(1, revs + 1)
        t0 = time.perf_counter()
        ends = []
        for s0 in (state, state + D0 * c0 * np.array([1.0, 0.0, 0.0, 0.0])):
            sol = solve_ivp(rhs, (0.0, t_eval[-1]), s0, method="DOP853", rtol=rtol, atol=rtol * scale,
                            t_eval=t_eval)
            if sol.status != 0:
                raise RuntimeError(f"solve_ivp failed at σ = {v:g}: {sol.message}")
            ends.append(sol.y[:, -1])
            nfev += sol.nfev
        per_point.append(time.perf_counter() - t0)
        state = ends[0]
    return np.array(per_point), nfev


def main(argv=None) -> int:
    a = parse_args(argv)
    import numba
    from rotor_sim.model.presets import preset

    base = preset(a.preset)
    values = np.linspace(a.range[0], a.range[1], a.points)
    print(f"# {a.points}-point bifurcation diagram (σ {a.range[0]:g} … {a.range[1]:g}, preset {a.preset}) "
          f"vs per-point solve_ivp; {os.cpu_count()} cores, numba threads {numba.get_num_threads()}, "
          f"load average {os.getloadavg()[0]:.2f}")
    diagram(base, values[:2], progress=False)  # compile the kernels outside the timing
    res, wall, cpu = diagram(base, values, progress=not a.no_progress)
    names, counts = np.unique(res.names()[0], return_counts=True)
    kinds = {str(n): int(c) for n, c in zip(names, counts)}
    print(f"diagram: {wall:.2f} s wall ({cpu / wall:.2f} cores busy), {wall / a.points * 1e3:.1f} ms per point; "
          f"labels {kinds}")
    sub = values[np.linspace(0, a.points - 1, a.ivp_points).round().astype(int)]
    per, nfev = ivp_points(base, sub, a.rtol)
    base_total = per.mean() * a.points
    print(f"solve_ivp DOP853 rtol {a.rtol:g}: {per.mean():.2f} s per point (min {per.min():.2f}, "
          f"max {per.max():.2f}, {nfev / len(per):.0f} RHS calls per point) on {len(per)} points "
          f"→ {base_total:.0f} s for {a.points}")
    print(f"ratio solve_ivp / batch sweep: {base_total / wall:.1f}x (target >= 30x), load average "
          f"{os.getloadavg()[0]:.2f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())

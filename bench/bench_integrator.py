#!/usr/bin/env python3
"""Integrator benchmarks of issue 2: what the RK4 kernels cost, and what numba buys.

Run from the repository root with the project's venv::

    .venv/bin/python bench/bench_integrator.py            # full run, ~70 s on 2 quiet cores
    .venv/bin/python bench/bench_integrator.py --quick    # smoke run, ~12 s

Sections (every figure is measured in this run; ratios are against a baseline measured in the
same run):

A. Single trajectory, the real-time path.  ``rotor_sim.physics.integrators.rk4_held`` advancing one
   control period per call (default preset: 1 kHz, step 5e-5 s = 20 substeps), called the way
   the simulator node calls it: the held currents of a closed-loop run of
   ``rotor_controller.offline.closed_loop.simulate_sampled`` are replayed period by period (the replay
   reproduces that run bit for bit, which is checked).  Then the real-time factor of
   ``simulate_sampled`` itself (simulated s per wall s, including its per-period Python work:
   sampling, delay line, bookkeeping).  The same two figures with the JIT off are measured in a
   subprocess started with ``ROTOR_TWIN_NO_JIT=1`` (the switch is read at import time), and the
   numba compile time is the first call in this fresh process minus a warm call.
B. Batch.  ``closed_loop.batch_poincare`` (continuous PD law, parallel numba kernel, fixed
   steps per revolution) on a sweep of spin speed, against a per-point
   ``scipy.integrate.solve_ivp`` loop over the same continuous-law right-hand side (the
   compiled ``closed_loop.rk4_pd.deriv``, wrapped in a Python function).  Accuracy is matched:
   both are compared with a tight DOP853 reference at the Poincaré instants, and solve_ivp's
   tolerance is walked down a ladder until it is at least as accurate as the RK4 batch (see
   ``--help`` of the options and the printout for the exact criterion).  solve_ivp runs on an
   evenly spaced subset of the sweep and its time per trajectory is extrapolated.  When the
   kernel has the ``contact_events`` switch, A also times the plain kernel as a baseline.
C. Memory: peak RSS of this process (``resource.getrusage``) before and after the batch; the
   subprocess's own peak (VmHWM: ru_maxrss would include the parent's size, kept across exec).

Contention checks: the CPU time / wall time of the fastest runs is recorded; below 0.95 of a
core (A) or 0.9 of the threads (B) the printout says WARNING contended: do not quote those.

Speed is measured here, never in the tests.  The machine is shared and noisy: timings are the
best of ``--repeat`` runs (load from other processes only ever adds time), with the median and
the worst run printed beside them; the matched solve_ivp timings are the best of three passes over
the subset (the other ladder rungs: one pass).
"""

from __future__ import annotations

import argparse
import datetime as _dt
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import time

# Targets of issue 2.
TARGET_RTF = 20.0  # default rig at 1 kHz, simulated seconds per wall second
TARGET_BATCH_RATIO = 30.0  # solve_ivp loop time / RK4 batch time, per trajectory

CHILD_FLAG = "--_child-nojit"


# ---------------------------------------------------------------------------------------------
def parse_args(argv=None):
    ap = argparse.ArgumentParser(
        prog="bench_integrator.py",
        description="Benchmarks of the RK4 integration kernels (issue 2): single-trajectory "
        "real-time path with and without numba, batch Poincaré sweep against a solve_ivp loop at "
        "matched accuracy, peak memory.  Prints a table; see docs/BENCHMARKS.md.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    ap.add_argument("--quick", action="store_true",
                    help="small sizes for a smoke run (~12 s): fewer periods, 64 points, 20 revolutions, "
                    "4 solve_ivp points, preset 'off' only")
    g = ap.add_argument_group("A. single trajectory")
    g.add_argument("--periods", type=int, default=20000,
                   help="control periods per timed run with the JIT (20000 = 20 s simulated at 1 kHz)")
    g.add_argument("--nojit-periods", type=int, default=1000,
                   help="control periods per timed run in the ROTOR_TWIN_NO_JIT=1 subprocess")
    g.add_argument("--no-nojit", action="store_true", help="skip the no-JIT subprocess")
    b = ap.add_argument_group("B. batch")
    b.add_argument("--points", type=int, default=256, help="parameter points in the batch")
    b.add_argument("--omega-range", type=float, nargs=2, default=(0.6, 3.0), metavar=("LO", "HI"),
                   help="sweep of the dimensionless spin speed Omega_bar = Omega/omega_s")
    b.add_argument("--revs", type=int, default=50, help="revolutions per trajectory (the span)")
    b.add_argument("--steps-per-rev", type=int, default=400, help="RK4 steps per revolution in the batch")
    b.add_argument("--presets", default="off,pd",
                   help="comma-separated presets to sweep (each gets its own batch and solve_ivp comparison)")
    b.add_argument("--ivp-points", type=int, default=16,
                   help="points of the sweep (evenly spaced) integrated with solve_ivp; its time is "
                   "extrapolated per trajectory")
    b.add_argument("--ivp-methods", default="DOP853,RK45", help="solve_ivp methods walked down the tolerance ladder")
    b.add_argument("--ref-rtol", type=float, default=1e-12,
                   help="rtol of the DOP853 reference (atol = rtol x state scale)")
    ap.add_argument("--repeat", type=int, default=5, help="timed repeats (best reported, median and worst beside it)")
    ap.add_argument("--json", metavar="PATH", help="also write every figure to this JSON file")
    ap.add_argument("--strict", action="store_true", help="exit with status 1 when a target is missed")
    ap.add_argument(CHILD_FLAG, dest="child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.quick:
        a.periods = min(a.periods, 5000)
        a.nojit_periods = min(a.nojit_periods, 300)
        a.points = min(a.points, 64)
        a.revs = min(a.revs, 20)
        a.ivp_points = min(a.ivp_points, 4)
        a.presets = a.presets.split(",")[0]
        a.repeat = min(a.repeat, 3)
    for name in ("periods", "nojit_periods", "points", "revs", "steps_per_rev", "ivp_points", "repeat"):
        if getattr(a, name) < 1:
            ap.error(f"--{name.replace('_', '-')}: expected a whole number >= 1")
    a.ivp_points = min(a.ivp_points, a.points)
    return a


def timeit(fn, repeat, cpu=None):
    """Run ``fn`` ``repeat`` times; return (median, min, max) wall seconds and the last result.

    With a list ``cpu``, append the process CPU time / wall time of the fastest run (a parallel
    kernel on n free cores shows ~n; less means other processes took cores).
    """
    times, ratios, res = [], [], None
    for _ in range(repeat):
        c0 = time.process_time()
        t0 = time.perf_counter()
        res = fn()
        times.append(time.perf_counter() - t0)
        ratios.append((time.process_time() - c0) / times[-1])
    if cpu is not None:
        cpu.append(ratios[times.index(min(times))])
    return (statistics.median(times), min(times), max(times)), res


def peak_rss_mib() -> float:
    """Peak RSS of this process, MiB: ``resource.getrusage`` (ru_maxrss, KiB on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def peak_rss_own_mib() -> float:
    """Peak RSS of this process image only (VmHWM, reset at exec), MiB.

    For the subprocess: on Linux ru_maxrss survives exec, so a child started from a 200 MiB
    parent reports at least the parent's size at fork; VmHWM does not.
    """
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except (OSError, ValueError, IndexError):
        pass
    return peak_rss_mib()


# ---------------------------------------------------------------------------------------------
# A. single trajectory (run in this process and, with the JIT off, in a subprocess)
def single_trajectory(periods: int, repeat: int) -> dict:
    t0 = time.perf_counter()
    import numpy as np
    t_np = time.perf_counter()
    from rotor_controller.offline.closed_loop import simulate_sampled
    from rotor_sim.jit import JIT_ENABLED
    from rotor_sim.model.presets import preset
    from rotor_sim.physics.integrators import rk4_held
    from rotor_sim.physics.plant import pack_plant
    t_imp = time.perf_counter()

    p = preset("default")
    P = pack_plant(p)
    h, n_sub, omega, T = p.numerics.step_s, p.substeps, p.rotor.spin_speed_rad_s, p.control_period_s
    # constant speed (no ramp): omega_dot = 0 in every call, as the node passes for a steady shaft

    # First call in this process: numba compiles rk4_held and its callees (plant, AMB, rub).
    s = np.zeros(4)
    G = np.full(4, p.amb.bias_current_a)
    t = time.perf_counter()
    rk4_held(s, G, 0.0, omega, 0.0, h, n_sub, P)
    first = time.perf_counter() - t
    t = time.perf_counter()
    rk4_held(s, G, 0.0, omega, 0.0, h, n_sub, P)
    warm = time.perf_counter() - t
    # First period of the sampled loop (compiles the sampler's pd_currents).
    t = time.perf_counter()
    simulate_sampled(p, n_periods=1)
    first_loop = time.perf_counter() - t

    # The closed loop itself: real-time factor including its per-period Python overhead.
    cpu = []
    (loop_med, loop_min, loop_max), tr = timeit(lambda: simulate_sampled(p, n_periods=periods), repeat, cpu)

    # Replay its held currents through rk4_held, one control period per call (the node's call).
    # The loop records, per period, the held currents and the shaft phase and speed it used.
    rows = [np.ascontiguousarray(tr.currents[k]) for k in range(periods)]
    phases = tr.phase[:periods].tolist()
    omegas = tr.omega[:periods].tolist()
    x0 = tr.state[0]

    def replay(kernel):
        st = x0.copy()
        for k in range(periods):
            kernel(st, rows[k], phases[k], omegas[k], 0.0, h, n_sub, P)
        return st

    (rep_med, rep_min, rep_max), final = timeit(lambda: replay(rk4_held), repeat, cpu)

    # Baseline for the contact-event splitting of the kernel (rotor_sim.physics.contact_event), when the
    # kernel has that switch: the plain kernel, timed alternately with rk4_held (JIT only).
    events = None
    if JIT_ENABLED:
        from rotor_sim.physics.integrators import held_currents, make_rk4
        try:
            plain = make_rk4(held_currents, contact_events=False)
        except TypeError:
            plain = None
        if plain is not None:
            replay(plain)  # compile
            t_ev, t_pl = [], []
            for _ in range(repeat):
                t_ev.append(timeit(lambda: replay(rk4_held), 1)[0][1])
                t_pl.append(timeit(lambda: replay(plain), 1)[0][1])
            events = dict(plain_call_us=min(t_pl) / periods * 1e6, events_call_us=min(t_ev) / periods * 1e6,
                          overhead=min(t_ev) / min(t_pl) - 1.0,
                          same_result=bool(np.array_equal(replay(plain), final)))
    sim_s = periods * T
    return dict(
        jit=JIT_ENABLED,
        periods=periods,
        substeps=n_sub,
        step_s=h,
        rate_hz=p.controller.rate_hz,
        import_numpy_s=t_np - t0,
        import_rotor_s=t_imp - t_np,
        first_call_s=first,
        warm_call_s=warm,
        compile_s=first - warm,
        first_loop_period_s=first_loop,
        rk4_call_us=rep_min / periods * 1e6,
        rk4_call_us_med_worst=(rep_med / periods * 1e6, rep_max / periods * 1e6),
        rk4_steps_per_s=periods * n_sub / rep_min,
        rk4_rtf=sim_s / rep_min,
        loop_period_us=loop_min / periods * 1e6,
        loop_rtf=sim_s / loop_min,
        loop_rtf_med_worst=(sim_s / loop_med, sim_s / loop_max),
        overhead_us=(loop_min - rep_min) / periods * 1e6,
        replay_bitexact=bool(np.array_equal(final, tr.state[-1])),
        contact_events=events,
        cpu_per_wall=min(cpu),
        final_state=tr.state[-1].tolist(),
        rho_max=float(tr.rho.max()),
        peak_rss_mib=peak_rss_mib(),
        peak_rss_own_mib=peak_rss_own_mib(),
    )


def run_nojit_child(args) -> dict:
    env = dict(os.environ, ROTOR_TWIN_NO_JIT="1")
    cmd = [sys.executable, os.path.abspath(__file__), CHILD_FLAG, "--periods", str(args.nojit_periods),
           "--repeat", str(min(args.repeat, 3))]
    out = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"no-JIT subprocess failed ({out.returncode}):\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


# ---------------------------------------------------------------------------------------------
# B. batch against a solve_ivp loop
def sweep_points(name: str, n: int, lo: float, hi: float):
    import numpy as np
    from rotor_sim.model.groups import natural_frequency
    from rotor_sim.model.presets import preset

    base = preset(name)
    ws = natural_frequency(base)
    ob = np.linspace(lo, hi, n)
    return base, ws, ob, [base.replace(rotor={"spin_speed_rad_s": float(o * ws)}) for o in ob]


def batch_section(args, name: str, state: dict) -> dict:
    import numba
    import numpy as np
    from rotor_controller.offline.closed_loop import batch_poincare

    base, ws, ob, pts = sweep_points(name, args.points, *args.omega_range)
    from rotor_sim.model.presets import PRESETS

    res = dict(preset=name, description=PRESETS[name][0], points=len(pts), revs=args.revs,
               steps_per_rev=args.steps_per_rev, omega_bar=(float(ob[0]), float(ob[-1])), omega_s=ws)
    rss_before = peak_rss_mib()
    if not state.get("batch_compiled"):
        t = time.perf_counter()
        batch_poincare(pts[:1], 1, args.steps_per_rev)
        res["compile_s"] = time.perf_counter() - t
        state["batch_compiled"] = True
    nthreads = numba.get_num_threads()
    run = lambda: batch_poincare(pts, args.revs, args.steps_per_rev)  # noqa: E731
    cpu = []
    (med, lo, hi), (out, final) = timeit(run, args.repeat, cpu)
    numba.set_num_threads(1)
    try:
        (med1, lo1, hi1), (out1, _) = timeit(run, max(1, args.repeat // 2))
    finally:
        numba.set_num_threads(nthreads)
    res.update(
        threads=nthreads,
        cpu_per_wall=cpu[0],
        batch_s=lo,
        batch_med_worst=(med, hi),
        per_traj_ms=lo / len(pts) * 1e3,
        per_traj_ms_med_worst=(med / len(pts) * 1e3, hi / len(pts) * 1e3),
        per_traj_1t_ms=lo1 / len(pts) * 1e3,
        per_traj_1t_ms_med_worst=(med1 / len(pts) * 1e3, hi1 / len(pts) * 1e3),
        threads_same_result=bool(np.array_equal(out, out1)),
        steps_per_s=len(pts) * args.revs * args.steps_per_rev / lo,
        finite=bool(np.all(np.isfinite(out))),
        rss_before_mib=rss_before,
        rss_after_mib=peak_rss_mib(),
        out_mib=out.nbytes / 2**20,
    )
    res["_out"] = out
    res["_pts"] = pts
    res["_ob"] = ob
    return res


def ivp_section(args, br: dict) -> dict:
    import numpy as np
    from rotor_controller.law.pd_law import law_vector
    from rotor_controller.offline.closed_loop import rk4_pd
    from rotor_sim.physics.plant import pack_plant
    from scipy.integrate import solve_ivp

    pts, out, ob, ws = br["_pts"], br["_out"], br["_ob"], br["omega_s"]
    c0 = pts[0].amb.air_gap_m
    idx = sorted(set(np.linspace(0, len(pts) - 1, args.ivp_points).round().astype(int).tolist()))
    deriv = rk4_pd.deriv
    scale = np.array([c0, c0, c0 * ws, c0 * ws])  # state scale for atol: gap, gap x omega_s
    deriv(0.0, 0.0, 0.0, 0.0, law_vector(pts[0]), 0.0, 1.0, 0.0, pack_plant(pts[0]))  # compile

    def integrate(i, method, rtol):
        q = pts[i]
        G, P, om = law_vector(q), pack_plant(q), q.rotor.spin_speed_rad_s

        def rhs(t, s):  # continuous PD law, phase = Omega t (phase0 = 0), constant speed
            return deriv(s[0], s[1], s[2], s[3], G, om * t, om, 0.0, P)

        t_eval = 2.0 * math.pi / om * np.arange(1, args.revs + 1)  # the Poincaré instants
        sol = solve_ivp(rhs, (0.0, t_eval[-1]), np.zeros(4), method=method, rtol=rtol, atol=rtol * scale,
                        t_eval=t_eval)
        if sol.status != 0:
            raise RuntimeError(f"solve_ivp {method} rtol={rtol:g} failed at point {i}: {sol.message}")
        return sol.y.T, sol.nfev

    def pos_err(a, ref):  # max over the Poincaré samples of |delta (x, y)| / c0
        return float(np.max(np.hypot(a[:, 0] - ref[:, 0], a[:, 1] - ref[:, 1])) / c0)

    # Cost of one right-hand-side call as solve_ivp makes it (wrapper + compiled deriv).
    q0 = pts[idx[len(idx) // 2]]
    G0, P0, om0, s0 = law_vector(q0), pack_plant(q0), q0.rotor.spin_speed_rad_s, np.full(4, 1e-5)
    n_rhs = 20000
    t = time.perf_counter()
    for k in range(n_rhs):
        np.asarray(deriv(s0[0], s0[1], s0[2], s0[3], G0, om0 * k * 1e-6, om0, 0.0, P0))
    rhs_us = (time.perf_counter() - t) / n_rhs * 1e6

    t = time.perf_counter()
    ref = {i: integrate(i, "DOP853", args.ref_rtol) for i in idx}
    t_ref = time.perf_counter() - t
    chk = {i: integrate(i, "DOP853", args.ref_rtol * 10) for i in idx}
    ref_err = [pos_err(chk[i][0], ref[i][0]) for i in idx]
    rk_err = [pos_err(out[i], ref[i][0]) for i in idx]
    rho_max = [float(np.max(np.hypot(ref[i][0][:, 0], ref[i][0][:, 1])) / c0) for i in idx]
    tgt_med, tgt_max = float(np.median(rk_err)), float(np.max(rk_err))

    def one_pass(method, rtol):
        t = time.perf_counter()
        runs = {i: integrate(i, method, rtol) for i in idx}
        return (time.perf_counter() - t) / len(idx) * 1e3, runs

    # Ladder: half-decade rtols from 1e-5 down to 10 x the reference's, loosest first.  A method
    # stops once it is at least as accurate as RK4 on both measures (tighter rungs only cost more),
    # or once a rung costs 1.5 x more than matches already found for both measures.
    top = -math.log10(args.ref_rtol) - 1.0
    rtols = [10.0 ** (-e) for e in np.arange(5.0, top + 0.01, 0.5)]
    ladder, first = [], {}
    for method in args.ivp_methods.split(","):
        for rtol in rtols:
            ms, runs = one_pass(method, rtol)
            errs = [pos_err(runs[i][0], ref[i][0]) for i in idx]
            row = dict(method=method, rtol=rtol, per_traj_ms=ms, passes=1,
                       nfev=float(np.mean([runs[i][1] for i in idx])),
                       err_med=float(np.median(errs)), err_max=float(np.max(errs)))
            ladder.append(row)
            for key, target in (("err_med", tgt_med), ("err_max", tgt_max)):
                if row[key] <= target:
                    first.setdefault((method, key), row)  # the loosest rung of this method that matches
            if row["err_med"] <= tgt_med and row["err_max"] <= tgt_max:
                break
            found = [r["per_traj_ms"] for (m, _), r in first.items() if m != method]
            if len({k for (_, k) in first}) == 2 and found and ms > 1.5 * max(found):
                break
    # Candidates (the loosest matching rung per method and measure) are timed twice more: best of
    # three passes, so that the choice between methods does not hang on one noisy pass.
    for r in {id(r): r for r in first.values()}.values():
        for _ in range(2):
            r["per_traj_ms"] = min(r["per_traj_ms"], one_pass(r["method"], r["rtol"])[0])
        r["passes"] = 3

    def cheapest(key):
        cands = [r for (_, k), r in first.items() if k == key]
        return min(cands, key=lambda r: r["per_traj_ms"]) if cands else None

    m_med, m_max = cheapest("err_med"), cheapest("err_max")
    rk_ms = br["per_traj_ms"]
    matched = {}
    for label, r in (("median", m_med), ("max", m_max)):
        if r is not None:
            matched[label] = dict(r, ratio=r["per_traj_ms"] / rk_ms, ratio_1t=r["per_traj_ms"] / br["per_traj_1t_ms"])
    headline = min(matched.values(), key=lambda r: r["ratio"]) if matched else None
    return dict(
        subset=idx,
        subset_omega_bar=[float(ob[i]) for i in idx],
        ref_method="DOP853",
        ref_rtol=args.ref_rtol,
        ref_per_traj_ms=t_ref / len(idx) * 1e3,
        ref_selfcheck_med=float(np.median(ref_err)),
        ref_selfcheck_max=float(np.max(ref_err)),
        rk4_err=rk_err,
        rk4_err_med=tgt_med,
        rk4_err_max=tgt_max,
        rub_points=int(sum(r > 1.0 for r in rho_max)),
        rho_max=rho_max,
        ladder=ladder,
        rhs_call_us=rhs_us,
        matched=matched,
        headline=headline,
    )


# ---------------------------------------------------------------------------------------------
def machine() -> dict:
    cpu = "?"
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    import numba
    import numpy
    import scipy

    return dict(
        cpu=cpu,
        cores=len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count(),
        python=platform.python_version(),
        numpy=numpy.__version__,
        scipy=scipy.__version__,
        numba=numba.__version__,
        system=f"{platform.system()} {platform.release()}",
    )


def code_revision() -> str:
    """Commit of the checkout and whether src/ differs from it (read-only git calls)."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    try:
        sha = subprocess.run(["git", "-C", root, "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "--no-optional-locks", "-C", root, "diff", "--quiet", "HEAD", "--", "src"],
                               capture_output=True, check=False).returncode != 0
        untracked = subprocess.run(["git", "--no-optional-locks", "-C", root, "ls-files", "--others",
                                    "--exclude-standard", "--", "src"], capture_output=True, text=True,
                                   check=False).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown (not a git checkout)"
    return sha + (" + uncommitted changes in src/" if dirty or untracked else " (src/ clean)")


def fmt_mw(med_worst, f="{:.3g}"):
    return f"median {f.format(med_worst[0])}, worst {f.format(med_worst[1])}"


def print_table(title, rows):
    print(f"\n{title}")
    w0 = max(len(r[0]) for r in rows)
    w1 = max(len(r[1]) for r in rows)
    print(f"  {'figure'.ljust(w0)}  {'value'.rjust(w1)}  note")
    print(f"  {'-' * w0}  {'-' * w1}  {'-' * 40}")
    for name, value, note in rows:
        print(f"  {name.ljust(w0)}  {value.rjust(w1)}  {note}")


def main(argv=None) -> int:
    args = parse_args(argv)
    if args.child:
        print(json.dumps(single_trajectory(args.periods, args.repeat)))
        return 0
    if os.environ.get("ROTOR_TWIN_NO_JIT"):
        print("bench_integrator: run without ROTOR_TWIN_NO_JIT; the no-JIT baseline is a subprocess",
              file=sys.stderr)
        return 2
    t_start = time.perf_counter()
    load0 = os.getloadavg()
    cmd = " ".join([os.path.relpath(sys.executable) if sys.executable.startswith(os.getcwd()) else sys.executable,
                    os.path.relpath(os.path.abspath(__file__))] + sys.argv[1:])
    print(f"bench_integrator  {_dt.datetime.now().isoformat(timespec='seconds')}")
    print(f"command: {cmd}")
    print(f"code: {code_revision()}")
    if args.quick:
        print("quick mode: small sizes, a smoke run; the figures are indicative only (see docs/BENCHMARKS.md)")

    # A: must come first, so that the first rk4_held call is the compile in a fresh process.
    jit = single_trajectory(args.periods, args.repeat)
    if not jit["jit"]:
        print("bench_integrator: numba is not available, the JIT figures would be interpreted ones",
              file=sys.stderr)
        return 2
    info = machine()
    print(f"machine: {info['cpu']}, {info['cores']} cores, {info['system']}; Python {info['python']}, "
          f"numpy {info['numpy']}, scipy {info['scipy']}, numba {info['numba']}; "
          f"load average at start {load0[0]:.2f} (other processes share the cores)")
    nojit = None if args.no_nojit else run_nojit_child(args)

    rows = [
        (f"rk4_held call (1 period, {jit['substeps']} steps)", f"{jit['rk4_call_us']:.2f} us",
         f"best of {args.repeat} x {args.periods} calls; {fmt_mw(jit['rk4_call_us_med_worst'])} us"),
        ("rk4_held RK4 steps/s", f"{jit['rk4_steps_per_s'] / 1e6:.2f} M", "replay of the closed loop's held currents"),
        ("replay == simulate_sampled bit for bit", "yes" if jit["replay_bitexact"] else "NO", ""),
        ("simulate_sampled per period", f"{jit['loop_period_us']:.2f} us",
         f"of which Python overhead ~{jit['overhead_us']:.2f} us (sampler, delay line, bookkeeping)"),
        (f"real-time factor, default rig @ {jit['rate_hz']:g} Hz", f"{jit['loop_rtf']:.0f}x",
         f"target >= {TARGET_RTF:.0f}x: {'met' if jit['loop_rtf'] >= TARGET_RTF else 'MISSED'}; "
         f"best of {args.repeat}; {fmt_mw(jit['loop_rtf_med_worst'], '{:.0f}')}; max rho {jit['rho_max']:.3f}"),
    ]
    ev = jit.get("contact_events")
    if ev:
        rows.append(("contact-event check cost (no rub here)", f"{100 * ev['overhead']:+.0f} %",
                     f"rk4_held {ev['events_call_us']:.2f} us vs plain kernel (contact_events=False) "
                     f"{ev['plain_call_us']:.2f} us per call, alternated; same result: "
                     f"{'yes' if ev['same_result'] else 'NO'}"))
    rows += [
        ("numba compile, first rk4_held call", f"{jit['compile_s']:.2f} s",
         "fresh process; + first loop period (sampler's pd_currents) "
         f"{jit['first_loop_period_s']:.2f} s"),
        ("import rotor_sim + rotor_controller", f"{jit['import_rotor_s']:.2f} s", "includes importing numba"),
    ]
    if nojit:
        rows += [
            ("no JIT: rk4_held call", f"{nojit['rk4_call_us']:.0f} us",
             f"subprocess ROTOR_TWIN_NO_JIT=1, {nojit['periods']} periods"),
            ("no JIT: RK4 steps/s", f"{nojit['rk4_steps_per_s'] / 1e3:.1f} k", ""),
            ("no JIT: real-time factor", f"{nojit['loop_rtf']:.2f}x",
             fmt_mw(nojit['loop_rtf_med_worst'], '{:.2f}')),
            ("JIT / no JIT, rk4_held", f"{jit['rk4_steps_per_s'] / nojit['rk4_steps_per_s']:.0f}x",
             "what numba buys on the kernel"),
            ("JIT / no JIT, real-time factor", f"{jit['loop_rtf'] / nojit['loop_rtf']:.0f}x",
             "whole sampled loop (Python overhead not compiled)"),
        ]
        if nojit["periods"] <= args.periods:
            # same code, same periods prefix: compare the JIT state after nojit['periods'] periods
            import numpy as np
            from rotor_controller.offline.closed_loop import simulate_sampled
            from rotor_sim.model.presets import preset

            tr = simulate_sampled(preset("default"), n_periods=nojit["periods"])
            d = np.abs(tr.state[-1] - np.array(nojit["final_state"]))
            same = "identical" if not d.any() else f"max |diff| {d.max():.2e}"
            rows.append(("JIT vs no JIT final state", same, f"after {nojit['periods']} periods"))
    if jit["cpu_per_wall"] < 0.95:
        rows.append(("WARNING", "contended", f"the fastest runs got {jit['cpu_per_wall']:.2f} of a core: other "
                     "processes were running; rerun on a quiet machine"))
    print_table("A. Single trajectory, real-time path (preset 'default')", rows)

    # B + C
    state, batches = {}, []
    for name in args.presets.split(","):
        br = batch_section(args, name.strip(), state)
        iv = ivp_section(args, br)
        batches.append((br, iv))
        rows = []
        if "compile_s" in br:
            rows.append(("numba compile, first batch call", f"{br['compile_s']:.2f} s",
                         "parallel batch kernel + continuous PD law"))
        rows += [
            ("RK4 batch, per trajectory", f"{br['per_traj_ms']:.3f} ms",
             f"{br['threads']} threads; {br['points']} points x {br['revs']} rev x {br['steps_per_rev']} steps; "
             f"best of {args.repeat}; {fmt_mw(br['per_traj_ms_med_worst'])}"),
            ("RK4 batch, per trajectory, 1 thread", f"{br['per_traj_1t_ms']:.3f} ms",
             f"{fmt_mw(br['per_traj_1t_ms_med_worst'])}; same result as {br['threads']} threads: "
             f"{'yes' if br['threads_same_result'] else 'NO'}"),
            ("RK4 batch, whole batch", f"{br['batch_s']:.3f} s",
             f"{br['steps_per_s'] / 1e6:.1f} M steps/s; CPU time / wall {br['cpu_per_wall']:.2f} "
             f"({br['threads']:.0f} = all threads busy, less = cores taken by other processes)"),
            ("reference", f"DOP853 rtol {iv['ref_rtol']:.0e}",
             f"{iv['ref_per_traj_ms']:.0f} ms/traj; self-check vs rtol {iv['ref_rtol'] * 10:.0e}: "
             f"median {iv['ref_selfcheck_med']:.1e}, max {iv['ref_selfcheck_max']:.1e}"),
            ("RK4 batch error vs reference", f"{iv['rk4_err_med']:.1e} / {iv['rk4_err_max']:.1e}",
             f"median / max over {len(iv['subset'])} points of max_j |d(x,y)|/c0 at the {br['revs']} Poincaré "
             f"samples; {iv['rub_points']} of them rub"),
        ]
        rows.append(("solve_ivp RHS call (wrapper + compiled deriv)", f"{iv['rhs_call_us']:.2f} us",
                     "the rest of solve_ivp's time per RHS call is its own Python machinery"))
        for r in iv["ladder"]:
            rows.append((f"  solve_ivp {r['method']} rtol {r['rtol']:.1e}", f"{r['per_traj_ms']:.1f} ms",
                         f"error {r['err_med']:.1e} / {r['err_max']:.1e}; {r['nfev']:.0f} RHS calls/traj"
                         + ("; best of 3 passes" if r["passes"] > 1 else "")))
        for label, r in iv["matched"].items():
            rows.append((f"matched on {label} error", f"{r['ratio']:.0f}x",
                         f"{r['method']} rtol {r['rtol']:.1e}: {r['per_traj_ms']:.1f} ms/traj vs RK4 batch "
                         f"{br['per_traj_ms']:.3f} ms ({r['ratio_1t']:.0f}x vs 1 thread)"))
        h = iv["headline"]
        if h is None:
            rows.append(("solve_ivp / RK4 batch, per trajectory", "n/a",
                         "no rung of the ladder reached the RK4 accuracy: widen --ivp-methods or the ladder"))
        else:
            rows.append(("solve_ivp / RK4 batch, per trajectory", f"{h['ratio']:.0f}x",
                         f"the smaller of the matched ratios; target >= {TARGET_BATCH_RATIO:.0f}x: "
                         f"{'met' if h['ratio'] >= TARGET_BATCH_RATIO else 'MISSED'}"))
            rows.append(("solve_ivp loop over all points (extrapolated)",
                         f"{h['per_traj_ms'] * br['points'] / 1e3:.1f} s",
                         f"{len(iv['subset'])} points timed, x {br['points'] / len(iv['subset']):.0f}"))
        rows += [
            ("peak RSS before / after batch", f"{br['rss_before_mib']:.0f} / {br['rss_after_mib']:.0f} MiB",
             f"getrusage ru_maxrss; Poincaré output array {br['out_mib']:.2f} MiB"),
        ]
        if br["cpu_per_wall"] < 0.9 * br["threads"]:
            rows.append(("WARNING", "contended", f"the batch got {br['cpu_per_wall']:.2f} of {br['threads']} cores: "
                         "other processes were running, the ratio is understated; rerun on a quiet machine"))
        print_table(f"B. Batch, preset '{name}', Omega_bar {br['omega_bar'][0]:g}..{br['omega_bar'][1]:g} "
                    f"(continuous PD law)\n  preset '{name}': {br['description']}", rows)
        print("  error: max over the Poincaré samples of |d(x, y)|/c0 against the reference, then median / max over"
              f" the {len(iv['subset'])} evenly spaced solve_ivp points;\n"
              "  solve_ivp atol = rtol x (c0, c0, c0 omega_s, c0 omega_s); a method's ladder stops once it is at"
              " least as accurate as RK4 on both measures\n"
              "  (or costs 1.5x more than matches already found); 'matched on X' = the cheapest of the loosest rungs"
              " (per method) whose X error <= the RK4 batch's,\n"
              "  timed best of 3; the headline ratio is the smaller of the two (conservative).")

    total = time.perf_counter() - t_start
    print(f"\nC. peak RSS of the whole run: {peak_rss_mib():.0f} MiB"
          + f" (VmHWM {peak_rss_own_mib():.0f} MiB)"
          + (f"; no-JIT subprocess: VmHWM {nojit['peak_rss_own_mib']:.0f} MiB" if nojit else ""))
    print(f"total wall time {total:.0f} s; load average at end {os.getloadavg()[0]:.2f}")

    missed = jit["loop_rtf"] < TARGET_RTF or any(
        iv["headline"] is None or iv["headline"]["ratio"] < TARGET_BATCH_RATIO for _, iv in batches)
    if args.json:
        doc = dict(command=cmd, code=code_revision(), date=_dt.datetime.now().isoformat(timespec="seconds"),
                   machine=info, args=vars(args), single_jit=jit, single_nojit=nojit,
                   batches=[dict({k: v for k, v in br.items() if not k.startswith("_")}, ivp=iv)
                            for br, iv in batches],
                   load_start=load0, load_end=os.getloadavg(), total_s=total)
        with open(args.json, "w") as fh:
            json.dump(doc, fh, indent=1)
    return 1 if (missed and args.strict) else 0


if __name__ == "__main__":
    sys.exit(main())

"""Step-size study with rub-impact: the figures of docs/NUMERICS.md §3.

    .venv/bin/python bench/convergence_rub.py          (≈ 20 s on 2 cores)

For three rubbing points it prints, per step h, the largest position difference (in c0)
between step h and h/2 over 50 revolutions, (a) from rest and (b) on the steady motion (after
2 s of run-up at the default step with the same kernel), with the library's kernel
(``make_rk4``: steps split at every contact switch) and with the plain kernel
(``make_rk4(..., contact_events=False)``: no split, the kernel before the contact events).
Then the order before and through the first impacts from rest, and the cost of the split on
the real-time path: CPU time of ``simulate_sampled(preset('off'), n_periods=20000)`` with
either kernel as its ``held_kernel``, and of that kernel alone replaying the run's held currents
(:func:`realtime_cost`).
"""

from __future__ import annotations

import math
import time

import numpy as np
import rotor_controller.offline.closed_loop as closed_loop
from rotor_controller.law.pd_law import law_vector, pd_currents
from rotor_sim.model.groups import groups, natural_frequency, params_from_groups
from rotor_sim.model.presets import preset
from rotor_sim.physics.integrators import held_currents, make_rk4, rk4_held
from rotor_sim.physics.plant import pack_plant

KERNELS = {"split": make_rk4(pd_currents), "plain": make_rk4(pd_currents, contact_events=False)}
HELD = {"split": rk4_held, "plain": make_rk4(held_currents, contact_events=False)}
RECORD = 1e-3


def run(p, t_end, h, state0=None, t0=0.0, kernel="split"):
    """States every 1 ms up to ``t0 + t_end`` at step ``h``, from ``state0`` (rest) at ``t0``."""
    rk4 = KERNELS[kernel]
    P, G, Om = pack_plant(p), law_vector(p), p.rotor.spin_speed_rad_s
    m, n = int(round(RECORD / h)), int(round(t_end / RECORD))
    s = np.zeros(4) if state0 is None else np.array(state0, dtype=np.float64)
    out = np.empty((n, 4))
    for k in range(n):
        rk4(s, G, Om * (t0 + k * RECORD), Om, 0.0, h, m, P)
        out[k] = s
    return out


def err(a, b, c0):
    return float(np.abs(a[:, :2] - b[:, :2]).max() / c0)


def realtime_cost(n_periods=20000, repeat=15):
    """Best CPU times (s) per kernel of ``HELD``: ``simulate_sampled(preset('off'), n_periods)``
    with the kernel given as its ``held_kernel``, and the kernel alone replaying that
    run's held currents period by period (the simulator node's call).  Kernels alternated."""
    p = preset("off")
    P, h, n_sub, om = pack_plant(p), p.numerics.step_s, p.substeps, p.rotor.spin_speed_rad_s
    sim, kern, runs = {k: math.inf for k in HELD}, {k: math.inf for k in HELD}, {}

    def replay(k):
        tr = runs[k]
        s = tr.state[0].copy()
        for j in range(n_periods):
            HELD[k](s, tr.currents[j], tr.phase[j], om, 0.0, h, n_sub, P)
        return s

    for k in HELD:
        runs[k] = closed_loop.simulate_sampled(p, n_periods=n_periods, held_kernel=HELD[k])
        assert np.array_equal(replay(k), runs[k].state[-1])  # the replay is that run
    for _ in range(repeat):
        for k in HELD:
            c = time.thread_time()
            closed_loop.simulate_sampled(p, n_periods=n_periods, held_kernel=HELD[k])
            sim[k] = min(sim[k], time.thread_time() - c)
            c = time.thread_time()
            replay(k)
            kern[k] = min(kern[k], time.thread_time() - c)
    return sim, kern


def main():
    cases = {
        "annular rub (off, mu_r = 0)": preset("off").replace(contact={"friction": 0.0}),
        "periodic impacts": params_from_groups(dict(Omega=1.45, mu_r=0.1, lambda1=0.15, f=0.4, mu=0.2),
                                               preset("off"), mode="off"),
        "preset off": preset("off"),
    }
    p = preset("default")
    g, ws = groups(p), natural_frequency(p)
    w_pen = math.sqrt(1 + g.beta) * ws
    h = p.numerics.step_s
    print(f"default rig: omega_s = {ws:.1f} rad/s, beta = {g.beta:g}, penetration sqrt(1+beta) omega_s = "
          f"{w_pen:.0f} rad/s; h = {h:g} s: omega_pen h = {w_pen * h:.4f}, "
          f"{2 * math.pi / (w_pen * h):.0f} steps per contact period, "
          f"{2 * math.pi / (p.rotor.spin_speed_rad_s * h):.0f} per revolution")
    steps = [1e-4, 5e-5, 2.5e-5, 1.25e-5, 6.25e-6, 3.125e-6]
    for name, q in cases.items():
        t0 = time.time()
        c0, T = q.amb.air_gap_m, 2 * math.pi / q.rotor.spin_speed_rad_s
        t_end = math.ceil(50 * T * 1e3) / 1e3
        s0 = {k: run(q, 2.0, 5e-5, kernel=k)[-1] for k in KERNELS}  # each kernel settles on its own
        rho = np.hypot(*run(q, t_end, 5e-5, s0['split'], 2.0)[:, :2].T) / c0
        print(f"\n{name}: Omega_bar = {groups(q).Omega:.3f}, steady max rho {rho.max():.4f}, "
              f"in contact {100 * np.mean(rho > 1):.0f} % of 1 ms records")
        print("  h (s)      split: rest  steady    | plain: rest  steady   [h vs h/2, max |dx|/c0 over 50 rev]")
        res = {k: ({h: run(q, t_end, h, kernel=k) for h in steps},
                   {h: run(q, t_end, h, s0[k], 2.0, kernel=k) for h in steps}) for k in KERNELS}
        for a, b in zip(steps, steps[1:]):
            cols = [err(r[a], r[b], c0) for k in KERNELS for r in res[k]]
            print(f"  {a:<9.4g}  {cols[0]:.3e}  {cols[1]:.3e} | {cols[2]:.3e}  {cols[3]:.3e}")
        print(f"  ({time.time() - t0:.1f} s)")
    # the order before and through the first contacts, from rest (preset off)
    q = cases["preset off"]
    c0 = q.amb.air_gap_m
    print("\npreset off from rest, h vs h/2: first 15 ms (no contact yet) | first 31 ms (first impacts)")
    for k in KERNELS:
        r = {h: run(q, 0.031, h, kernel=k) for h in steps[1:5]}
        for a, b in zip(steps[1:4], steps[2:5]):
            print(f"  {k:<5} {a:<9.4g}  {err(r[a][:15], r[b][:15], c0):.3e} | {err(r[a], r[b], c0):.3e}")
    sim, kern = realtime_cost()
    print("\npreset off, 20,000 control periods (20 s simulated), best CPU time:")
    for name, t in (("simulate_sampled", sim), ("rk4_held replay", kern)):
        print(f"  {name:<17} split {t['split']:.3f} s, plain {t['plain']:.3f} s "
              f"({100 * (t['split'] / t['plain'] - 1):+.0f} %)")


if __name__ == "__main__":
    main()

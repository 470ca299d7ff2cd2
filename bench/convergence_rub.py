"""Step-size study with rub-impact: the figures of docs/NUMERICS.md §3.

    .venv/bin/python bench/convergence_rub.py          (≈ 5 s on 2 cores)

For three rubbing points it prints, per step h, the largest position difference (in c0)
between step h and h/2 over 50 revolutions, (a) from rest and (b) on the steady motion
(after 2 s), then the same with the step split at every contact switch (a prototype of
contact-event location built from the existing kernel, not part of the library).
"""

from __future__ import annotations

import math
import time

import numpy as np
from rotor_controller.pd_law import law_vector, pd_currents
from rotor_sim.groups import groups, natural_frequency, params_from_groups
from rotor_sim.integrators import make_rk4
from rotor_sim.plant import pack_plant
from rotor_sim.presets import preset

rk4 = make_rk4(pd_currents)
RECORD = 1e-3


def run(p, t_end, h, state0=None, t0=0.0, split=False):
    P, G, Om, c0 = pack_plant(p), law_vector(p), p.rotor.spin_speed_rad_s, p.amb.air_gap_m
    m, n = int(round(RECORD / h)), int(round(t_end / RECORD))
    s = np.zeros(4) if state0 is None else np.array(state0, dtype=np.float64)
    out = np.empty((n, 4))
    for k in range(n):
        t = t0 + k * RECORD
        if not split:
            rk4(s, G, Om * t, Om, 0.0, h, m, P)
        else:
            for j in range(m):
                s = split_step(s, t + j * h, h, P, G, Om, c0)
        out[k] = s
    return out


def split_step(s, t, h, P, G, Om, c0):
    """One RK4 step; if ρ crosses 1 inside it, bisect for the crossing (45 halvings) and take
    the step in two parts, so that no RK4 stage straddles the kink."""
    a = s.copy()
    rk4(a, G, Om * t, Om, 0.0, h, 1, P)
    inside0 = math.hypot(s[0], s[1]) > c0
    if (math.hypot(a[0], a[1]) > c0) == inside0:
        return a
    lo, hi = 0.0, 1.0
    for _ in range(45):
        mid = 0.5 * (lo + hi)
        b = s.copy()
        rk4(b, G, Om * t, Om, 0.0, mid * h, 1, P)
        lo, hi = (mid, hi) if (math.hypot(b[0], b[1]) > c0) == inside0 else (lo, mid)
    b = s.copy()
    rk4(b, G, Om * t, Om, 0.0, hi * h, 1, P)
    rk4(b, G, Om * (t + hi * h), Om, 0.0, (1 - hi) * h, 1, P)
    return b


def err(a, b, c0):
    return float(np.abs(a[:, :2] - b[:, :2]).max() / c0)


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
        s0 = run(q, 2.0, 5e-5)[-1]
        rest = {h: run(q, t_end, h) for h in steps}
        steady = {h: run(q, t_end, h, s0, 2.0) for h in steps}
        rho = np.hypot(steady[steps[-1]][:, 0], steady[steps[-1]][:, 1]) / c0
        print(f"\n{name}: Omega_bar = {groups(q).Omega:.3f}, steady max rho {rho.max():.4f}, "
              f"in contact {100 * np.mean(rho > 1):.0f} % of 1 ms records")
        print("  h (s)      from rest   steady     [h vs h/2, max |dx|/c0 over 50 rev]")
        for a, b in zip(steps, steps[1:]):
            print(f"  {a:<9.4g}  {err(rest[a], rest[b], c0):.3e}   {err(steady[a], steady[b], c0):.3e}")
        split_rest = {h: run(q, t_end, h, split=True) for h in steps[:4]}
        split = {h: run(q, t_end, h, s0, 2.0, split=True) for h in steps[:4]}
        print("  with the step split at each contact switch:")
        for a, b in zip(steps[:3], steps[1:4]):
            print(f"  {a:<9.4g}  {err(split_rest[a], split_rest[b], c0):.3e}   {err(split[a], split[b], c0):.3e}")
        print(f"  ({time.time() - t0:.1f} s)")
    # the order before and through the first contacts, from rest (preset off)
    q = cases["preset off"]
    c0 = q.amb.air_gap_m
    r = {h: run(q, 0.031, h) for h in steps[1:5]}
    print("\npreset off from rest, h vs h/2: first 15 ms (no contact yet) | first 31 ms (first impacts)")
    for a, b in zip(steps[1:4], steps[2:5]):
        print(f"  {a:<9.4g}  {err(r[a][:15], r[b][:15], c0):.3e} | {err(r[a], r[b], c0):.3e}")


if __name__ == "__main__":
    main()

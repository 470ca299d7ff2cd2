#!/usr/bin/env python3
"""The figures behind the default gains (docs/MODEL_CHOICES.md, "Default gains").

    .venv/bin/python bench/gain_scan.py [--preset default] [--speeds 150 800 15]

For the preset's PD gains at its control rate:

A. delay tolerance: the spectral radius of the sampled loop (ZOH + d periods of delay, the
   linearised plant at the sag; ``linear_analysis.sampled_spectral_radius``) for d = 0 … 8,
   both axes, and the largest d that stays below 1;
B. orbit over speed: the sampled-data loop of the twin (``simulate_sampled``, from rest at the
   bearing centre) at evenly spaced spin speeds: the transient peak r/c0 and the steady peak
   (the last quarter of 3 s of simulated time), and whether it rubs.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--preset", default="default", help="preset whose gains are scanned (default: default)")
    ap.add_argument("--speeds", nargs=3, type=float, default=(150.0, 800.0, 14), metavar=("LO", "HI", "N"),
                    help="spin speeds in rad/s: from LO to HI, N values (default 150 800 14)")
    ap.add_argument("--seconds", type=float, default=3.0, help="simulated seconds per speed (default 3)")
    a = ap.parse_args(argv)
    from rotor_controller.offline.closed_loop import simulate_sampled
    from rotor_sim.analysis.linear import sampled_spectral_radius
    from rotor_sim.model.groups import natural_frequency
    from rotor_sim.model.presets import preset

    p = preset(a.preset)
    c = p.controller
    print(f"# preset {a.preset}: mode {c.mode}, kp {c.kp_a_per_m:g} A/m, kd {c.kd_as_per_m:g} A s/m, "
          f"{c.rate_hz:g} Hz, delay {c.delay_periods} period(s); ω_s {natural_frequency(p):.1f} rad/s")
    print("A. spectral radius of the sampled loop against the delay (< 1: stable)")
    tolerated = -1
    for d in range(9):
        r = max(sampled_spectral_radius(p, axis, delay=d) for axis in (0, 1))
        print(f"   delay {d} periods: {r:.4f}")
        if r < 1 and tolerated == d - 1:
            tolerated = d
    print(f"   stable up to {tolerated} periods of delay")
    print(f"B. sampled loop from rest, {a.seconds:g} s per speed: peak r/c0 (transient / steady, last quarter)")
    n = int(round(a.seconds * c.rate_hz))
    worst = 0.0
    for om in np.linspace(a.speeds[0], a.speeds[1], int(a.speeds[2])):
        tr = simulate_sampled(p.replace(rotor={"spin_speed_rad_s": float(om)}), n_periods=n)
        rho = np.hypot(tr.state[:, 0], tr.state[:, 1]) / p.amb.air_gap_m
        steady = float(rho[3 * n // 4:].max())
        worst = max(worst, steady)
        print(f"   Ω = {om:6.1f} rad/s (Ω̄ = {om / natural_frequency(p):.2f}): {rho.max():.3f} / {steady:.3f}"
              f"{'  RUB' if rho.max() > 1 else ''}")
    print(f"   steady peak over the range: r/c0 = {worst:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

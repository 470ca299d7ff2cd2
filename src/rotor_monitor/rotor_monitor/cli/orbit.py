"""One point: time series, orbit, Poincaré map and spectrum in one PNG.

Integrate a preset (continuous PD law) past its transient and draw it on one page (time series,
orbit and stator, Poincaré map, whirl spectrum), titled with its reference label.  Writes one
file, the PNG --out FILE.  On a terminal, stderr shows the simulated revolutions done (transient,
drawn, reference record) of the total, with an ETA.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np
from rotor_sim.model.groups import groups
from rotor_sim.model.params import ParameterError

from rotor_monitor.cli.common import add_param_args, out_file, params_from_args, run_label
from rotor_monitor.cli.progress import TerminalProgress, is_terminal

#: revolutions of the reference label's dense contact check
N_DENSE = 50


def add_args(sp: argparse.ArgumentParser) -> None:
    add_param_args(sp)
    sp.add_argument("--out", metavar="FILE", default=None,
                    help="the one PNG file to write (default ./orbit-<preset>.png; its folder is created)")
    sp.add_argument("--transient", type=int, default=500, metavar="REV", help="revolutions discarded (default 500)")
    sp.add_argument("--revs", type=int, default=400, metavar="REV", help="revolutions drawn (default 400)")
    sp.add_argument("--state", default=None, metavar="U,V,DU,DV",
                    help="initial state in units of c0 and c0*omega_s (default rest at the bearing centre)")
    sp.add_argument("--record", type=int, default=1000, metavar="REV",
                    help="revolutions of the reference label in the title (default 1000; 0 = no label)")


def parse_state(text: str | None) -> np.ndarray | None:
    if text is None:
        return None
    try:
        z = np.array([float(s) for s in text.split(",")])
    except ValueError:
        raise ParameterError(f"--state: expected four numbers u,v,du,dv, got {text!r}") from None
    if z.shape != (4,) or not np.all(np.isfinite(z)):
        raise ParameterError(f"--state: expected four finite numbers u,v,du,dv, got {text!r}")
    return z


def run(args: argparse.Namespace) -> int:
    p, _ = params_from_args(args)
    if args.revs < 8:
        raise ParameterError(f"--revs: expected at least 8 revolutions, got {args.revs}")
    for name in ("transient", "record"):
        if getattr(args, name) < 0:
            raise ParameterError(f"--{name}: expected >= 0 revolutions, got {getattr(args, name)}")
    if p.rotor.spin_speed_rad_s <= 0:
        raise ParameterError("rotor.spin_speed_rad_s: an orbit figure needs a turning shaft")
    z0 = parse_state(args.state)
    from rotor_monitor.sweeps import figures as plots  # matplotlib and the integrators: only when drawing
    from rotor_monitor.sweeps.absorber_labels import reference_label
    from rotor_monitor.sweeps.orbit_data import orbit_data, settle, warm_up
    from rotor_monitor.sweeps.scaling import to_si

    s0 = None if z0 is None else to_si(z0, p)
    label = run_label(args)
    out = out_file(args.out or f"orbit-{label}.png")
    g = groups(p)
    text = ""
    # the transient is integrated once: the orbit and the reference label both start after it
    total = args.transient + args.revs + (args.record + N_DENSE if args.record > 0 else 0)
    if is_terminal(sys.stderr):
        warm_up(p)  # compile first: the bar's rate and ETA are then the integration's
    with TerminalProgress(total, f"rotor-twin orbit {label}") as bar:
        tick = bar.update if bar.active else None
        start = settle(p, s0, args.transient, progress=tick)
        od = orbit_data(p, start, n_transient=0, n_rev=args.revs, progress=tick)
        lab = None
        if args.record > 0:
            lab = reference_label(p, start, n_transient=0, n_record=args.record, n_dense=N_DENSE, progress=tick)
    if lab is not None:
        text = (f"reference label: {lab.name} (λ = {lab.lyapunov:+.4f}/τ, period error {lab.period_error:.1e}, "
                f"max r/c0 {lab.rho_max:.3f}, contact {100 * lab.contact_fraction:.0f} %)")
        print(f"reference label: {lab.name}; lambda = {lab.lyapunov:+.5f} 1/tau ({lab.lyapunov_per_s:+.3f} 1/s); "
              f"rho_max = {lab.rho_max:.4f}; contact fraction = {lab.contact_fraction:.3f}")
    title = (f"{label} ({p.controller.mode}): Ω̄ = {g.Omega:.4f} (σ = {g.sigma:+.4f}), f = {g.f:g}, λ1 = {g.lambda1:g}, "
             f"μ = {g.mu:.3g}, μ_r = {g.mu_r:g}, δ = {g.delta:.3g}, Γ = {g.Gamma:.3g}, p = {g.p:.3g}, d = {g.d:.3g}\n"
             + text)
    plots.orbit_figure(od, out, title)
    print(f"wrote {out}")
    return 0

"""Run the closed loop offline and summarise it.

Integrate the plant under the PD law offline with the same library the nodes use, and print a
summary.  As in `rotor-twin run`, the shaft starts at rest and runs up to speed in --run-up S
seconds (default 1; 0 = at speed from the start): the simulator's own engine and shaft ramp
(its run_up_s option), so `simulate --run-up S` with the sampled law is the lockstep twin's run
with run_up_s = S, sample for sample.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
from rotor_sim.engine.trajectory import Trajectory
from rotor_sim.model.groups import groups
from rotor_sim.model.params import ParameterError, TwinParams
from rotor_sim.physics.plant import pack_plant, stator_rho

from rotor_monitor.cli.common import add_param_args, json_safe, params_from_args, require_positive


def add_args(parser: argparse.ArgumentParser) -> None:
    add_param_args(parser)
    parser.add_argument("--duration", type=float, default=2.0, metavar="S", help="simulated seconds (default 2)")
    parser.add_argument("--law", choices=("sampled", "continuous"), default="sampled",
                        help="sampled: the twin's ZOH+delay PD (default); continuous: the paper's")
    parser.add_argument("--run-up", type=float, default=1.0, metavar="S",
                        help="start at rest and run up to speed in S simulated seconds (default 1; 0 = start at "
                             "speed), as rotor-twin run")
    parser.add_argument("--json", action="store_true", help="machine-readable JSON")


def run(args: argparse.Namespace) -> int:
    p, source = params_from_args(args)
    require_positive("--duration", args.duration, "a positive number of seconds")
    if not (0 <= args.run_up < math.inf):
        raise ParameterError(f"--run-up: expected >= 0 s, got {args.run_up}")
    return print_summary(p, source, args.duration, args.law, args.json, args.run_up)


def trajectory(p: TwinParams, n_periods: int, law: str = "sampled", run_up_s: float = 0.0) -> Trajectory:
    """``n_periods`` control periods of the loop from rest at the bearing centre.

    ``run_up_s`` = 0: the shaft turns at ``rotor.spin_speed_rad_s`` from the start
    (:func:`~rotor_controller.offline.closed_loop.simulate_sampled` or ``simulate_continuous``).
    ``run_up_s`` > 0: the shaft starts at rest and is commanded to that speed at the rate
    Ω/run_up_s (:meth:`rotor_sim.physics.shaft.Shaft.command`), as ``sim_node`` does with its
    ``run_up_s`` option.  The sampled law then runs the node's :class:`SimEngine` in lockstep,
    each period the controller's answer to the sample (:func:`pole_currents`, measured velocity)
    through the engine's delay line; the continuous law evaluates the PD law at every RK4 stage
    (``closed_loop.rk4_pd``) on the same ramped shaft.
    """
    from rotor_controller.law.pd_law import law_vector, pole_currents
    from rotor_controller.offline.closed_loop import (
        AbsorberTrajectory,
        rk4_pd,
        rk4_pd_absorber,
        simulate_continuous,
        simulate_sampled,
    )
    from rotor_sim.engine.sim_engine import SimEngine

    if run_up_s <= 0:
        return (simulate_sampled if law == "sampled" else simulate_continuous)(p, n_periods=n_periods)
    G = law_vector(p)
    speed = p.rotor.spin_speed_rad_s
    eng = SimEngine(p, omega0=0.0, unbounded_rho=math.inf)  # offline: integrated on however far it goes
    eng.set_spin(speed, speed / run_up_s)
    sh = eng.shaft
    state = np.empty((n_periods + 1, 4))
    phase, omega = np.empty(n_periods + 1), np.empty(n_periods + 1)
    currents = np.full((n_periods + 1, 4), np.nan)
    state[0] = eng.state
    fitted = eng.absorber_state is not None
    absorber = np.empty((n_periods + 1, 4)) if fitted else None
    if fitted:
        absorber[0] = eng.absorber_state
    for k in range(n_periods):
        phase[k], omega[k] = sh.phase, sh.omega
        if law == "sampled":
            currents[k] = eng.line.push(pole_currents(eng.state, G))  # SimEngine.tick_lockstep, its currents kept
            eng.tick(currents[k])
        else:
            currents[k] = pole_currents(eng.state, G)
            if fitted:  # the 8-state kernel of the continuous law on the engine's loaded plant
                rk4_pd_absorber(eng.state, eng.absorber_state, G, sh.phase, sh.omega, sh.omega_dot(), eng.h,
                                eng.n_sub, eng.P, eng.A)
            else:
                rk4_pd(eng.state, G, sh.phase, sh.omega, sh.omega_dot(), eng.h, eng.n_sub, eng.P)
            sh.advance()
        state[k + 1] = eng.state
        if fitted:
            absorber[k + 1] = eng.absorber_state
    phase[n_periods], omega[n_periods] = sh.phase, sh.omega
    t = np.arange(n_periods + 1) * p.control_period_s
    if fitted:
        return AbsorberTrajectory(t=t, state=state, phase=phase, omega=omega, currents=currents,
                                  air_gap_m=p.amb.air_gap_m, absorber=absorber)
    return Trajectory(t=t, state=state, phase=phase, omega=omega, currents=currents, air_gap_m=p.amb.air_gap_m)


def summary(p: TwinParams, duration_s: float, law: str, run_up_s: float = 0.0) -> dict:
    n = max(1, int(round(duration_s * p.controller.rate_hz)))
    tr = trajectory(p, n, law, run_up_s)
    rho = tr.rho
    finite = np.isfinite(rho)
    late = rho[len(rho) // 2:]
    return {
        "law": law,
        "run_up_s": float(run_up_s),
        "duration_s": n / p.controller.rate_hz,
        "control_periods": n,
        "Omega_bar": groups(p).Omega,
        "peak_rho": float(np.nanmax(rho)) if finite.any() else math.nan,
        "peak_rho_second_half": float(np.nanmax(late)) if np.isfinite(late).any() else math.nan,
        "rub_fraction": float(np.mean(stator_rho(tr.state[finite, 0], tr.state[finite, 1], pack_plant(p)) > 1.0))
        if finite.any() else math.nan,
        "bounded": bool(finite.all()),
        "final_state": tr.state[-1].tolist(),
    }


def print_summary(p: TwinParams, source: str, duration_s: float, law: str, as_json: bool = False,
                  run_up_s: float = 0.0) -> int:
    doc = {"source": source, **summary(p, duration_s, law, run_up_s)}
    if as_json:
        print(json.dumps(json_safe(doc), indent=2))
        return 0
    start = f"run-up {run_up_s:g} s" if run_up_s > 0 else "at speed from the start"
    print(f"# offline {law} loop, {source}: {doc['duration_s']:g} s = {doc['control_periods']} control periods, "
          f"{start}, Omega/omega_s = {doc['Omega_bar']:.4g}")
    print(f"peak rho = r/c0            {doc['peak_rho']:.4f}")
    print(f"peak rho, second half      {doc['peak_rho_second_half']:.4f}")
    print(f"rub fraction (in stator)   {doc['rub_fraction']:.4f}")
    print(f"bounded                    {doc['bounded']}")
    return 0

"""Run the closed loop offline and summarise it.

Integrate the plant under the PD law offline with the same library the nodes use, and print a
summary.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
from rotor_sim.model.groups import groups
from rotor_sim.model.params import TwinParams

from rotor_monitor.cli.common import add_param_args, json_safe, params_from_args, require_positive


def add_args(parser: argparse.ArgumentParser) -> None:
    add_param_args(parser)
    parser.add_argument("--duration", type=float, default=2.0, metavar="S", help="simulated seconds (default 2)")
    parser.add_argument("--law", choices=("sampled", "continuous"), default="sampled",
                        help="sampled: the twin's ZOH+delay PD (default); continuous: the paper's")
    parser.add_argument("--json", action="store_true", help="machine-readable JSON")


def run(args: argparse.Namespace) -> int:
    p, source = params_from_args(args)
    require_positive("--duration", args.duration, "a positive number of seconds")
    return print_summary(p, source, args.duration, args.law, args.json)


def summary(p: TwinParams, duration_s: float, law: str) -> dict:
    from rotor_controller.offline.closed_loop import simulate_continuous, simulate_sampled

    n = max(1, int(round(duration_s * p.controller.rate_hz)))
    sim = simulate_sampled if law == "sampled" else simulate_continuous
    tr = sim(p, n_periods=n)
    rho = tr.rho
    finite = np.isfinite(rho)
    late = rho[len(rho) // 2:]
    return {
        "law": law,
        "duration_s": n / p.controller.rate_hz,
        "control_periods": n,
        "Omega_bar": groups(p).Omega,
        "peak_rho": float(np.nanmax(rho)) if finite.any() else math.nan,
        "peak_rho_second_half": float(np.nanmax(late)) if np.isfinite(late).any() else math.nan,
        "rub_fraction": float(np.mean(rho[finite] > 1.0)) if finite.any() else math.nan,
        "bounded": bool(finite.all()),
        "final_state": tr.state[-1].tolist(),
    }


def print_summary(p: TwinParams, source: str, duration_s: float, law: str, as_json: bool = False) -> int:
    doc = {"source": source, **summary(p, duration_s, law)}
    if as_json:
        print(json.dumps(json_safe(doc), indent=2))
        return 0
    print(f"# offline {law} loop, {source}: {doc['duration_s']:g} s = {doc['control_periods']} control periods, "
          f"Omega/omega_s = {doc['Omega_bar']:.4g}")
    print(f"peak rho = r/c0            {doc['peak_rho']:.4f}")
    print(f"peak rho, second half      {doc['peak_rho_second_half']:.4f}")
    print(f"rub fraction (rho > 1)     {doc['rub_fraction']:.4f}")
    print(f"bounded                    {doc['bounded']}")
    return 0

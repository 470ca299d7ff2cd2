"""``rotor-twin simulate``: the twin's loop offline (same library as the nodes), summarised."""

from __future__ import annotations

import json
import math

import numpy as np
from rotor_controller.offline.closed_loop import simulate_continuous, simulate_sampled
from rotor_sim.model.groups import groups
from rotor_sim.model.params import TwinParams

from rotor_monitor.cli.params import json_safe


def summary(p: TwinParams, duration_s: float, law: str) -> dict:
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


def run(p: TwinParams, source: str, duration_s: float, law: str, as_json: bool) -> int:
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

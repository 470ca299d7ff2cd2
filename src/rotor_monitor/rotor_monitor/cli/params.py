"""Print the parameter set and everything derived from it.

The whole parameter set, the dimensionless groups of MODEL.md §2, the static sag, the natural
frequencies, the linearised bearing and the stability margin of the gains.
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import asdict

from rotor_sim.analysis.linear import frequencies, linear_bearing, stability
from rotor_sim.model.groups import groups, pole_constant
from rotor_sim.model.params import TwinParams, to_ros_yaml
from rotor_sim.physics.absorber_force import loaded_sag

from rotor_monitor.cli.common import add_param_args, json_safe, params_from_args


def add_args(parser: argparse.ArgumentParser) -> None:
    add_param_args(parser)
    out = parser.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="machine-readable JSON (SI keys)")
    out.add_argument("--ros-params", action="store_true",
                     help="the set as a ROS 2 parameters YAML file (for --params-file)")


def derived(p: TwinParams, source: str) -> dict:
    """The JSON document of ``rotor-twin params --json`` (SI units, keys carry them)."""
    a, c = p.amb, p.controller
    lb = linear_bearing(p)
    return {
        "source": source,
        "parameters": p.to_dict(),
        "amb": {
            "turns": a.turns,
            "pole_area_m2": a.pole_area_m2,
            "pole_angle_rad": a.pole_angle_rad,
            "bias_current_a": a.bias_current_a,
            "air_gap_m": a.air_gap_m,
            "kp_a_per_m": c.kp_a_per_m,
            "kd_as_per_m": c.kd_as_per_m,
            "mode": c.mode,
            "force_model": a.force_model,
            "pole_constant_n_m2_per_a2": pole_constant(p),
            **asdict(lb),
        },
        "groups": groups(p).to_dict(),
        "static_sag_m": loaded_sag(p),  # the disk and what it carries (an absorber, MODEL.md §5.3)
        "control_period_s": p.control_period_s,
        "substeps_per_period": p.substeps,
        "frequencies": frequencies(p),
        "stability": asdict(stability(p)),
    }


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}" if math.isfinite(v) else str(v)
    return str(v)


def render_text(doc: dict) -> str:
    lines = [f"# rotor twin parameters ({doc['source']})"]
    for sec, vals in doc["parameters"].items():
        lines.append(f"[{sec}]")
        lines += [f"  {k:38s} {_fmt(v)}" for k, v in vals.items()]
    lines.append("[linearised bearing]")
    lines += [f"  {k:38s} {_fmt(v)}" for k, v in doc["amb"].items() if k.startswith(("k_", "c_", "pole_c"))]
    lines.append("[dimensionless groups, MODEL.md §2]")
    lines += [f"  {k:38s} {_fmt(v)}" for k, v in doc["groups"].items()]
    lines.append("[derived]")
    lines.append(f"  {'static_sag_m':38s} {_fmt(doc['static_sag_m'])}")
    lines.append(f"  {'substeps_per_period':38s} {doc['substeps_per_period']}")
    lines += [f"  {k:38s} {_fmt(v)}" for k, v in doc["frequencies"].items()]
    st = doc["stability"]
    lines.append("[stability of the linearised loop]")
    lines.append(f"  {'stable':38s} {st['stable']}")
    for k in ("kp_margin_a_per_m", "total_damping_ns_per_m", "continuous_max_real_1_per_s",
              "sampled_spectral_radius"):
        lines.append(f"  {k:38s} {_fmt(st[k])}")
    lines += [f"  ! {r}" for r in st["reasons"]]
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    return print_params(*params_from_args(args), as_json=args.json, as_ros=args.ros_params)


def print_params(p: TwinParams, source: str, as_json: bool = False, as_ros: bool = False) -> int:
    if as_ros:
        print(to_ros_yaml(p, header=f"# rotor twin parameters ({source}); SI units\n"), end="")
    elif as_json:
        print(json.dumps(json_safe(derived(p, source)), indent=2, allow_nan=False))
    else:
        print(render_text(derived(p, source)))
    return 0

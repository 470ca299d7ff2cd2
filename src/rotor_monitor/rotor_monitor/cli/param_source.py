"""Where a command's parameter set comes from: ``--preset NAME`` or ``--config FILE``."""

from __future__ import annotations

import argparse

from rotor_sim.model.params import TwinParams, load_params
from rotor_sim.model.presets import PRESETS, preset


def add_param_args(parser: argparse.ArgumentParser) -> None:
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--preset", default=None, choices=list(PRESETS),
                   help="named preset (default: 'default')")
    g.add_argument("--config", metavar="FILE", default=None,
                   help="ROS 2 parameters YAML file (e.g. ros_ws/config/default.yaml); "
                        "fields it omits come from the default preset")


def params_from_args(args: argparse.Namespace) -> tuple[TwinParams, str]:
    """The validated set and a label saying where it came from."""
    if args.config:
        return load_params(args.config), args.config
    name = args.preset or "default"
    return preset(name), f"preset {name}"

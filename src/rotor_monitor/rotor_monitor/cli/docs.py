"""Print the parameter reference, docs/PARAMETERS.md.

    rotor-twin docs > docs/PARAMETERS.md

It is rendered from the tables the nodes declare their parameters from: the twin's set from
the field metadata of rotor_sim/model/params.py (unit, description, range), the node options
from the OPTIONS table of each node module, and which twin parameters a running node accepts
from its LIVE set; nothing is typed twice.  tests/docs/test_param_docs.py fails when the file
and the tables differ.  Importing the node modules needs rclpy (as the nodes do).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from rotor_sim.model.params import SECTIONS, TwinParams, describe_range, field_specs

COMMAND = "rotor-twin docs > docs/PARAMETERS.md"

#: (package, executable, ROS node name, module holding OPTIONS and LIVE)
NODES = (
    ("rotor_sim", "sim_node", "rotor_sim", "rotor_sim.sim_node"),
    ("rotor_controller", "controller_node", "rotor_controller", "rotor_controller.controller_node"),
    ("rotor_controller", "fault_relay", "fault_relay", "rotor_controller.fault_relay"),
    ("rotor_monitor", "monitor_node", "rotor_monitor", "rotor_monitor.monitor_node"),
)

_ROS_TYPE = {bool: "bool", int: "integer", float: "double", str: "string", list: "double[]"}

HEADER = f"""# Parameters

> Generated from `rotor_sim/model/params.py` and the nodes' `OPTIONS` tables: do not edit by hand.
> Regenerate with `{COMMAND}`;
> `tests/docs/test_param_docs.py` fails when this file and the tables differ.

Every node takes its parameters from a ROS 2 parameters file (`--ros-args --params-file FILE`,
files in `ros_ws/config/`, written by `make presets`) and from `-p name:=value`. The twin's
physical set is declared by **all three nodes** under the names `section.field` and sits in the
file's `/**` block, so one file configures the whole twin and is also what `load_params` reads.
Node options go in a block named after the node (`/**` holds only the twin's sections:
`load_params` refuses anything else there) or on the command line:

```yaml
/**:
  ros__parameters:
    rotor: {{spin_speed_rad_s: 410.0}}
    controller: {{mode: pd}}
rotor_sim:
  ros__parameters:
    lockstep: true
    duration_s: 10.0
```

Parameters are typed: a `double` must be written with a decimal point (`duration_s:=10.0`;
`10` is an integer and is refused at start-up). Values outside *accepted* are refused with the
parameter's name and this range (as in the tables below). A name the node does not have (in its
block, in `/**` or after `-p`) stops it before it starts, with the closest name it has
(`unknown parameter(s) kp_a_per_mm (did you mean controller.kp_a_per_m?)`, exit code 2); so does
a missing or broken file, in one line. `rotor-twin run` checks a `--config` file's node blocks the
same way before any process starts. SI units throughout; unit `1` is
dimensionless. The dimensionless groups of MODEL.md §2 are derived from this set, never entered
(`rotor-twin params --preset default` prints them).
"""


def _value(v) -> str:
    """A default as it is written in a parameters file."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return f'"{v}"'
    return repr(v)


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|") if text != "" else "—"


def _row(*cells) -> str:
    return "| " + " | ".join(cells) + " |"


def _nodes():
    """``(package, executable, node name, OPTIONS, LIVE)`` for each node."""
    for pkg, exe, name, module in NODES:
        mod = importlib.import_module(module)
        yield pkg, exe, name, mod.OPTIONS, getattr(mod, "LIVE", frozenset())


def render() -> str:
    """The whole of docs/PARAMETERS.md."""
    nodes = list(_nodes())
    defaults = TwinParams().flat()
    out = [HEADER, "## Twin parameters (all nodes)", "",
           "*Live*: the nodes that accept a change of the parameter while running "
           "(`ros2 param set /<node> <name> <value>`); the others refuse it with the reason."]
    current = None
    for section, f in field_specs():
        if section != current:
            current = section
            doc = (SECTIONS[section].__doc__ or "").strip().splitlines()[0]
            out += ["", f"### `{section}` — {doc}", "",
                    _row("parameter", "type", "default", "unit", "accepted", "live", "description"),
                    _row(*["---"] * 7)]
        name = f"{section}.{f.name}"
        m = f.metadata
        live = ", ".join(f"`{n}`" for _, _, n, _, lv in nodes if name in lv)
        out.append(_row(f"`{name}`", _ROS_TYPE[type(defaults[name])], f"`{_value(defaults[name])}`",
                        _cell(m["unit"]), _cell(describe_range(f)), _cell(live), _cell(m["description"])))
    out += ["", "## Node options", "",
            "*Live*: yes when the node accepts a change while running; a change of the others is refused."]
    for pkg, exe, name, options, _ in nodes:
        out += ["", f"### `{pkg}/{exe}` (node `{name}`)", "",
                _row("option", "type", "default", "unit", "accepted", "live", "description"), _row(*["---"] * 7)]
        for o in options:
            accepted = "true or false" if isinstance(o.default, bool) else o.accepted()
            out.append(_row(f"`{o.name}`", _ROS_TYPE[type(o.default)], f"`{_value(o.default)}`", _cell(o.unit),
                            _cell(accepted), "yes" if o.live else "", _cell(o.description)))
    return "\n".join(out) + "\n"


def add_args(parser: argparse.ArgumentParser) -> None:
    """No arguments: the reference goes to stdout."""


def run(args: argparse.Namespace) -> int:
    sys.stdout.write(render())
    return 0

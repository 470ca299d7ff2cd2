"""The ROS 2 parameters file every node of a run is given, and the node executables.

``rotor-twin run`` and the test harness both write the file here and start the nodes from
:data:`NODES`, so the tests start the nodes exactly as users do."""

from __future__ import annotations

from pathlib import Path

import yaml
from rotor_sim.model.params import TwinParams, to_ros_yaml

#: node name → the module its executable runs (``python -m MODULE`` is ``ros2 run PKG EXE``), in
#: the order ``rotor-twin run`` starts them: the simulator last
NODES = {
    "rotor_controller": "rotor_controller.controller_node",
    "rotor_monitor": "rotor_monitor.monitor_node",
    "rotor_sim": "rotor_sim.sim_node",
}


def write_params_file(path: Path, p: TwinParams, options: dict[str, dict] | None = None,
                      source: str | None = None) -> Path:
    """One ROS 2 parameters file: the twin's set under ``/**`` and each node's options by node name."""
    body = to_ros_yaml(p, header=f"# rotor twin run: parameters from {source}; SI units\n" if source else "")
    if options:
        body += yaml.safe_dump({name: {"ros__parameters": o} for name, o in options.items()}, sort_keys=False)
    path = Path(path)
    path.write_text(body)
    return path

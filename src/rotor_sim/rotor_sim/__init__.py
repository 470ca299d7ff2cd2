"""rotor_sim: the plant of the rotor twin and its simulator node.

Folders: ``model/`` (the parameter table, presets, dimensionless groups), ``physics/`` (AMB and
rub forces, the plant, contact events, the integrators, the shaft), ``analysis/`` (linearised
bearing, stability, the dimensionless form), ``engine/`` (one control period at a time: the
engine, real-time ticks, delay line, loop statistics, trajectories), ``ros/`` (what the three
nodes share: topics, parameters, messages, node main, input health).  ``sim_node`` is the node.
"""

from __future__ import annotations

from rotor_sim.lazy_api import lazy_exports

_API = {  # module: the public names it holds
    "rotor_sim.model.params": ("TwinParams", "ParameterError", "load_params", "to_ros_yaml"),
    "rotor_sim.model.presets": ("preset", "PRESETS"),
    "rotor_sim.model.groups": ("groups", "params_from_groups"),
    "rotor_sim.physics.amb_force": ("amb_force",),
    "rotor_sim.physics.rub_force": ("rub_force",),
    "rotor_sim.analysis.linear": ("stability", "frequencies", "linear_bearing"),
    "rotor_sim.engine.sim_engine": ("SimEngine",),
    "rotor_sim.engine.trajectory": ("Trajectory",),
    "rotor_sim.ros.topics": ("TOPICS",),
}
__all__ = sorted(name for names in _API.values() for name in names)

__getattr__, __dir__ = lazy_exports(__name__, _API)

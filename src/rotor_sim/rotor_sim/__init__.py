"""rotor_sim: the plant of the rotor twin and its simulator node.

Folders: ``model/`` (the parameter table, presets, dimensionless groups), ``physics/`` (AMB and
rub forces, the plant, contact events, the integrators, the shaft), ``analysis/`` (linearised
bearing, stability, the dimensionless form), ``engine/`` (one control period at a time: the
engine, real-time ticks, delay line, loop statistics, trajectories), ``ros/`` (what the three
nodes share: topics, parameters, messages, node main, input health).  ``sim_node`` is the node.
"""

from __future__ import annotations

from rotor_sim.lazy_api import lazy_exports

_EXPORTS = {
    "TwinParams": "rotor_sim.model.params",
    "ParameterError": "rotor_sim.model.params",
    "load_params": "rotor_sim.model.params",
    "to_ros_yaml": "rotor_sim.model.params",
    "preset": "rotor_sim.model.presets",
    "PRESETS": "rotor_sim.model.presets",
    "groups": "rotor_sim.model.groups",
    "params_from_groups": "rotor_sim.model.groups",
    "amb_force": "rotor_sim.physics.amb_force",
    "rub_force": "rotor_sim.physics.rub_force",
    "stability": "rotor_sim.analysis.linear",
    "frequencies": "rotor_sim.analysis.linear",
    "linear_bearing": "rotor_sim.analysis.linear",
    "SimEngine": "rotor_sim.engine.sim_engine",
    "Trajectory": "rotor_sim.engine.trajectory",
    "TOPICS": "rotor_sim.ros.topics",
}
__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

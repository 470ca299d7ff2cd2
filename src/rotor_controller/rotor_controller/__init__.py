"""rotor_controller: the PD law of the magnetic bearing and its controller node.

Folders: ``law/`` (the PD pole currents, the derivative filter), ``offline/`` (the closed loop
without ROS: the sampled-data reference and the continuous law), ``faults/`` (the answer delay
the fault relay injects).  ``controller_node`` and ``fault_relay`` are the nodes.
"""

from __future__ import annotations

from rotor_sim.lazy_api import lazy_exports

_EXPORTS = {
    "pd_currents": "rotor_controller.law.pd_law",
    "pole_currents": "rotor_controller.law.pd_law",
    "law_vector": "rotor_controller.law.pd_law",
    "SampledPD": "rotor_controller.law.pd_law",
    "FilteredDerivative": "rotor_controller.law.derivative_filter",
    "simulate_sampled": "rotor_controller.offline.closed_loop",
    "simulate_continuous": "rotor_controller.offline.closed_loop",
    "batch_poincare": "rotor_controller.offline.closed_loop",
}
__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

"""rotor_controller: the PD law of the magnetic bearing and its controller node.

Folders: ``law/`` (the PD pole currents, the derivative filter), ``offline/`` (the closed loop
without ROS: the sampled-data reference and the continuous law), ``faults/`` (the answer delay
the fault relay injects).  ``controller_node`` and ``fault_relay`` are the nodes.
"""

from __future__ import annotations

from rotor_sim.lazy_api import lazy_exports

_API = {  # module: the public names it holds
    "rotor_controller.law.pd_law": ("pd_currents", "pole_currents", "law_vector", "SampledPD"),
    "rotor_controller.law.derivative_filter": ("FilteredDerivative",),
    "rotor_controller.offline.closed_loop": ("simulate_sampled", "simulate_continuous", "batch_poincare"),
}
__all__ = sorted(name for names in _API.values() for name in names)

__getattr__, __dir__ = lazy_exports(__name__, _API)

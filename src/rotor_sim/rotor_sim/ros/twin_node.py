"""The base of the twin's nodes (``sim_node``, ``controller_node``, ``monitor_node``, ``fault_relay``).

A :class:`TwinNode` declares the twin parameters (``self.params``) and the node's options
(``self.opt``, from its class's ``OPTIONS``), installs the set-parameters callback (a change
of a twin parameter outside ``LIVE`` or of an option that is not ``live`` is refused by name;
the rest goes to :meth:`TwinNode.apply_changes`) and the timer of
:meth:`TwinNode.publish_diagnostics`.  :func:`~rotor_sim.ros.node_main.run_node` spins a node
until :attr:`TwinNode.finished` is done and calls :meth:`TwinNode.on_exit` on the way out.
"""

from __future__ import annotations

from typing import Any, ClassVar

from rclpy.node import Node
from rclpy.task import Future

from rotor_sim.model.params import TwinParams
from rotor_sim.ros.parameters import Option, declare_options, declare_twin_params, on_set_validator


class TwinNode(Node):
    #: the node's options (ROS parameters besides the twin set); docs/PARAMETERS.md lists them
    OPTIONS: ClassVar[tuple[Option, ...]] = ()
    #: the twin parameters this node accepts a change of while it runs
    LIVE: ClassVar[frozenset[str]] = frozenset()

    def __init__(self, node_name: str):
        super().__init__(node_name)
        self.params: TwinParams = declare_twin_params(self)
        self.opt: dict[str, Any] = declare_options(self, self.OPTIONS)
        #: done when the node has finished its work (run_node then stops spinning); never by default
        self.finished: Future = Future()
        on_set_validator(self, self.OPTIONS, lambda: self.params, self.LIVE, self.apply_changes)
        self.diagnostics_timer = self.create_timer(self.diagnostics_period_s(), self.publish_diagnostics)

    def diagnostics_period_s(self) -> float:
        """Wall time between two :meth:`publish_diagnostics` (``self.opt`` is set when it is asked)."""
        return 1.0

    def apply_changes(self, candidate: TwinParams, opts: dict[str, Any]) -> str | None:
        """Apply a change of live parameters (already checked one by one), or return why not."""
        self.params = candidate
        self.opt.update(opts)
        return None

    def publish_diagnostics(self) -> None:
        """The node's status on /diagnostics, from the timer (every :meth:`diagnostics_period_s`)."""

    def on_exit(self) -> None:
        """Called once by run_node before the node is destroyed (finish files, wait for acks)."""

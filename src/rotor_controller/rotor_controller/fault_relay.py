"""``fault_relay``: fault injection between the controller and the simulator.

It takes the controller's answers on /amb/coil_currents_raw and passes them on to
/amb/coil_currents delayed by ``delay_periods`` control periods, counted in samples by their
stamps, and drops each with probability ``drop_rate``.  The answer to sample k goes on stamped k,
with the currents of the answer to sample k − delay_periods (the bias currents until there is
one), so the loop still advances in lockstep.  The delay adds to the simulator's own
(``controller.delay_periods``; in real time at least one period).  Start the controller with
its output remapped::

    python -m rotor_controller.controller_node --ros-args --params-file P.yaml \\
        -r /amb/coil_currents:=/amb/coil_currents_raw
    python -m rotor_controller.fault_relay --ros-args --params-file P.yaml \\
        -p delay_periods:=3 -p drop_rate:=0.1 -p seed:=1

Counts (received, forwarded, dropped) go on /diagnostics once a second.
"""

from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray
from rotor_sim.ros.log_throttle import KindThrottle
from rotor_sim.ros.messages import currents_from_msg, currents_msg, diagnostic, ns_from_stamp
from rotor_sim.ros.node_main import run_node
from rotor_sim.ros.parameters import Option
from rotor_sim.ros.topics import COIL_CURRENTS, COIL_CURRENTS_RAW, DIAGNOSTICS, period_ns, qos_profile
from rotor_sim.ros.twin_node import TwinNode
from sensor_msgs.msg import JointState

from rotor_controller.faults.answer_delay import MAX_DELAY, AnswerDelay
from rotor_controller.law.pd_law import law_vector

OPTIONS = (
    Option("delay_periods", 0, "1", "extra delay of the answers in control periods (counted by stamps); adds to "
           "the simulator's own delay", 0, MAX_DELAY, live=True),
    Option("drop_rate", 0.0, "1", "probability that an answer is dropped", 0.0, 1.0, live=True),
    Option("seed", 0, "1", "seed of the drop generator (the same seed drops the same answers)", 0, 2**31 - 1),
    Option("qos_depth", 1000, "1", "history depth of both topics (reliable QoS)", 1, 100000),
)


class FaultRelay(TwinNode):
    OPTIONS = OPTIONS

    def __init__(self):
        super().__init__("fault_relay")
        self.period_ns = period_ns(self.params.controller.rate_hz)
        # the bias the sampled PD's delay line holds before its first command (SampledPD)
        self.core = AnswerDelay(self.opt["delay_periods"], self.opt["drop_rate"], self.opt["seed"],
                                float(law_vector(self.params)[0]))
        self.invalid = 0
        self.newest_ns = 0  # stamp of the newest answer relayed (its simulated time)
        self.warn = KindThrottle(self.get_logger())
        qos = qos_profile(self.opt["qos_depth"])
        self.pub = self.create_publisher(JointState, COIL_CURRENTS, qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS, qos)
        self.create_subscription(JointState, COIL_CURRENTS_RAW, self.on_answer, qos)

    def on_answer(self, msg: JointState):
        try:
            currents = currents_from_msg(msg)
        except ValueError as exc:  # what the simulator would refuse: counted, not passed on
            self.invalid += 1
            self.warn.warn("invalid", f"dropped: {exc}")
            return
        self.newest_ns = ns_from_stamp(msg.header.stamp)
        out = self.core.relay(self.newest_ns // self.period_ns, currents)
        if out is not None:
            self.pub.publish(currents_msg(msg.header.stamp, out))

    def apply_changes(self, candidate, opts):
        if "delay_periods" in opts:
            self.core.set_delay(opts["delay_periods"])
        if "drop_rate" in opts:
            self.core.set_drop_rate(opts["drop_rate"])
        super().apply_changes(candidate, opts)
        self.get_logger().info(f"now delay {self.core.delay} periods, drop rate {self.core.drop_rate:g}")
        return None

    def sim_time_ns(self) -> int:
        return self.newest_ns

    def publish_diagnostics(self):
        c = self.core
        faulty = c.delay > 0 or c.drop_rate > 0
        text = (f"injecting: delay {c.delay} periods, drop rate {c.drop_rate:g}, {c.dropped} dropped"
                if faulty else "transparent")
        values = {**c.counts(), "invalid": self.invalid, "delay_periods": c.delay, "drop_rate": c.drop_rate,
                  "seed": self.opt["seed"]}
        self.pub_diag.publish(diagnostic(self.sim_stamp(), "fault_relay: delay and drops",
                                         "fault_relay", "WARN" if faulty else "OK", text, values))


def main(args=None):
    return run_node(FaultRelay, "fault_relay", __doc__, args)


if __name__ == "__main__":
    sys.exit(main())

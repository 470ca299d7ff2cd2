"""``controller_node``: PD pole currents for every displacement sample.

Each answer on /amb/coil_currents carries the stamp of the displacement sample it answers,
so the simulator can pair them (lockstep) and measure the round trip.
"""

from __future__ import annotations

import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, Vector3Stamped
from rotor_sim.analysis.linear import stability
from rotor_sim.analysis.operating_point import live_refusal
from rotor_sim.analysis.operating_point import warm as warm_live_check
from rotor_sim.ros.input_gate import SampleGate
from rotor_sim.ros.input_health import InputHealth
from rotor_sim.ros.log_throttle import KindThrottle
from rotor_sim.ros.messages import currents_msg, diagnostic, ns_from_stamp, stamp_from_ns, stamp_is_time
from rotor_sim.ros.node_main import run_node
from rotor_sim.ros.parameters import (
    Option,
    exit_flush_option,
    expected_simulators_option,
    input_history_option,
    run_end_option,
)
from rotor_sim.ros.publisher_watch import names
from rotor_sim.ros.stamp_join import StampJoin
from rotor_sim.ros.topics import COIL_CURRENTS, DIAGNOSTICS, DISPLACEMENT, TOPICS, VELOCITY, period_ns, qos_profile
from rotor_sim.ros.twin_node import TwinNode
from sensor_msgs.msg import JointState

from rotor_controller.law.derivative_filter import FilteredDerivative
from rotor_controller.law.pd_law import law_vector, pd_currents, pole_currents

OPTIONS = (
    Option("velocity_source", "measured", "", f"measured: {VELOCITY}; filtered_derivative: differentiate "
           f"{DISPLACEMENT} through a first-order filter", choices=("measured", "filtered_derivative"), live=True),
    Option("derivative_cutoff_hz", 200.0, "Hz", "cut-off of the derivative filter", 0.1, 1e6, live=True),
    Option("allow_unstable", False, "", "accept a live change of the law (gains, mode, bias, velocity source, "
           "cut-off) that fails the operating-point check (analysis/operating_point.py), with a warning",
           live=True),
    Option("output_qos_depth", 1000, "1", f"history depth of {COIL_CURRENTS} (reliable QoS): how far a "
           "recording monitor may lag before it loses answers", 1, 1000000),
    Option("qos_depth", 10, "1", "history depth of the input topics (reliable QoS): samples queued while an "
           "answer is computed are answered in turn (the simulator applies each by its stamp and ignores "
           "stale ones); 1 = answer only the newest sample", 1, 100000),
    input_history_option(),
    run_end_option(),
    exit_flush_option(),
    Option("stale_after_s", 1.0, "s", f"report ERROR on {DIAGNOSTICS} when no displacement or velocity sample "
           "arrived for this long (wall time; only once a first sample came: before that it is waiting); keep it "
           "above the simulator's lockstep_resend_s, a normal pause in lockstep",
           0.05, 3600.0, live=True),
    Option("input_policy", "permissive", "", f"strict: refuse every {DISPLACEMENT} and {VELOCITY} sample (refused "
           "foreign_publisher; unanswered, so lockstep stalls and in real time the simulator's watchdog applies the "
           "fail-safe) while a publisher that expected_simulators does not name is on that topic (or one the graph "
           f"does not describe yet); permissive: report it only (ERROR on {DIAGNOSTICS} either way; rotor-twin run: "
           "strict)", choices=("strict", "permissive")),
    expected_simulators_option(f"another one on {DISPLACEMENT} or {VELOCITY} is a foreign publisher (input_policy)"),
    Option("wait_answer_readers", 0, "1", f"answer only once this many readers have matched {COIL_CURRENTS} "
           "(2 with a recording monitor: the simulator and the monitor), so that the bag holds the first answers; "
           "until then samples go unanswered and the simulator resends them", 0, 100),
)
LIVE = frozenset({"controller.mode", "controller.kp_a_per_m", "controller.kd_as_per_m", "amb.bias_current_a"})
PENDING_MAX = 1000  # samples kept while waiting for their displacement or velocity
HELD_MAX = 1000  # answers held back at most while the readers of the answers match (the newest kept)


def expected_samplers(opt) -> dict[str, tuple[str, ...]]:
    """The node names the controller accepts on its input topics: the topic table's and ``expected_simulators``."""
    return {t: (*TOPICS[t].publishers, *names(opt["expected_simulators"])) for t in (DISPLACEMENT, VELOCITY)}


class ControllerNode(TwinNode):
    OPTIONS = OPTIONS
    LIVE = LIVE

    def __init__(self):
        super().__init__("rotor_controller")
        self.G = law_vector(self.params)
        pole_currents((0.0, 0.0, 0.0, 0.0), self.G)  # compile the law now, not on the first sample
        self.answer_msg = currents_msg(stamp_from_ns(0), (0.0,) * 4)  # refilled for each answer sent at once
        self.filters = [FilteredDerivative(self.params.control_period_s, self.opt["derivative_cutoff_hz"])
                        for _ in range(2)]
        self.join = StampJoin(("displacement", "velocity"), PENDING_MAX)  # measured mode: by stamp
        self.answered = 0
        self.early_velocities = 0  # joins held back because the velocity came before its displacement
        self.held_back = 0  # answers held while the expected readers of the answers had not matched
        self.held: list = []  # those answers, sent in order once the readers have matched
        self.readers_ready = self.opt["wait_answer_readers"] == 0
        self.warn = KindThrottle(self.get_logger())
        # the gate of both input topics (rotor_sim/ros/input_gate.py); its bounds come from parameters
        # no node changes while running (air gap, shaft, contact, mass)
        self.gate = SampleGate.for_params(self.params, period_ns(self.params.controller.rate_hz))
        self.dropped = 0  # samples refused by the gate, all reasons (gate.refused has them by reason)
        qos = qos_profile(self.opt["qos_depth"], self.opt["input_history"])
        out_qos = qos_profile(self.opt["output_qos_depth"])
        self.pub = self.create_publisher(JointState, COIL_CURRENTS, out_qos)
        self.held_timer = None if self.readers_ready else self.create_timer(0.01, self.release_held)
        self.pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS, out_qos)
        self.create_subscription(PointStamped, DISPLACEMENT, self.on_displacement, qos)
        self.create_subscription(Vector3Stamped, VELOCITY, self.on_velocity, qos)
        # a second publisher of the samples (reported; the gate still checks what each sample says)
        self.watch_publishers(expected_samplers(self.opt), self.pub_diag)
        self.resets = 0
        self.input = InputHealth(self, self.pub_diag, self.opt["stale_after_s"], self._input_topics, self.new_run,
                                 lambda: {"resets": self.resets})
        self.create_timer(0.1, self.input.check)
        report = stability(self.params)
        if not report.stable:
            self.get_logger().error("linearised loop is unstable: " + "; ".join(report.reasons))
        warm_live_check()  # the first live retune must not pay for first calls (it stalled the loop 0.2-0.3 s)

    def _bad(self, topic: str, reason: str) -> None:
        """A sample the gate refused: counted and logged; it reaches neither the join nor the filters."""
        self.dropped += 1
        self.warn.warn(f"{topic} {reason}", f"{topic}: dropped sample ({reason}): {self.gate.detail}")

    def foreign(self, topic: str, stamp) -> bool:
        """Refuse (True) a sample whose stamp is not a time, or, ``input_policy: strict``, that may come
        from a foreign publisher."""
        self.heard(topic)
        if not stamp_is_time(stamp):
            self._bad(topic, self.gate.count("invalid_stamp", f"stamp nanosec {stamp.nanosec} >= 1e9"))
            return True
        why = self.foreign_input(topic) if self.opt["input_policy"] == "strict" else None
        if why:
            self._bad(topic, self.gate.count(*why))
            return True
        return False

    def on_displacement(self, msg: PointStamped):
        """Answer a displacement sample (once its velocity is known, in ``measured`` mode)."""
        if self.foreign(DISPLACEMENT, msg.header.stamp):
            return None
        x, y = msg.point.x, msg.point.y
        k = ns_from_stamp(msg.header.stamp)
        reason = self.gate.displacement(k, x, y)
        if reason:
            return self._bad(DISPLACEMENT, reason)
        self.input.sample(k)
        if self.opt["velocity_source"] == "filtered_derivative":
            vx, vy = self.filters[0].update(x), self.filters[1].update(y)
            return self.answer(msg.header.stamp, x, y, vx, vy)
        self._joined(self.join.add("displacement", k, (msg.header.stamp, x, y)))

    def on_velocity(self, msg: Vector3Stamped):
        if self.opt["velocity_source"] != "measured":
            return None  # not read: nothing to refuse
        if self.foreign(VELOCITY, msg.header.stamp):
            return None
        vx, vy = msg.vector.x, msg.vector.y
        k = ns_from_stamp(msg.header.stamp)
        reason = self.gate.velocity(k, vx, vy)  # also: not ahead of the newest displacement (a forged pair)
        if reason:
            return self._bad(VELOCITY, reason)
        self.input.sample()
        # before its displacement: the simulator sends the displacement first, so this one is early,
        # a rare crossing of the two topics or a forged velocity for the next sample
        early = self.gate.newest_displacement_ns is None or k > self.gate.newest_displacement_ns
        self._joined(self.join.add("velocity", k, (vx, vy, early)))

    def _joined(self, sample) -> None:
        """Answer a sample whose displacement and velocity are both in (``measured`` mode).

        A velocity that came before its displacement (early) is not answered with: the sample
        waits for a velocity that comes after it, the simulator's (in lockstep a resend brings
        one after a crossing of the topics), so a forged velocity sent for the next sample
        cannot pair with the real displacement."""
        if sample is None:
            return
        (stamp, x, y), (vx, vy, early) = sample["displacement"], sample["velocity"]
        if early:
            self.early_velocities += 1
            self.join.add("displacement", ns_from_stamp(stamp), (stamp, x, y))
            return
        self.answer(stamp, x, y, vx, vy)

    # -- input health ----------------------------------------------------------------------
    def _input_topics(self) -> str:
        return DISPLACEMENT + (f", {VELOCITY}" if self.opt["velocity_source"] == "measured" else "")

    def new_run(self) -> str:
        """A restarted simulator: what is kept per sample index belongs to the old run."""
        self.join.clear()
        self.filters = [FilteredDerivative(self.params.control_period_s, self.opt["derivative_cutoff_hz"])
                        for _ in range(2)]
        self.resets += 1
        return "pending samples dropped"

    def answer(self, stamp, x, y, vx, vy):
        currents = pd_currents(float(x), float(y), float(vx), float(vy), self.G)
        if self.readers_ready:
            msg = self.answer_msg  # publishing serializes it at once: one message serves every answer
            msg.header.stamp = stamp
            msg.effort = currents
            self.pub.publish(msg)
            self.answered += 1
            return
        # an answer published before a reader matched never reaches it (volatile QoS): hold it back
        # until the readers the run expects have matched, then send the held answers in order
        self.held.append(currents_msg(stamp, currents))
        del self.held[:-HELD_MAX]
        self.held_back += 1
        self.release_held()

    def release_held(self):
        """Send the held answers once the expected readers have matched (also from a 10 ms timer)."""
        if self.readers_ready or self.pub.get_subscription_count() < self.opt["wait_answer_readers"]:
            return
        self.readers_ready = True
        self.destroy_timer(self.held_timer)
        for msg in self.held:
            self.pub.publish(msg)
            self.answered += 1
        self.held.clear()

    def apply_changes(self, candidate, opts):
        old, new = self.params.flat(), candidate.flat()
        changed = [k for k in new if new[k] != old[k]] + [k for k in opts if opts[k] != self.opt.get(k)]
        if set(changed) & (LIVE | {"velocity_source", "derivative_cutoff_hz"}):
            after = {**self.opt, **opts}

            def cutoff(o):
                return o["derivative_cutoff_hz"] if o["velocity_source"] == "filtered_derivative" else None

            why = live_refusal(candidate, changed, cutoff(after))
            if why and not after["allow_unstable"]:
                return why
            if why:
                self.get_logger().warning(why.replace("refused by", "accepted (allow_unstable) despite"))
        self.params = candidate
        self.G = law_vector(candidate)
        self.opt.update(opts)
        self.input.watch.stale_after_s = self.opt["stale_after_s"]
        if "derivative_cutoff_hz" in opts:
            self.filters = [FilteredDerivative(candidate.control_period_s, opts["derivative_cutoff_hz"])
                            for _ in range(2)]
        self.get_logger().info(f"law now mode={candidate.controller.mode} I0={self.G[0]:g} A "
                               f"kp={self.G[1]:g} A/m kd={self.G[2]:g} A s/m")
        return None

    def sim_time_ns(self) -> int:
        return self.gate.newest_displacement_ns or 0  # the newest sample (a restarted simulator: its run's)

    def publish_diagnostics(self):
        values = {"answered": self.answered, "held_back": self.held_back, "early_velocities": self.early_velocities,
                  "dropped_messages": self.dropped, "refused": self.gate.refused,
                  "mode": self.params.controller.mode, "bias_current_a": float(self.G[0]),
                  "kp_a_per_m": float(self.G[1]), "kd_as_per_m": float(self.G[2])}
        level, text = ("WARN", f"running; refused {self.dropped} input samples") if self.dropped else ("OK", "running")
        self.pub_diag.publish(diagnostic(self.sim_stamp(), "rotor_controller: PD law",
                                         "rotor_controller", level, text, values))
        self.input.repeat()  # while stale, like every status (logged once)


def main(args=None):
    return run_node(ControllerNode, "controller_node", __doc__, args)


if __name__ == "__main__":
    sys.exit(main())

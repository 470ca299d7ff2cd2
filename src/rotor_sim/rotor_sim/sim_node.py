"""``sim_node``: integrates the rotor one control period per tick and publishes its state.

Real time: a wall-clock timer paces the ticks (``real_time_factor``); tick k applies the
answer to sample k − ``controller.delay_periods`` (zero-order hold), waiting a bounded time for
it (:mod:`.realtime_ticks`), or the fail-safe once ``watchdog_periods`` periods passed without
currents.  Lockstep: sample k is published and tick k runs when the controller's answer
stamped k arrives, so a run is deterministic.
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, Vector3Stamped, WrenchStamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from rotor_sim.analysis.operating_point import live_refusal
from rotor_sim.analysis.operating_point import warm as warm_live_check
from rotor_sim.engine.injection import injection_from_options
from rotor_sim.engine.realtime_ticks import RealTimeTicks
from rotor_sim.engine.sim_engine import SimEngine
from rotor_sim.engine.sim_stats import SimStats
from rotor_sim.ros.input_gate import CurrentsGate, Refused
from rotor_sim.ros.log_throttle import KindThrottle
from rotor_sim.ros.messages import (
    currents_from_msg,
    diagnostic,
    injection_msg,
    ns_from_stamp,
    stamp_from_ns,
    stamp_is_time,
)
from rotor_sim.ros.node_main import run_node
from rotor_sim.ros.peer_wait import PeerCounts, missing_peers
from rotor_sim.ros.publisher_watch import names
from rotor_sim.ros.sample_publisher import SamplePublisher
from rotor_sim.ros.topics import (
    ABSORBER,
    CLOCK,
    COIL_CURRENTS,
    CONTACT,
    DIAGNOSTICS,
    DISPLACEMENT,
    INJECTION,
    SHAFT,
    TOPICS,
    VELOCITY,
    period_ns,
    qos_profile,
)
from rotor_sim.ros.twin_node import TwinNode
from rotor_sim.sim_options import LIVE, OPTIONS


class SimNode(TwinNode):
    OPTIONS = OPTIONS
    LIVE = LIVE

    def __init__(self):
        super().__init__("rotor_sim")
        run_up = self.opt["run_up_s"] > 0
        self.engine = SimEngine(self.params, state0=self.opt["initial_state"], unbounded_rho=self.opt["unbounded_rho"],
                                omega0=0.0 if run_up else None)
        self.engine.warmup()
        warm_live_check()  # a live change is checked in the parameter callback: no first-call cost there
        if run_up:
            self.engine.set_spin(self.params.rotor.spin_speed_rad_s,
                                 self.params.rotor.spin_speed_rad_s / self.opt["run_up_s"])
        self.period_ns = period_ns(self.params.controller.rate_hz)
        self.gate = CurrentsGate(self.period_ns, self.opt["current_limit_a"])  # what on_currents refuses
        self.stats = SimStats(self.gate.refused)
        self.warn = KindThrottle(self.get_logger())
        self.last_currents = self.engine.bias_currents.copy()  # applied last (the `hold` fail-safe)
        self.ticks = RealTimeTicks(self.params.control_period_s, self.opt["real_time_factor"],
                                   self.params.controller.delay_periods, self.opt["answer_wait_periods"],
                                   self.engine.bias_currents)
        self.unbounded_reported = False
        self.failsafe_engaged = 0  # times the watchdog fired
        self.since_current = 0
        self.failsafe_on = False
        qos = qos_profile(self.opt["qos_depth"])
        self.pub_clock = self.create_publisher(Clock, CLOCK, qos)
        self.pub_disp = self.create_publisher(PointStamped, DISPLACEMENT, qos)
        self.pub_vel = self.create_publisher(Vector3Stamped, VELOCITY, qos)
        self.pub_shaft = self.create_publisher(JointState, SHAFT, qos)
        self.pub_contact = self.create_publisher(WrenchStamped, CONTACT, qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS, qos)
        pubs = {CLOCK: self.pub_clock, DISPLACEMENT: self.pub_disp, VELOCITY: self.pub_vel, SHAFT: self.pub_shaft,
                CONTACT: self.pub_contact}
        if self.engine.absorber_state is not None:  # x_a − x, y_a − y of a passive absorber (MODEL.md §5.3)
            pubs[ABSORBER] = self.create_publisher(Vector3Stamped, ABSORBER, qos)
        self.sample_pub = SamplePublisher(pubs, self.opt["lockstep"])  # displacement and velocity first
        self.engine.injection = injection_from_options(self.opt, self.params.control_period_s)  # commissioning
        self.pub_injection = self.engine.injection and self.create_publisher(JointState, INJECTION, qos)
        if self.engine.injection:
            self.get_logger().info(f"injection: {self.engine.injection.describe()}")
        self.create_subscription(JointState, COIL_CURRENTS, self.on_currents,
                                 qos_profile(self.opt["qos_depth"], self.opt["input_history"]))
        # who publishes the answers: a foreign publisher is reported; `strict` refuses answers meanwhile
        self.strict = self.opt["input_policy"] == "strict"
        self.watch_publishers({COIL_CURRENTS: (*TOPICS[COIL_CURRENTS].publishers,
                                               *names(self.opt["expected_controllers"]))}, self.pub_diag,
                              extra_values=lambda: {"input_policy": self.opt["input_policy"],
                                                    "refused": self.gate.refused.get("foreign_publisher", 0)})
        self.release_polled = 0.0  # wall time of the last fresh graph poll before releasing the fail-safe
        self.started = False  # sample 0 sent (once the peers are there)
        self.waiting_said = time.monotonic() - 4.0  # the first "waiting for" a second after the start
        self.created = time.monotonic()
        self.last_accepted = time.monotonic()  # wall time of the last answer accepted (or of the start)
        self.stopped_because: str | None = None  # why the run stopped before its end, if it did
        self.create_timer(0.02, self.resend)
        if not self.opt["lockstep"]:
            self.create_timer(self.params.control_period_s / self.opt["real_time_factor"], self.on_timer)

    # -- publishing ------------------------------------------------------------------------
    def publish_sample(self):
        """Publish sample k: the state at t_k (:mod:`rotor_sim.ros.sample_publisher`: what goes out when)."""
        k, now = self.engine.k, time.perf_counter()
        self.stats.sent(k, now)
        self.ticks.sent(k, now)
        self.gate.published(k)
        self.sample_pub.publish(self.engine, k * self.period_ns)

    def sim_time_ns(self) -> int:
        return self.engine.k * self.period_ns

    def write_progress(self) -> None:
        """The simulated time reached, for a progress bar (``progress_file``; written whole, then renamed)."""
        path = self.opt["progress_file"]
        if not path:
            return
        try:
            tmp = f"{path}.tmp"
            with open(tmp, "w") as fh:
                json.dump({"sim_time_s": self.engine.k * self.params.control_period_s,
                           "duration_s": self.opt["duration_s"], "unbounded": self.engine.unbounded}, fh)
            os.replace(tmp, path)
        except OSError as exc:  # a full disk must not stop the loop
            self.warn.warn("progress_file", f"progress_file {path}: {exc}")

    def publish_diagnostics(self):
        e = self.engine
        level, msg = "OK", "running"
        if self.stats.dropped:
            level, msg = "WARN", f"running; refused {self.stats.dropped} {COIL_CURRENTS} messages"
        if e.unbounded:
            level, msg = "ERROR", f"motion unbounded (r/c0 > {e.unbounded_rho:g}): integration stopped"
        elif self.failsafe_on:
            level = "ERROR"
            msg = f"watchdog: no coil currents for {self.since_current} periods, failsafe {self.opt['failsafe']}"
        values = {"sim_time_s": e.k * self.params.control_period_s, "rho": e.rho, "rho_max": e.rho_max,
                  "failsafe": self.failsafe_on, "failsafe_engaged": self.failsafe_engaged,
                  "late_answers": self.ticks.late_answers, **self.stats.summary(recent=True)}
        self.write_progress()
        self.pub_diag.publish(diagnostic(stamp_from_ns(e.k * self.period_ns), "rotor_sim: simulator", "rotor_sim",
                                         level, msg, values))

    # -- inputs ----------------------------------------------------------------------------
    def on_currents(self, msg: JointState):
        """Coil currents from the controller: pass the gate, then apply or answer lockstep.

        A refused message changes nothing: not the answer book, the watchdog, the fail-safe
        or the latency statistics (rotor_sim/ros/input_gate.py)."""
        self.heard(COIL_CURRENTS)
        try:
            currents = np.array(currents_from_msg(msg))
        except Refused as exc:
            self.gate.count(exc.reason, str(exc))
            self.warn.warn(exc.reason, f"dropped: {exc}")
            return
        if not stamp_is_time(msg.header.stamp):
            self.gate.count("invalid_stamp", f"stamp nanosec {msg.header.stamp.nanosec} >= 1e9")
            self.warn.warn("invalid_stamp", f"dropped: {COIL_CURRENTS}: refused (invalid_stamp): {self.gate.detail}")
            return
        foreign = self.foreign_input(COIL_CURRENTS) if self.strict else None
        if foreign:
            self.gate.count(*foreign)
            self.warn.warn(foreign[0], f"dropped: {COIL_CURRENTS}: refused (input_policy strict): {foreign[1]}")
            return
        stamp_ns = ns_from_stamp(msg.header.stamp)
        realtime = not self.opt["lockstep"]
        # real time, once the clock runs: answers older than max_answer_age_periods are stale; lockstep:
        # an old answer is a duplicate after a resend (accepted, and ignored below)
        age = self.opt["max_answer_age_periods"] if realtime and self.ticks.wall0 is not None else None
        reason = self.gate.check(stamp_ns, currents, self.engine.k, age)
        if reason is not None:
            if reason != "too_old":  # a stale answer is the loop's lateness, counted only
                self.warn.warn(reason, f"dropped: {COIL_CURRENTS}: refused ({reason}): {self.gate.detail}")
            return
        self.last_accepted = time.monotonic()
        k_ans = stamp_ns // self.period_ns
        self.stats.answered(k_ans, time.perf_counter())
        self.sample_pub.flush()  # the answer is in: the rest of the sample goes out now
        self.since_current = 0
        if self.failsafe_on and self.may_release():
            self.failsafe_on = False
            self.get_logger().info("watchdog: coil currents resumed, failsafe released")
            self.publish_diagnostics()
        if self.finished.done():
            return
        if not realtime:
            if k_ans == self.engine.k:
                self.engine.tick_lockstep(currents)
                self.after_tick()
            return
        if not self.ticks.book.put(k_ans, currents):  # never after the gate (the book's invariant)
            return
        if self.ticks.wall0 is None:
            self.ticks.wall0 = time.perf_counter()  # the loop is closed: start the real-time clock
        else:
            self.run_due_ticks()  # a tick may be waiting for this answer

    def may_release(self) -> bool:
        """The fail-safe is released only while the graph, polled afresh (at most every 50 ms), shows an
        expected controller on the answers' topic and no other publisher, not even one not yet described."""
        now = time.monotonic()
        if now - self.release_polled >= 0.05:
            self.release_polled = now
            self.poll_publishers()
        if self.publisher_watch.trusted(COIL_CURRENTS):
            return True
        self.warn.warn("failsafe_held", f"watchdog: failsafe held: {COIL_CURRENTS} has no expected controller "
                       f"({self.opt['expected_controllers']}) alone on the graph")
        return False

    def on_timer(self):
        self.sample_pub.flush()
        if self.ticks.wall0 is not None:
            self.run_due_ticks()

    def run_due_ticks(self):
        """Real time: run every tick that is due by the wall clock and has its answer (or has
        waited long enough for it), catching up a backlog at the pace of the loop."""
        now = time.perf_counter()
        due = self.ticks.due(now)
        behind = due - self.engine.k
        if behind > self.opt["max_backlog_periods"]:
            # too late to catch up: drop the backlog (counted as missed) and re-anchor the clock
            self.stats.overrun(behind - 1)
            self.ticks.drop_backlog(behind)
            due = self.engine.k + 1
        while self.engine.k < due and not self.finished.done() and not self.engine.unbounded:
            if self.since_current >= self.opt["watchdog_periods"] and not self.failsafe_on:
                self.failsafe_on = True
                self.failsafe_engaged += 1
                self.get_logger().error(f"watchdog: no coil currents for {self.since_current} periods; "
                                        f"applying failsafe {self.opt['failsafe']}")
                self.publish_diagnostics()
            if self.failsafe_on:
                cur = self.engine.failsafe_currents(self.opt["failsafe"], self.last_currents)
            else:
                cur = self.ticks.currents_for(self.engine.k, now, may_wait=True)
                if cur is None:
                    return  # waiting for the answer: the next answer or timer call runs it
                self.last_currents = cur
            self.stats.tick_at(now, due - self.engine.k, now - self.ticks.due_time(self.engine.k))
            self.since_current += 1
            self.engine.tick(cur, inject=not self.failsafe_on)
            self.after_tick()

    def after_tick(self):
        e = self.engine
        if e.unbounded and not self.unbounded_reported:
            self.unbounded_reported = True
            self.get_logger().error(f"motion unbounded at t = {e.k * self.params.control_period_s:.4f} s; "
                                    "integration stopped")
            self.publish_diagnostics()
            if self.opt["duration_s"] > 0:
                self.finished.set_result(False)  # a bounded run ends here, flagged
            return
        if self.pub_injection is not None:  # what period k − 1 held, stamped (k − 1)·T
            inj = e.injection
            self.pub_injection.publish(injection_msg(stamp_from_ns((e.k - 1) * self.period_ns), inj.e, inj.u))
        self.publish_sample()
        dur = self.opt["duration_s"]
        if dur > 0 and e.k * self.params.control_period_s >= dur - 1e-12:
            self.finished.set_result(True)
            self.sample_pub.flush()  # the last sample goes out whole

    def resend(self):
        """Lockstep: start once the peers are there; republish a sample whose answer is overdue."""
        if not self.started:
            if self.peers_ready():
                self.started = True
                self.last_accepted = time.monotonic()
                self.publish_sample()
            else:
                self.gave_up_waiting()
        elif self.stalled():
            return
        elif (self.opt["lockstep"] or self.ticks.wall0 is None) and not self.engine.unbounded and \
                self.stats.overdue(self.engine.k, time.perf_counter(), self.opt["lockstep_resend_s"]):
            self.publish_sample()

    def stalled(self) -> bool:
        """Stop the run when the loop waited ``stall_s`` for an accepted answer (True when it did): in
        lockstep, and in real time before the first answer started the clock."""
        stall = self.opt["stall_s"]
        waiting = self.opt["lockstep"] or self.ticks.wall0 is None
        if not waiting or stall <= 0 or self.finished.done() or time.monotonic() - self.last_accepted < stall:
            return False
        refused = ", ".join(f"{r} {n}" for r, n in sorted(self.gate.refused.items())) or "none"
        self.stopped_because = (f"stalled: no answer to sample {self.engine.k} accepted for {stall:g} s "
                                f"(answers refused: {refused})")
        foreign = self.publisher_watch.present()
        if foreign:
            self.stopped_because += "; foreign publisher(s): " + "; ".join(f.describe() for f in foreign)
        self.get_logger().error(self.stopped_because + "; stopping")
        self.finished.set_result(False)
        return True

    def gave_up_waiting(self) -> bool:
        """Stop the run when the peers did not come within ``wait_peers_s`` (True when it did)."""
        limit = self.opt["wait_peers_s"]
        if limit <= 0 or self.finished.done() or time.monotonic() - self.created < limit:
            return False
        self.stopped_because = (f"no peers within wait_peers_s = {limit:g} s: waiting for "
                                + "; ".join(self.missing_peers()))
        self.get_logger().error(self.stopped_because + "; stopping")
        self.finished.set_result(False)
        return True

    def peers_ready(self) -> bool:
        missing = self.missing_peers()
        now = time.monotonic()
        if missing and now - self.waiting_said >= 5.0:  # a node started alone says what it waits for
            self.waiting_said = now
            self.get_logger().info("waiting for " + "; ".join(missing) + " (wait_subscribers, wait_answer_readers)")
        return not missing

    def missing_peers(self) -> list[str]:
        """What the run still waits for (:mod:`rotor_sim.ros.peer_wait`)."""
        return missing_peers(PeerCounts(
            self.pub_disp.get_subscription_count(), self.pub_vel.get_subscription_count(),
            min(p.get_subscription_count() for p in (self.pub_clock, self.pub_shaft, self.pub_contact)),
            self.count_publishers(COIL_CURRENTS), self.count_subscribers(COIL_CURRENTS)), self.opt)

    def apply_changes(self, candidate, opts):
        ramp = opts.get("speed_ramp_rad_s2", self.opt["speed_ramp_rad_s2"])
        old, new = self.params.flat(), candidate.flat()
        changed = [k for k in new if new[k] != old[k]]
        if changed:
            w0, w1 = self.params.rotor.spin_speed_rad_s, candidate.rotor.spin_speed_rad_s
            speeds = tuple(np.linspace(w0, w1, 6)[1:-1]) if ramp > 0 and w0 != w1 else ()  # a ramp: on the way
            why = live_refusal(candidate, changed + [k for k in opts if opts[k] != self.opt.get(k)],
                               speeds=speeds)
            if why and not opts.get("allow_unstable", self.opt["allow_unstable"]):
                return why
            if why:
                self.get_logger().warning(why.replace("refused by", "accepted (allow_unstable) despite"))
        try:
            if candidate.rotor.spin_speed_rad_s != self.params.rotor.spin_speed_rad_s or "speed_ramp_rad_s2" in opts:
                self.engine.set_spin(candidate.rotor.spin_speed_rad_s, ramp)
            self.engine.set_eccentricity(candidate.rotor.eccentricity_m)
            self.engine.set_pull(candidate)
        except ValueError as exc:
            return str(exc)
        return super().apply_changes(candidate, opts)

    def on_exit(self):
        try:
            self.poll_publishers()  # a run shorter than the poll period still names who was there
        except Exception:  # the context may already be shut down: the last poll stands
            pass
        path = self.opt["stats_file"]
        if path:
            doc = {"ticks": self.engine.k, "rho_max": self.engine.rho_max, "unbounded": self.engine.unbounded,
                   "rub_periods": self.engine.rub_periods, "late_answers": self.ticks.late_answers,
                   "failsafe_engaged": self.failsafe_engaged, "superseded_answers": self.ticks.superseded,
                   "late_ticks": self.ticks.late_ticks, "input_policy": self.opt["input_policy"],
                   "stopped_because": self.stopped_because,
                   "foreign_publishers": self.publisher_watch.summary(), **self.stats.summary(with_samples=True)}
            with open(path, "w") as fh:
                json.dump(doc, fh)


def main(args=None):
    return run_node(SimNode, "sim_node", __doc__, args)


if __name__ == "__main__":
    sys.exit(main())

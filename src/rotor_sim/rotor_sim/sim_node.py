"""``sim_node``: integrates the rotor one control period per tick and publishes its state.

Real time: a wall-clock timer paces the ticks (``real_time_factor``); tick k applies the
answer to sample k − ``controller.delay_periods`` (zero-order hold), waiting a bounded time for
it (:mod:`.realtime_ticks`), or the fail-safe once ``watchdog_periods`` periods passed without
currents.  Lockstep: sample k is published and tick k runs when the controller's answer
stamped k arrives, so a run is deterministic.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, Vector3Stamped, WrenchStamped
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from .realtime_ticks import RealTimeTicks
from .ros_convert import currents_from_msg, diagnostic, ns_from_stamp, period_ns, stamp_from_ns, state_msgs
from .ros_log import KindThrottle
from .ros_main import run_node
from .ros_params import Option, declare_options, declare_twin_params, on_set_validator
from .sim_engine import FAILSAFES, SimEngine
from .sim_stats import SimStats

OPTIONS = (
    Option("lockstep", False, "", "wait for the controller's answer to each sample (deterministic)"),
    Option("real_time_factor", 1.0, "1", "simulated seconds per wall second (real-time mode)", 0.01, 100.0),
    Option("duration_s", 0.0, "s", "stop after this much simulated time (0 = run until stopped)", 0.0, 1e9),
    Option("max_answer_age_periods", 3, "1", "real time: currents answering a sample older than this many "
           "periods are stale and ignored (they count as missing for the watchdog)", 0, 1000000),
    Option("watchdog_periods", 5, "1", "periods without currents before the fail-safe engages", 1, 1000000),
    Option("failsafe", "coils_off", "", "currents applied when the watchdog fires (coils_off: the shaft carries "
           "the rotor and the negative bearing stiffness is gone)", choices=FAILSAFES),
    Option("speed_ramp_rad_s2", 0.0, "rad/s^2", "rate at which spin-speed changes are approached (0 = at once)",
           0.0, 1e7),
    Option("answer_wait_periods", 5.0, "1", "real time: how long a due tick waits for the answer it applies, "
           "in periods after the later of its due time and the publication of the sample answered; then it "
           "holds the newest answer (counted as a late answer). 0 = never wait", 0.0, 100.0),
    Option("max_backlog_periods", 200, "1", "real time: a backlog longer than this is dropped (counted as "
           "missed and skipped) instead of caught up at the pace of the loop", 1, 1000000),
    Option("run_up_s", 0.0, "s", "start at rest and run up to rotor.spin_speed_rad_s in this simulated time "
           "(0 = start at speed)", 0.0, 1e6),
    Option("initial_state", [0.0, 0.0, 0.0, 0.0], "m, m, m/s, m/s", "state at t = 0: disk displacement x, y "
           "from the bearing centre and its velocity (start on a chosen orbit: coexisting orbits, jumps)",
           -1.0, 1.0),
    Option("unbounded_rho", 10.0, "1", "r/c0 beyond which the motion is declared unbounded and stopped", 1.0, 1e6),
    Option("qos_depth", 1000, "1", "history depth of every topic (reliable QoS)", 1, 100000),
    Option("lockstep_resend_s", 0.5, "s", "republish a sample not answered within this wall time (lockstep, "
           "and sample 0 in real time)", 0.01, 3600.0),
    Option("wait_subscribers", 1, "1", "start once this many nodes subscribe to /rotor/displacement and "
           "/rotor/velocity (the controller, and the monitor) and a controller publishes currents", 0, 100),
    Option("stats_file", "", "", "write run statistics (JSON) here on exit; empty = do not"),
)
LIVE = frozenset({"rotor.spin_speed_rad_s", "rotor.eccentricity_m"})


class SimNode(Node):
    def __init__(self):
        super().__init__("rotor_sim")
        self.params = declare_twin_params(self)
        self.opt = declare_options(self, OPTIONS)
        run_up = self.opt["run_up_s"] > 0
        self.engine = SimEngine(self.params, state0=self.opt["initial_state"], unbounded_rho=self.opt["unbounded_rho"],
                                omega0=0.0 if run_up else None)
        self.engine.warmup()
        if run_up:
            self.engine.set_spin(self.params.rotor.spin_speed_rad_s,
                                 self.params.rotor.spin_speed_rad_s / self.opt["run_up_s"])
        self.period_ns = period_ns(self.params.controller.rate_hz)
        self.stats = SimStats(self.params.control_period_s)
        self.finished = Future()
        self.warn = KindThrottle(self.get_logger())
        self.last_currents = self.engine.bias_currents.copy()  # applied last (the `hold` fail-safe)
        self.ticks = RealTimeTicks(self.params.control_period_s, self.opt["real_time_factor"],
                                   self.params.controller.delay_periods, self.opt["answer_wait_periods"],
                                   self.engine.bias_currents)
        self.unbounded_reported = False
        self.failsafe_engaged = 0  # times the watchdog fired
        self.since_current = 0
        self.failsafe_on = False
        qos = QoSProfile(depth=self.opt["qos_depth"], reliability=ReliabilityPolicy.RELIABLE)
        self.pub_clock = self.create_publisher(Clock, "/clock", qos)
        self.pub_disp = self.create_publisher(PointStamped, "/rotor/displacement", qos)
        self.pub_vel = self.create_publisher(Vector3Stamped, "/rotor/velocity", qos)
        self.pub_shaft = self.create_publisher(JointState, "/rotor/shaft", qos)
        self.pub_contact = self.create_publisher(WrenchStamped, "/rotor/contact", qos)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", qos)
        self.create_subscription(JointState, "/amb/coil_currents", self.on_currents, qos)
        on_set_validator(self, OPTIONS, lambda: self.params, LIVE, self.apply_changes)
        self.create_timer(1.0, self.publish_diagnostics)
        self.started = False  # sample 0 sent (once the peers are there)
        self.create_timer(0.02, self.resend)
        if not self.opt["lockstep"]:
            self.create_timer(self.params.control_period_s / self.opt["real_time_factor"], self.on_timer)

    # -- publishing ------------------------------------------------------------------------
    def publish_sample(self):
        """Publish sample k: the state at t_k, with /clock."""
        e, k = self.engine, self.engine.k
        stamp = stamp_from_ns(k * self.period_ns)
        now = time.perf_counter()
        self.stats.sent(k, now)
        self.ticks.sent(k, now)
        fx, fy = e.contact()
        msgs = state_msgs(stamp, *e.state, e.shaft.phase, e.shaft.omega, fx, fy)
        for pub, topic in ((self.pub_clock, "/clock"), (self.pub_disp, "/rotor/displacement"),
                           (self.pub_vel, "/rotor/velocity"), (self.pub_shaft, "/rotor/shaft"),
                           (self.pub_contact, "/rotor/contact")):
            pub.publish(msgs[topic])

    def publish_diagnostics(self):
        e = self.engine
        level, msg = "OK", "running"
        if e.unbounded:
            level, msg = "ERROR", f"motion unbounded (r/c0 > {e.unbounded_rho:g}): integration stopped"
        elif self.failsafe_on:
            level = "ERROR"
            msg = f"watchdog: no coil currents for {self.since_current} periods, failsafe {self.opt['failsafe']}"
        values = {"sim_time_s": e.k * self.params.control_period_s, "rho": e.rho, "rho_max": e.rho_max,
                  "failsafe": self.failsafe_on, "failsafe_engaged": self.failsafe_engaged,
                  "late_answers": self.ticks.late_answers, **self.stats.summary()}
        self.pub_diag.publish(diagnostic(stamp_from_ns(e.k * self.period_ns), "rotor_sim: simulator", "rotor_sim",
                                         level, msg, values))

    # -- inputs ----------------------------------------------------------------------------
    def on_currents(self, msg: JointState):
        """Coil currents from the controller: validate, then apply or answer lockstep."""
        try:
            currents = np.array(currents_from_msg(msg))
        except ValueError as exc:
            self.stats.dropped += 1
            self.warn.warn(str(exc).split(":")[1], f"dropped: {exc}")
            return
        k_ans = ns_from_stamp(msg.header.stamp) // self.period_ns
        self.stats.answered(k_ans, time.perf_counter())
        realtime = not self.opt["lockstep"]
        if realtime and self.ticks.wall0 is not None and self.engine.k - k_ans > self.opt["max_answer_age_periods"]:
            self.stats.stale += 1
            return
        self.since_current = 0
        if self.failsafe_on:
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
        self.ticks.book.put(k_ans, currents)
        if self.ticks.wall0 is None:
            self.ticks.wall0 = time.perf_counter()  # the loop is closed: start the real-time clock
        else:
            self.run_due_ticks()  # a tick may be waiting for this answer

    def on_timer(self):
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
            self.ticks.drop_backlog(self.engine.k, behind)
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
            self.engine.tick(cur)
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
        self.publish_sample()
        dur = self.opt["duration_s"]
        if dur > 0 and e.k * self.params.control_period_s >= dur - 1e-12:
            self.finished.set_result(True)

    def resend(self):
        """Lockstep: start once the peers are there; republish a sample whose answer is overdue."""
        if not self.started:
            n = self.opt["wait_subscribers"]
            if (min(self.pub_disp.get_subscription_count(), self.pub_vel.get_subscription_count()) >= n
                    and self.count_publishers("/amb/coil_currents") >= 1):
                self.started = True
                self.publish_sample()
        elif (self.opt["lockstep"] or self.ticks.wall0 is None) and not self.engine.unbounded and \
                self.stats.overdue(self.engine.k, time.perf_counter(), self.opt["lockstep_resend_s"]):
            self.publish_sample()

    def apply_changes(self, candidate, opts):
        for key in ("lockstep", "qos_depth", "stats_file", "real_time_factor", "lockstep_resend_s",
                    "answer_wait_periods", "wait_subscribers", "unbounded_rho", "initial_state"):
            if key in opts:
                return f"{key}: cannot change while running"
        try:
            ramp = opts.get("speed_ramp_rad_s2", self.opt["speed_ramp_rad_s2"])
            if candidate.rotor.spin_speed_rad_s != self.params.rotor.spin_speed_rad_s or "speed_ramp_rad_s2" in opts:
                self.engine.set_spin(candidate.rotor.spin_speed_rad_s, ramp)
            self.engine.set_eccentricity(candidate.rotor.eccentricity_m)
        except ValueError as exc:
            return str(exc)
        self.params = candidate
        self.opt.update(opts)
        return None

    def on_exit(self):
        # a reliable reader that is behind gets the rest only while the publisher lives: wait for acks
        deadline = time.monotonic() + 2.0  # for all of them: a reader that died never acknowledges
        for pub in (self.pub_clock, self.pub_disp, self.pub_vel, self.pub_shaft, self.pub_contact, self.pub_diag):
            left = deadline - time.monotonic()
            try:
                if left <= 0 or not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                    break
            except Exception:  # the context may already be shut down: nothing to wait for
                break
        path = self.opt["stats_file"]
        if path:
            doc = {"ticks": self.engine.k, "rho_max": self.engine.rho_max, "unbounded": self.engine.unbounded,
                   "rub_periods": self.engine.rub_periods, "late_answers": self.ticks.late_answers,
                   "failsafe_engaged": self.failsafe_engaged, "superseded_answers": self.ticks.superseded,
                   "late_ticks": self.ticks.late_ticks, **self.stats.summary(with_samples=True)}
            with open(path, "w") as fh:
                json.dump(doc, fh)


def main(args=None):
    return run_node(SimNode, "sim_node", __doc__, OPTIONS, args)


if __name__ == "__main__":
    sys.exit(main())

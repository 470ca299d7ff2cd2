"""``monitor_node``: watches the twin's state topics and summarises them on /diagnostics.

Once a second it publishes the peak radial displacement over the air gap, whether the rotor
touched the stator, and the loop rate.  A missing simulator is reported as STALE; once samples
had arrived, their stopping is an ERROR (``rotor_monitor: input``), and their return an OK.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections import deque

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, Vector3Stamped
from rotor_sim.model.params import ParameterError
from rotor_sim.ros.input_health import InputHealth
from rotor_sim.ros.messages import STATE_FRAME, diagnostic, ns_from_stamp, stamp_from_ns, stamp_is_time
from rotor_sim.ros.node_main import run_node
from rotor_sim.ros.stamp_join import StampJoin
from rotor_sim.ros.topics import (
    DIAGNOSTICS,
    DISPLACEMENT,
    MOTION,
    POINCARE,
    SHAFT,
    VELOCITY,
    period_ns,
    qos_profile,
)
from rotor_sim.ros.twin_node import TwinNode
from sensor_msgs.msg import JointState

from rotor_monitor.live.growth_watch import GrowthWatch
from rotor_monitor.live.live_classifier import ClassHistory, LiveClassifier
from rotor_monitor.live.loop_summary import LoopSummary
from rotor_monitor.live.run_grade import GradeTracker, ZoneLimits
from rotor_monitor.monitor_options import OPTIONS, expected_publishers
from rotor_monitor.motion.window_vote import class_name
from rotor_monitor.record.topic_recorder import SampleSequence, sample_index
from rotor_monitor.ros_tap import Outputs

#: the /diagnostics level of a vibration zone (ISO 14839-2: C limited operation, D damage may occur)
GRADE_LEVELS = {"A": "OK", "B": "OK", "C": "WARN", "D": "ERROR"}
JOIN_MAX = 5000  # samples kept while waiting for their other parts
FIRST_VALUES_MAX = 10000  # displacements kept to tell a resend from a conflicting duplicate


class MonitorNode(TwinNode):
    OPTIONS = OPTIONS

    def __init__(self):
        super().__init__("rotor_monitor")
        self.summary = LoopSummary(self.params.amb.air_gap_m, (self.params.stator.offset_x_m,
                                                               self.params.stator.offset_y_m))
        try:
            limits = ZoneLimits(self.opt["grade_zone_ab"], self.opt["grade_zone_bc"], self.opt["grade_zone_cd"])
        except ValueError as exc:
            raise ParameterError(str(exc).replace("ZoneLimits.", "grade_zone_")) from None
        self.grade = GradeTracker(self.params.amb.air_gap_m, self.params.amb.max_current_a, self.opt["grade_settle_s"],
                                  limits)
        self.period_ns = period_ns(self.params.controller.rate_hz)
        self.stamps = SampleSequence(self.period_ns)  # displacement stamps: what is indexed, a new run
        self.first_values: dict[int, tuple[float, float]] = {}  # k -> the first (x, y) of the newest samples
        self.last_new_sample = time.monotonic()  # when a displacement sample was last indexed
        self.drain_started: float | None = None
        self.drain_indexed = 0  # the recorder's count of indexed samples when the drain last looked
        self.growth = GrowthWatch(self.opt["growth_block_periods"], self.opt["growth_window_blocks"],
                                  self.opt["growth_warn_rate"])
        self.last_report = time.monotonic()
        #: the spin speed of the newest samples (the growth watch's window): growth during a run-up is forced
        self.spin: deque[float] = deque(maxlen=self.opt["growth_block_periods"] * self.opt["growth_window_blocks"])
        qos = qos_profile(self.opt["qos_depth"], self.opt["input_history"])
        self.pub_diag = self.create_publisher(DiagnosticArray, DIAGNOSTICS, qos)
        self.input = InputHealth(self, self.pub_diag, self.opt["stale_after_s"], lambda: DISPLACEMENT,
                                 self.restart_windows)
        self.outputs = Outputs(self, self.opt, self.params, period_ns(self.params.controller.rate_hz),
                               self.grade)  # bag, rerun, and the grade's currents and contact force
        # through the outputs' tap: a topic it records is not subscribed twice
        self.outputs.create_subscription(PointStamped, DISPLACEMENT, self.on_displacement, qos)
        self.outputs.create_subscription(Vector3Stamped, VELOCITY, self.on_velocity, qos)
        if self.opt["classify"]:
            self.live = LiveClassifier.for_rig(self.params, self.opt["window_rev"], self.opt["hop_rev"])
            self.joiner, self.history = StampJoin(("displacement", "velocity", "shaft"), JOIN_MAX), ClassHistory()
            self.pub_motion = self.create_publisher(DiagnosticArray, MOTION, qos)
            self.pub_poincare = self.create_publisher(PointStamped, POINCARE, qos)
            self.outputs.create_subscription(JointState, SHAFT, self.on_shaft, qos)
        self.create_timer(0.1, self.tick)
        self.watch_publishers(expected_publishers(self.opt), self.pub_diag, on_change=self.foreign_changed)
        self.stamps.trust = lambda: self.topic_view(DISPLACEMENT)  # no stream before the simulator's is the run
        if self.outputs.recorder is not None:
            self.outputs.recorder.set_trust(self.topic_view)

    def foreign_changed(self, changes) -> None:
        """A foreign publisher appeared or left: the recorder marks what it receives meanwhile, and no
        jump or restart of the samples is taken while one is on the displacement."""
        self.stamps.suspect = self.publisher_watch.foreign_present(DISPLACEMENT)
        if self.outputs.recorder is not None:
            for c in changes:
                self.outputs.recorder.foreign(c.publisher.topic, c.publisher.as_dict(),
                                              self.publisher_watch.foreign_present(c.publisher.topic))

    def on_displacement(self, msg: PointStamped):
        """One sample.  A refused one (not finite, beyond ``MAX_RHO`` air gaps, or a stamp that cannot
        be indexed, :class:`SampleSequence`) changes nothing but its count; one that may start a new
        run (time back to 0) or jump ahead is held until the samples after it confirm it."""
        if not self.summary.check(msg.point.x, msg.point.y):
            return
        if not stamp_is_time(msg.header.stamp):  # as the recorder: not a time
            self.stamps.refuse("unparsable")
            return
        newest = self.stamps.last_k
        v = self.stamps.add(ns_from_stamp(msg.header.stamp), msg)
        self.took(v, newest)
        if v.refused == "replayed":
            self.check_again(ns_from_stamp(msg.header.stamp) // self.period_ns, msg)

    def took(self, v, newest: int | None = None) -> None:
        """The samples a verdict of :class:`SampleSequence` released (after ``newest``, when a new run)."""
        if v.new_run:
            dropped = self.restart_windows()
            self.get_logger().info(f"simulated time went back from {newest * self.period_ns * 1e-9:.4f} s to "
                                   f"{v.released[0][0] * self.period_ns * 1e-9:.4f} s (a new simulator run): "
                                   f"{dropped}")
        if v.released:
            self.input.sample()
        for k, duplicate, m in v.released:
            if not duplicate:  # a resend is the same sample again
                self.take_displacement(k, m)
            else:
                self.check_again(k, m)

    def tick(self) -> None:
        self.input.check()
        self.took(self.stamps.recheck())  # a held start: a short run may end before a next sample asks

    def check_again(self, k: int, msg: PointStamped) -> None:
        """A sample that came again: a resend has the values of the first; other values are a conflict."""
        first = self.first_values.get(k)
        if first is not None and first != (msg.point.x, msg.point.y):
            self.summary.conflicts += 1
            if self.summary.conflicts == 1:
                self.get_logger().error(f"{DISPLACEMENT}: sample {k} came again with other values: a second "
                                        "publisher (its figures may hold that publisher's samples)")

    def take_displacement(self, k: int, msg: PointStamped):
        """Sample ``k``, indexed: into the summary, the growth watch, Rerun and the classifier."""
        x, y = msg.point.x, msg.point.y
        self.last_new_sample = time.monotonic()
        self.first_values[k] = (x, y)
        if len(self.first_values) > FIRST_VALUES_MAX:
            del self.first_values[next(iter(self.first_values))]
        self.summary.add(k * self.period_ns * 1e-9, x, y)
        self.grade.displacement(k * self.period_ns * 1e-9, x, y)
        if self.growth.newest_k is None or k >= self.growth.newest_k:  # a hole filled late is not a new run
            if self.growth.add(k, math.hypot(x, y) / self.params.amb.air_gap_m):
                self.publish_growth(msg.header.stamp)
        self.outputs.displacement(msg)
        self.join("displacement", msg.header.stamp, (x, y))

    def refused(self, part: str, stamp, values) -> bool:
        """A velocity or shaft sample whose values are not finite or whose stamp cannot be indexed:
        counted in the summary (``refused_samples``: ``<part>_<reason>``) and not joined."""
        reason = None if all(map(math.isfinite, values)) else "non_finite"
        if reason is None and not stamp_is_time(stamp):
            reason = "unparsable"
        if reason is None:
            _, reason = sample_index(ns_from_stamp(stamp), self.period_ns)
        if reason is not None:
            self.summary.refuse(f"{part}_{reason}")
        return reason is not None

    def on_velocity(self, msg: Vector3Stamped):
        """Velocity samples: joined with their displacement for the classifier."""
        if not self.refused("velocity", msg.header.stamp, (msg.vector.x, msg.vector.y)):
            self.input.sample()
            self.join("velocity", msg.header.stamp, (msg.vector.x, msg.vector.y))

    def on_shaft(self, msg: JointState):
        """Shaft phase of a sample, for the stroboscopic section."""
        if len(msg.position) != 1:
            self.summary.refuse("shaft_malformed")
        elif not self.refused("shaft", msg.header.stamp, (msg.position[0],)):
            self.input.sample()
            if len(msg.velocity) >= 1 and math.isfinite(msg.velocity[0]):
                self.spin.append(float(msg.velocity[0]))
            self.join("shaft", msg.header.stamp, (msg.position[0],))

    def restart_windows(self) -> str:
        """A restarted simulator: the classifier's window, the growth watch and the half-joined
        samples belong to the old run (the recording and the run's totals go on)."""
        self.summary.new_run()
        self.first_values.clear()
        self.growth.reset()
        if self.opt["classify"]:
            self.live = LiveClassifier.for_rig(self.params, self.opt["window_rev"], self.opt["hop_rev"])
            self.joiner.clear()
        return "classifier window restarted"

    def spinning_up(self) -> bool:
        """Did the spin speed change by more than 1 % over the growth watch's window (a run-up)?"""
        return len(self.spin) >= 2 and abs(self.spin[-1] - self.spin[0]) > 0.01 * max(abs(self.spin[-1]), 1.0)

    def publish_growth(self, stamp):
        """The growth watch changed state: WARN while the orbit grows exponentially, OK when it stops."""
        g = self.growth
        if g.state == "growing" and self.spinning_up():
            level = "OK"  # the unbalance response grows with Ω²: forced, not a loss of stability
            text = (f"orbit growing x{g.rate:.4f} per period while the spin speed changes ({self.spin[0]:.1f} → "
                    f"{self.spin[-1]:.1f} rad/s over the window): the forced response of a run-up")
            self.get_logger().info(text)
        elif g.state == "growing":
            ttc = g.periods_to_stator()
            level = "WARN"
            text = (f"orbit growing: envelope x{g.rate:.4f} per period over the last "
                    f"{g.block_periods * g.window_blocks} periods" +
                    (f", the stator in about {ttc:.0f} periods at this rate" if ttc is not None else ""))
            self.get_logger().warning(text)
        else:
            level, text = "OK", f"orbit no longer growing (x{g.rate_recent:.4f} per period)"
            self.get_logger().info(text)
        self.pub_diag.publish(diagnostic(stamp, "rotor_monitor: growth", "rotor_monitor", level, text, g.values()))

    def join(self, part: str, stamp, values):
        if not self.opt["classify"]:
            return
        k = ns_from_stamp(stamp)
        d = self.joiner.add(part, k, values)
        if d is None:
            return
        self.live.add(k * 1e-9, *d["displacement"], *d["velocity"], d["shaft"][0])
        if self.live.due():
            self.publish_class(*self.live.classify())

    def publish_class(self, res, pt, pz):
        """The window's verdict on /monitor/motion, its new Poincaré points, a change on /diagnostics."""
        self.outputs.conclusions(res, pt, pz, self.live.buf)  # and to Rerun, with the window for its spectrum
        for t, z in zip(pt, pz):
            p = PointStamped()
            p.header.stamp, p.header.frame_id = stamp_from_ns(int(round(t * 1e9))), STATE_FRAME
            p.point.x, p.point.y = float(z.real), float(z.imag)
            self.pub_poincare.publish(p)
        if res is None:
            return
        self.grade.motion(class_name(res.cls, res.period))
        ev = res.evidence
        values = {"period": res.period if res.period is not None else "none", "confidence": res.confidence,
                  "reason": res.reason, "cluster_count": ev.cluster_count, "broadband": ev.broadband,
                  "zero_one_K": ev.zero_one_K if ev.zero_one_K is not None else "none",
                  "rub_fraction": ev.rub_fraction, "rho_max": ev.rho_max, "window_start_s": res.t_start}
        stamp = stamp_from_ns(int(round(res.t_end * 1e9)))
        msg = diagnostic(stamp, "rotor_monitor: motion class", "rotor_monitor", "OK", class_name(res.cls, res.period),
                         values)
        self.pub_motion.publish(msg)
        if self.history.add(res):
            level = "OK" if res.cls == "periodic" and not ev.rub_fraction else "WARN"
            text = f"motion class now {res.cls}" + (f" (period {res.period})" if res.period else "")
            self.pub_diag.publish(diagnostic(stamp, "rotor_monitor: motion class", "rotor_monitor", level, text,
                                             values))

    def diagnostics_period_s(self) -> float:
        return self.opt["summary_period_s"]

    def publish_diagnostics(self):
        """Publish the summary of the last ``summary_period_s`` (once a second by default)."""
        now = time.monotonic()
        win = self.summary.window(now - self.last_report)
        self.last_report = now
        if self.input.state != "fresh":
            level, text = "STALE", ("waiting for the simulator: no displacement yet" if self.input.state == "waiting"
                                    else "no displacement from the simulator")
        elif win["rub"]:
            level, text = "WARN", f"rub: peak r/c0 = {win['peak_rho']:.3f}"
        else:
            level, text = "OK", f"no rub: peak r/c0 = {win['peak_rho']:.3f}"
        self.pub_diag.publish(diagnostic(self.sim_stamp(), "rotor_monitor: motion", "rotor_monitor",
                                         level, text, win))
        g = self.grade.result()
        values = {k: v for k, v in g.as_dict().items() if not isinstance(v, (dict, list, tuple))}
        self.pub_diag.publish(diagnostic(self.sim_stamp(), "rotor_monitor: grade", "rotor_monitor",
                                         GRADE_LEVELS.get(g.zone, "OK"), g.describe(), values))
        self.input.repeat()  # while stale, like the summary (logged once)

    def apply_changes(self, candidate, opts):
        super().apply_changes(candidate, opts)
        self.input.watch.stale_after_s = self.opt["stale_after_s"]
        return None

    def sim_time_ns(self) -> int:
        return (self.stamps.last_k or 0) * self.period_ns  # the newest sample of the current run

    def draining(self) -> bool:
        """Stopping: go on (at most ``drain_s``) while a sample of the run may still come: one was
        indexed by the recorder (any topic) in the last ``drain_quiet_s``, or a topic is short of the
        run's last sample (``run_end_s``) while its expected publisher is still on the graph (waiting,
        ``exit_flush_s``, until this node took what it sent)."""
        now = time.monotonic()
        rec = self.outputs.recorder
        if rec is not None and rec.indexed != self.drain_indexed:
            self.drain_indexed, self.last_new_sample = rec.indexed, now
        if self.drain_started is None:
            self.drain_started = now
            if self.opt["drain_s"] > 0:
                self.get_logger().info(f"stopping: taking the queued samples first (up to {self.opt['drain_s']:g} s)")
        if now - self.drain_started >= self.opt["drain_s"]:
            return False
        return now - self.last_new_sample < self.opt["drain_quiet_s"] or bool(self.awaited_topics())

    def awaited_topics(self) -> list[str]:
        """The recorded topics short of the run's last sample whose expected publisher is still there."""
        rec, end_s, watch = self.outputs.recorder, self.opt["run_end_s"], self.publisher_watch
        if rec is None or end_s <= 0:
            return []
        last_k = round(end_s * 1e9 / self.period_ns) - 1  # the controller's last answer may come after the stop
        return [t for t in rec.short_of(last_k) if t in watch.topics and watch.expected_present(t)]

    def on_exit(self):
        self.took(self.stamps.recheck(final=True))
        recording = self.outputs.close()  # finish the bag (summary, drops) and the .rrd
        if self.opt["summary_file"]:
            with open(self.opt["summary_file"], "w") as fh:
                cls = self.history.summary() if self.opt["classify"] else None
                g = self.grade.result()
                json.dump({**self.summary.totals(), "unindexed_stamps": self.stamps.unindexed_counts(),
                           "classification": cls, "recording": recording,
                           "grade": {**g.as_dict(), "text": g.describe()},
                           "foreign_publishers": self.publisher_watch.summary()}, fh, indent=2, default=str)


def main(args=None):
    return run_node(MonitorNode, "monitor_node", __doc__, args)


if __name__ == "__main__":
    sys.exit(main())

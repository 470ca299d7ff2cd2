"""``monitor_node``: watches the twin's state topics and summarises them on /diagnostics.

Once a second it publishes the peak radial displacement over the air gap, whether the rotor
touched the stator, and the loop rate.  A missing simulator is reported as STALE.
"""

from __future__ import annotations

import json
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped, Vector3Stamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rotor_sim.ros_convert import diagnostic, ns_from_stamp, period_ns
from rotor_sim.ros_main import run_node
from rotor_sim.ros_params import Option, declare_options, declare_twin_params, on_set_validator

from .loop_summary import LoopSummary
from .ros_tap import RERUN_MODES, Outputs

OPTIONS = (
    Option("summary_period_s", 1.0, "s", "wall time between /diagnostics summaries", 0.05, 3600.0),
    Option("stale_after_s", 2.0, "s", "report STALE when no displacement arrived for this long", 0.1, 3600.0),
    Option("qos_depth", 1000, "1", "history depth of every topic (reliable QoS)", 1, 100000),
    Option("summary_file", "", "", "write the run's summary (JSON) here on exit; empty = do not"),
    Option("record_dir", "", "", "record record_topics into this rosbag2 (MCAP) bag directory, which must not "
           "exist yet; empty = do not record (docs/RECORDING.md)"),
    Option("record_topics", "/clock,/rotor/displacement,/rotor/velocity,/rotor/shaft,/rotor/contact,"
           "/amb/coil_currents,/diagnostics", "", "topics to record, comma-separated (any topic: an unknown one "
           "is subscribed once a publisher appears)"),
    Option("record_compression", "zstd", "", "compression of the bag's chunks", choices=("zstd", "lz4", "none")),
    Option("record_chunk_bytes", 1048576, "B", "close a chunk at this size", 1024, 1 << 30),
    Option("record_flush_s", 0.5, "s", "close a chunk at least this often: after a SIGKILL the bag holds all "
           "but this last interval", 0.01, 60.0),
    Option("rerun", "save", "", "stream to Rerun: save (.rrd, rerun_file), serve (gRPC on 127.0.0.1:rerun_port), "
           "connect (rerun_url), spawn (a viewer), off", choices=RERUN_MODES),
    Option("rerun_file", "", "", "save mode: the .rrd; empty = twin.rrd next to record_dir (no .rrd when not "
           "recording)"),
    Option("rerun_url", "", "", "connect mode: rerun+http://HOST:PORT/proxy; empty = the local viewer"),
    Option("rerun_port", 9876, "1", "serve mode: port of the gRPC server (bound to 127.0.0.1 only)", 1, 65535),
    Option("nice", 0, "1", "raise this process's nice value at start: the monitor only observes the loop, so "
           "the simulator and the controller keep the CPU they need (rotor-twin run: 10)", 0, 19),
)


class MonitorNode(Node):
    def __init__(self):
        super().__init__("rotor_monitor")
        self.params = declare_twin_params(self)
        self.opt = declare_options(self, OPTIONS)
        self.summary = LoopSummary(self.params.amb.air_gap_m)
        self.last_rx = None
        self.velocity_samples = 0
        self.last_report = time.monotonic()
        qos = QoSProfile(depth=self.opt["qos_depth"], reliability=ReliabilityPolicy.RELIABLE)
        self.pub_diag = self.create_publisher(DiagnosticArray, "/diagnostics", qos)
        self.outputs = Outputs(self, self.opt, self.params, period_ns(self.params.controller.rate_hz))  # bag, rerun
        # through the outputs' tap: a topic it records is not subscribed twice
        self.outputs.create_subscription(PointStamped, "/rotor/displacement", self.on_displacement, qos)
        self.outputs.create_subscription(Vector3Stamped, "/rotor/velocity", self.on_velocity, qos)
        on_set_validator(self, OPTIONS, lambda: self.params, frozenset(), self.apply_changes)
        self.timer = self.create_timer(self.opt["summary_period_s"], self.report)

    def on_displacement(self, msg: PointStamped):
        """Accumulate one sample."""
        self.summary.add(ns_from_stamp(msg.header.stamp) * 1e-9, msg.point.x, msg.point.y)
        self.last_rx = time.monotonic()
        self.outputs.displacement(msg)

    def on_velocity(self, msg: Vector3Stamped):
        """Velocity samples are counted (recorded from the recording issue on)."""
        self.velocity_samples += 1

    def report(self):
        """Publish the once-a-second summary."""
        now = time.monotonic()
        win = self.summary.window(now - self.last_report)
        self.last_report = now
        if self.last_rx is None or now - self.last_rx > self.opt["stale_after_s"]:
            level, text = "STALE", "no displacement from the simulator"
        elif win["rub"]:
            level, text = "WARN", f"rub: peak r/c0 = {win['peak_rho']:.3f}"
        else:
            level, text = "OK", f"no rub: peak r/c0 = {win['peak_rho']:.3f}"
        self.pub_diag.publish(diagnostic(self.get_clock().now().to_msg(), "rotor_monitor: motion", "rotor_monitor",
                                         level, text, win))

    def apply_changes(self, candidate, opts):
        if set(opts) - {"stale_after_s"}:
            return f"{', '.join(sorted(set(opts) - {'stale_after_s'}))}: cannot change while running"
        self.opt.update(opts)
        return None

    def on_exit(self):
        recording = self.outputs.close()  # finish the bag (summary, drops) and the .rrd
        if self.opt["summary_file"]:
            with open(self.opt["summary_file"], "w") as fh:
                json.dump({**self.summary.totals(), "recording": recording}, fh, indent=2)


def main(args=None):
    return run_node(MonitorNode, "monitor_node", __doc__, OPTIONS, args)


if __name__ == "__main__":
    sys.exit(main())

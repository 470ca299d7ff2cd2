"""The monitor node's options (ROS parameters besides the twin set): name, default, unit,
description and accepted range, one table (docs/PARAMETERS.md is generated from it, through
``rotor_monitor.monitor_node``, which declares them); as ``rotor_sim/sim_options.py`` for the simulator."""

from __future__ import annotations

from rotor_sim.ros.parameters import (
    Option,
    exit_flush_option,
    expected_simulators_option,
    input_history_option,
    run_end_option,
)
from rotor_sim.ros.publisher_watch import names
from rotor_sim.ros.topics import COIL_CURRENTS, DIAGNOSTICS, MOTION, PER_SAMPLE_TOPICS, POINCARE, REPLAY_NODE, TOPICS

from rotor_monitor.record.topic_recorder import RECORDED_TOPICS
from rotor_monitor.viz.modes import MODES as RERUN_MODES

OPTIONS = (
    Option("summary_period_s", 1.0, "s", f"wall time between {DIAGNOSTICS} summaries", 0.05, 3600.0),
    Option("stale_after_s", 1.0, "s", "no displacement for this long (wall time): the summary is STALE and, once "
           "samples had arrived, an ERROR names the stale topic (an OK follows when they resume)", 0.05, 3600.0,
           live=True),
    Option("qos_depth", 1000, "1", "history depth of every topic (reliable QoS)", 1, 100000),
    input_history_option(),
    run_end_option(),
    exit_flush_option(),
    Option("summary_file", "", "", "write the run's summary (JSON) here on exit; empty = do not"),
    Option("record_dir", "", "", "record record_topics into this rosbag2 (MCAP) bag directory, which must not "
           "exist yet; empty = do not record (docs/RECORDING.md)"),
    Option("record_topics", ",".join(RECORDED_TOPICS), "", "topics to record, comma-separated (any topic: an "
           "unknown one is subscribed once a publisher appears)"),
    Option("record_compression", "zstd", "", "compression of the bag's chunks", choices=("zstd", "lz4", "none")),
    Option("record_chunk_bytes", 1048576, "B", "close a chunk at this size", 1024, 1 << 30),
    Option("record_flush_s", 0.5, "s", "close a chunk at least this often: after a SIGKILL the bag holds all "
           "but this last interval", 0.01, 60.0),
    Option("record_max_duration_s", 60.0, "s", "begin a new split of the bag after this much simulated time, as "
           "ros2 bag record --max-bag-duration: each closed split is listed in metadata.yaml and opens on its own "
           "after a crash; 0 = never", 0.0, 86400.0),
    Option("record_max_size_mb", 0.0, "MB", "begin a new split of the bag when its file reaches this size (10^6 B), "
           "as ros2 bag record --max-bag-size; 0 = no limit", 0.0, 1e6),
    Option("rerun", "save", "", "stream to Rerun: save (.rrd, rerun_file), serve (gRPC on 127.0.0.1:rerun_port), "
           "connect (rerun_url), spawn (a viewer), off", choices=RERUN_MODES),
    Option("rerun_file", "", "", "save mode: the .rrd; empty = twin.rrd next to record_dir (no .rrd when not "
           "recording)"),
    Option("injection_plan", "", "", "commissioning (rotor-twin commission): the simulator's test-signal plan, JSON; "
           "the sensitivity measured so far is drawn in Rerun (/commissioning/...); empty = none"),
    Option("rerun_url", "", "", "connect mode: rerun+http://HOST:PORT/proxy; empty = the local viewer"),
    Option("rerun_port", 9876, "1", "serve mode: port of the gRPC server (bound to 127.0.0.1 only)", 1, 65535),
    Option("rerun_batch_s", 0.0, "s", "simulated time per batch sent to Rerun; 0 = 10 s for save (a .rrd keeps an "
           "index entry of every batch in memory until it is closed), 0.25 s for a viewer", 0.0, 60.0),
    Option("grade_settle_s", 0.0, "s", "simulated time after which the displacement counts for the ISO 14839-2 "
           "vibration zone (steady operation: rotor-twin run gives the run-up and a second); peak r/c0, contacts and "
           "currents count from the start (docs/GRADING.md)", 0.0, 1e6),
    Option("grade_zone_ab", 0.3, "1", "zone A/B boundary: the largest radial displacement D_max as a fraction of "
           "the minimum clearance C_min = c0 (ISO 14839-2's commonly cited value, docs/GRADING.md)", 0.001, 1.0),
    Option("grade_zone_bc", 0.4, "1", "zone B/C boundary, fraction of C_min (> grade_zone_ab)", 0.001, 1.0),
    Option("grade_zone_cd", 0.5, "1", "zone C/D boundary, fraction of C_min (> grade_zone_bc)", 0.001, 1.0),
    Option("classify", True, "", f"classify the motion live on sliding windows ({MOTION}, {POINCARE})"),
    Option("window_rev", 128.0, "rev", "classification window, shaft revolutions (docs/CLASSIFIER.md)", 32.0, 100000.0),
    Option("hop_rev", 32.0, "rev", "revolutions between two classifications", 1.0, 100000.0),
    Option("growth_warn_rate", 1.002, "1/period", "WARN when the orbit's envelope grows by at least this factor per "
           "control period, sustained over the window (a live estimate of the loop's spectral radius; "
           "docs/TOPICS.md)", 1.0001, 2.0),
    Option("growth_block_periods", 10, "1", "growth watch: control periods per block (each block keeps its peak "
           "r/c0)", 1, 100000),
    Option("growth_window_blocks", 10, "1", "growth watch: blocks in the window the growth rate is fitted over",
           4, 10000),
    Option("expected_controllers", "rotor_controller", "", f"node names (comma-separated) accepted as publishers of "
           f"{COIL_CURRENTS}, as the simulator's option; any other publisher of a per-sample topic than the "
           "topic table's is reported as foreign"),
    expected_simulators_option("a foreign publisher's samples are recorded, but never start the run's index when "
                               "it is alone (docs/RECORDING.md)"),
    Option("drain_s", 0.0, "s", "asked to stop (SIGINT/SIGTERM), keep taking the samples still queued for up to "
           "this long, until no new sample of the run came for drain_quiet_s, then close the bag: a monitor behind "
           "the loop (a lockstep run, a flood) records the run to its end (rotor-twin run: 30 when recording); "
           "0 = stop at once", 0.0, 3600.0),
    Option("drain_quiet_s", 0.5, "s", "the drain ends once no new displacement sample was indexed for this long",
           0.05, 60.0),
    Option("nice", 0, "1", "raise this process's nice value at start: the monitor only observes the loop, so "
           "the simulator and the controller keep the CPU they need (rotor-twin run: 10)", 0, 19),
)


def expected_publishers(opt) -> dict[str, tuple[str, ...]]:
    """The node names the monitor accepts on each per-sample topic it watches: the topic table's,
    ``rotor-twin replay``'s, and the options' controllers (on the answers) or simulators (the rest)."""
    ctrl, sims = names(opt["expected_controllers"]), names(opt["expected_simulators"])
    return {t: (*TOPICS[t].publishers, REPLAY_NODE, *(ctrl if t == COIL_CURRENTS else sims))
            for t in sorted(PER_SAMPLE_TOPICS)}

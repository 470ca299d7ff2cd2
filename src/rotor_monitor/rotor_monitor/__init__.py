"""rotor_monitor: motion classification, recording, Rerun, sweeps and the command line.

Folders: ``motion/`` (series, Poincaré section, spectrum, 0-1 test, the window classifier),
``sweeps/`` (bifurcation, reference labels, dense orbits, figures), ``record/`` (bag writer,
reader, recovery, message definitions, the topic recorder), ``viz/`` (Rerun), ``live/`` (what
the node runs without rclpy: live classifier, growth watch, loop summary), ``launch/`` (the
parameters file and the node supervisor), ``cli/`` (one module per command).
``monitor_node`` is the node; ``ros_tap`` its raw subscriptions.
"""

from __future__ import annotations

from rotor_sim.lazy_api import lazy_exports

_EXPORTS = {
    "MotionSeries": "rotor_monitor.motion.series",
    "make_series": "rotor_monitor.motion.series",
    "load_series": "rotor_monitor.motion.series_files",
    "classify_series": "rotor_monitor.motion.classifier",
    "classify_window": "rotor_monitor.motion.classifier",
    "Verdict": "rotor_monitor.motion.classifier",
    "WindowResult": "rotor_monitor.motion.classifier",
    "sweep": "rotor_monitor.sweeps.bifurcation",
    "BagWriter": "rotor_monitor.record.bag_writer",
    "read_bag": "rotor_monitor.record.bag_reader",
    "TopicRecorder": "rotor_monitor.record.topic_recorder",
    "RerunStream": "rotor_monitor.viz.rerun_stream",
    "open_stream": "rotor_monitor.viz.rerun_stream",
    "LiveClassifier": "rotor_monitor.live.live_classifier",
    "Supervisor": "rotor_monitor.launch.supervisor",
    "write_params_file": "rotor_monitor.launch.params_file",
}
__all__ = sorted(_EXPORTS)

__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)

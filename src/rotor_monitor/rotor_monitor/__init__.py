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

_API = {  # module: the public names it holds
    "rotor_monitor.motion.series": ("MotionSeries", "make_series"),
    "rotor_monitor.motion.series_files": ("load_series",),
    "rotor_monitor.motion.classifier": ("classify_series", "classify_window", "Verdict", "WindowResult"),
    "rotor_monitor.sweeps.bifurcation": ("sweep",),
    "rotor_monitor.record.bag_writer": ("BagWriter",),
    "rotor_monitor.record.bag_reader": ("read_bag",),
    "rotor_monitor.record.topic_recorder": ("TopicRecorder",),
    "rotor_monitor.viz.rerun_stream": ("RerunStream", "open_stream"),
    "rotor_monitor.live.live_classifier": ("LiveClassifier",),
    "rotor_monitor.launch.supervisor": ("Supervisor",),
    "rotor_monitor.launch.params_file": ("write_params_file",),
}
__all__ = sorted(name for names in _API.values() for name in names)

__getattr__, __dir__ = lazy_exports(__name__, _API)

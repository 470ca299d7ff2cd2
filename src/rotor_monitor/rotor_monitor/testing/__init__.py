"""A harness for tests of the twin, and of your own code against it (docs/TESTING.md).

``twin(...)`` runs ``rotor-twin run`` as a context manager on a fresh ROS domain and hands back a
:class:`TwinResult`; :class:`RosSession` (the ``ros_domain`` fixture), :class:`Nodes` and
:class:`TopicListener` start the twin's nodes one by one and listen to them; ``fresh_domain_id``
and ``ros_env`` give a process a domain of its own with discovery on localhost only;
``local_dask_cluster`` starts a throw-away Dask scheduler and workers for ``rotor-twin map --scheduler``.  The pytest
fixtures ``twin_factory`` and ``ros_domain`` come from :mod:`rotor_monitor.testing.pytest_plugin`,
registered as the ``rotor_twin`` pytest plugin.  Nothing here imports rclpy until a listener is made.
"""

from __future__ import annotations

from rotor_sim.lazy_api import lazy_exports

_API = {  # module: the public names it holds
    "rotor_monitor.testing.twin_run": ("twin", "TwinRun", "default_timeout_s"),
    "rotor_monitor.testing.twin_result": ("TwinResult",),
    "rotor_monitor.testing.session": ("RosSession",),
    "rotor_monitor.testing.node_processes": ("Nodes", "CONTROLLER", "MONITOR", "SIM"),
    "rotor_monitor.testing.listener": ("TopicListener",),
    "rotor_monitor.testing.ros_domain": ("fresh_domain_id", "release_domain", "ros_env", "NoFreeDomain"),
    "rotor_monitor.testing.dask_cluster": ("local_dask_cluster",),
}
__all__ = sorted(name for names in _API.values() for name in names)

__getattr__, __dir__ = lazy_exports(__name__, _API)

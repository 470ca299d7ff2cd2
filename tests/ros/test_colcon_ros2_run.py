"""The workspace builds with colcon and the installed executables run the way ``ros2 run`` runs them.

``colcon build`` on ``ros_ws`` (build, install and log bases in a temporary directory), then:
the install layout ``ros2 run`` and the ament index rely on; ``<pkg>/<exe>`` resolved through
``AMENT_PREFIX_PATH`` exactly as ros2run does (``<prefix>/lib/<pkg>/<exe>``, executable); the
three installed nodes started with ``--ros-args --params-file ros_ws/config/default.yaml`` from an
environment made by sourcing ``install/local_setup.bash``, each importing its code from the
install (checked in the process's own import trace), and together closing the loop: sample k on
/rotor/displacement stamped k T, its answer on /amb/coil_currents, the monitor's summary on
/diagnostics.  This machine has no ros2cli, so the resolution is done here with ament_index_python.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

import pytest
from rotor_sim.model.params import load_params
from rotor_sim.ros.topics import COIL_CURRENTS, DIAGNOSTICS, DISPLACEMENT

ROOT = Path(__file__).resolve().parents[2]
VENV_BIN = ROOT / ".venv" / "bin"
COLCON = VENV_BIN / "colcon"
PARAMS = ROOT / "ros_ws" / "config" / "default.yaml"
NODES = {"rotor_sim": "sim_node", "rotor_controller": "controller_node", "rotor_monitor": "monitor_node"}
PERIOD_NS = round(1e9 / load_params(PARAMS).controller.rate_hz)  # T in ns, as the simulator stamps

pytestmark = [
    pytest.mark.ros,
    pytest.mark.timeout(240),
    pytest.mark.skipif(not COLCON.exists(), reason="colcon is not installed in .venv"),
]


def _build_env(home: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"  # generated shebangs: the venv python
    env["COLCON_HOME"] = str(home)  # no user defaults.yaml / mixins
    for var in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "CMAKE_PREFIX_PATH"):
        env.pop(var, None)  # nothing from an outer workspace
    return env


@pytest.fixture(scope="module")
def install(tmp_path_factory) -> Path:
    """``colcon build`` of ros_ws into a temporary directory; the install base."""
    base = tmp_path_factory.mktemp("colcon")
    argv = [str(COLCON), "--log-base", str(base / "log"), "build", "--base-paths", "ros_ws/src",
            "--build-base", str(base / "build"), "--install-base", str(base / "install"),
            "--event-handlers", "console_cohesion+"]
    out = subprocess.run(argv, cwd=ROOT, env=_build_env(base / "colcon_home"), capture_output=True, text=True,
                         timeout=180)
    assert out.returncode == 0, f"colcon build failed:\n{out.stdout[-6000:]}\n{out.stderr[-3000:]}"
    for pkg in NODES:
        assert f"Finished <<< {pkg}" in out.stdout, out.stdout
    return base / "install"


@pytest.fixture(scope="module")
def sourced_env(install) -> dict[str, str]:
    """The environment after ``source install/local_setup.bash`` (what a user does before ros2 run)."""
    env = _build_env(install.parent / "colcon_home")
    out = subprocess.run(["bash", "-c", 'source "$1/local_setup.bash" && env -0', "bash", str(install)],
                         env=env, capture_output=True, timeout=60)
    assert out.returncode == 0, out.stderr.decode(errors="replace")
    sourced = dict(item.split("=", 1) for item in out.stdout.decode().split("\0") if "=" in item)
    return sourced


def test_install_layout_is_what_ros2_run_expects(install):
    venv_python = str(VENV_BIN / "python")
    for pkg, exe in NODES.items():
        prefix = install / pkg
        script = prefix / "lib" / pkg / exe
        assert script.is_file() and os.access(script, os.X_OK), f"{script} missing or not executable"
        shebang = script.read_text().splitlines()[0]
        assert shebang.startswith("#!") and Path(shebang[2:].strip()).parent == Path(venv_python).parent, shebang
        assert (prefix / "share" / pkg / "package.xml").is_file()
        assert f"<name>{pkg}</name>" in (prefix / "share" / pkg / "package.xml").read_text()
        assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / pkg).is_file()
        site = list((prefix / "lib").glob(f"python3*/site-packages/{pkg}/__init__.py"))
        assert len(site) == 1, f"{pkg}: installed Python package not found under {prefix / 'lib'}"
    # the command-line tool is installed too, next to the monitor node
    assert os.access(install / "rotor_monitor" / "lib" / "rotor_monitor" / "rotor-twin", os.X_OK)
    # and the fault-injection relay next to the controller (docs/TOPICS.md)
    assert os.access(install / "rotor_controller" / "lib" / "rotor_controller" / "fault_relay", os.X_OK)


RESOLVE = r"""
import importlib, json, os, sys
from ament_index_python.packages import get_package_prefix
out = {}
for pkg, exe in json.loads(sys.argv[1]).items():
    path = os.path.join(get_package_prefix(pkg), "lib", pkg, exe)  # ros2run's get_executable_path
    out[pkg] = {"exe": path if os.path.isfile(path) and os.access(path, os.X_OK) else None,
                "module": importlib.import_module(pkg).__file__}
print(json.dumps(out))
"""


def test_sourced_workspace_resolves_like_ros2_run(install, sourced_env):
    out = subprocess.run([str(VENV_BIN / "python"), "-c", RESOLVE, json.dumps(NODES)], env=sourced_env,
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    found = json.loads(out.stdout)
    for pkg, exe in NODES.items():
        assert found[pkg]["exe"] == str(install / pkg / "lib" / pkg / exe)
        # the sourced PYTHONPATH puts the install ahead of the editable checkout in .venv
        assert Path(found[pkg]["module"]).is_relative_to(install / pkg), found[pkg]["module"]


def _twin_sources(log: str) -> list[str]:
    """Source files of the three packages that a process loaded (from its ``PYTHONVERBOSE`` trace)."""
    pkgs = "|".join(NODES)
    return re.findall(rf"^# code object from '?([^'\n]*/(?:{pkgs})/\w+\.py)'?$", log, flags=re.M)


def test_installed_nodes_close_the_loop(install, sourced_env, ros):
    """The three installed executables, started as ros2 run starts them, close the loop."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PointStamped
    from sensor_msgs.msg import JointState

    # the sourced workspace instead of the test's own environment, on the test's isolated domain
    ros.nodes.env = dict(sourced_env, **{k: v for k, v in ros.env.items() if k.startswith(("ROS_", "RCUTILS_"))},
                         PYTHONUNBUFFERED="1", PYTHONVERBOSE="1")  # verbose: the import trace, checked below
    assert ros.nodes.env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    rec = ros.recorder({DISPLACEMENT: PointStamped, COIL_CURRENTS: JointState,
                        DIAGNOSTICS: DiagnosticArray})
    for pkg, exe in NODES.items():
        ros.nodes.start_argv(pkg, [str(install / pkg / "lib" / pkg / exe), "--ros-args", "--params-file", str(PARAMS)])
    procs = {pkg: ros.nodes[pkg] for pkg in NODES}

    def tails():
        return "\n".join(f"--- {pkg} (exit {p.returncode}):\n" + "\n".join(
            ln for ln in p.read_log().splitlines() if not ln.startswith(("#", "import ")))[-3000:]
            for pkg, p in procs.items())

    def closed(r):
        status = [s for m in r.get(DIAGNOSTICS) for s in m.status]
        # the monitor past STALE: it is receiving the displacement too
        monitor_sees = any(s.hardware_id == "rotor_monitor" and s.level != s.STALE for s in status)
        return (len(r.get(DISPLACEMENT)) >= 50 and len(r.get(COIL_CURRENTS)) >= 50
                and monitor_sees and {s.hardware_id for s in status} >= set(NODES))

    rec.wait_for(lambda r: closed(r) or any(p.returncode is not None for p in procs.values()), timeout=60.0)
    counts = {t: len(rec.get(t)) for t in rec.msgs}
    assert closed(rec), f"no closed loop within 60 s, received {counts}:\n{tails()}"
    for topic in (DISPLACEMENT, COIL_CURRENTS):  # sample k and its answer: stamp k T
        stamps = [m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in rec.get(topic)]
        assert all(ns % PERIOD_NS == 0 for ns in stamps), f"{topic}: not stamped on multiples of T"
    cur = rec.get(COIL_CURRENTS)[-1]
    assert len(cur.effort) == 4 and cur.header.frame_id == "amb_stator"

    ros.nodes.stop_all()
    for pkg, p in procs.items():
        assert p.returncode == 0, f"{pkg} did not stop cleanly on SIGINT:\n" + tails()
    for pkg, exe in NODES.items():  # every module of the twin came from the install, none from src/
        loaded = _twin_sources(ros.nodes.log(pkg))
        assert any(f.endswith(f"/{pkg}/{exe}.py") for f in loaded), f"{pkg}: no import trace of {exe}.py"
        assert all(Path(f).is_relative_to(install) for f in loaded), [f for f in loaded
                                                                     if not Path(f).is_relative_to(install)]

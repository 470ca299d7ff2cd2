"""The harness users test with (rotor_monitor.testing, docs/TESTING.md): ``twin()`` runs
``rotor-twin run`` and reads back its result; it leaves no process behind, when the body raises
too; domain claims keep two processes apart; and the ``twin_factory`` fixture works in a fresh
virtual environment that installs only the three packages, from a test file outside this
repository, with no conftest.  35-50 s on the 2-core machine (a: 10-25 s, b: 2-5 s, c: 18-22 s).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import textwrap
import time
from pathlib import Path

import pytest
from rotor_monitor.motion.window_rule import CLASSES
from rotor_monitor.record.bag_reader import read_bag
from rotor_monitor.testing import twin
from rotor_monitor.testing.ros_domain import held_domains
from support import rrd_tools

pytestmark = [pytest.mark.ros, pytest.mark.timeout(300)]
REPO = Path(__file__).resolve().parents[2]
PACKAGES = ("rotor_sim", "rotor_controller", "rotor_monitor")


def gone(pids: list[int], timeout_s: float = 5.0) -> bool:
    """True once none of ``pids`` is a live process (zombies count as gone)."""
    deadline = time.monotonic() + timeout_s
    while True:
        alive = []
        for pid in pids:
            try:
                state = Path(f"/proc/{pid}/stat").read_bytes().rsplit(b")", 1)[1].split()[0]
            except OSError:
                continue
            if state != b"Z":
                alive.append(pid)
        if not alive or time.monotonic() > deadline:
            return not alive
        time.sleep(0.05)


def test_a_lockstep_run_and_its_result(tmp_path):
    out = tmp_path / "run"
    # start at speed: the monitor's first window (128 revolutions of 65 rev/s) closes at 1.96 s of the 2
    with twin(preset="off", lockstep=True, duration_s=2, out_dir=out, extra_args=["--run-up", "0"]) as run:
        assert run.wait_started(120), (out / "rotor-twin.log").read_text()
        assert run.params_file == out / "params.yaml"
        assert run.env["ROS_DOMAIN_ID"] == str(run.domain_id)
        assert run.env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
        assert run.domain_id in held_domains()
        pids = run.leftovers()  # rotor-twin and its three nodes, each in a process group of its own
        assert len(pids) >= 4 or not run.running, pids
    r = run.result
    assert r.ok, r.explain()
    assert r.exit_code == 0 and r.summary["ok"] is True and r.not_ok_because == ()
    assert r.out_dir == out
    assert r.motion_class in CLASSES or r.motion_class.startswith("periodic-"), r.motion_class
    assert r.class_history and r.class_history[-1]["class"] in CLASSES
    assert r.peak_rho > 0 and r.peak_rho == r.summary["simulator"]["rho_max"]
    assert isinstance(r.rub_periods, int)
    assert r.grade == r.summary.get("grade")
    assert r.bag == out / "bag"
    assert len(read_bag(r.bag)["t"]) == 2001  # the bag opens: samples 0..2000
    assert r.rrd == (out / "twin.rrd",)
    assert all(rrd_tools.verify(p).returncode == 0 for p in r.rrd)
    assert r.strays == (), "the run left processes for the harness to end"
    assert run.leftovers() == [] and gone(pids)
    assert run.domain_id not in held_domains()  # the claim is freed


class Boom(Exception):
    pass


def test_the_run_is_stopped_when_the_body_raises(tmp_path):
    with pytest.raises(Boom):
        with twin(preset="off", lockstep=True, duration_s=60, out_dir=tmp_path / "run") as run:
            assert run.wait_started(120), (tmp_path / "run" / "rotor-twin.log").read_text()
            deadline = time.monotonic() + 60
            while len(pids := run.leftovers()) < 4 and time.monotonic() < deadline:
                time.sleep(0.1)
            assert len(pids) >= 4, pids
            t0 = time.monotonic()
            raise Boom
    stopped_in = time.monotonic() - t0
    assert gone(pids, 5.0), [p for p in pids if Path(f"/proc/{p}").exists()]
    assert run.leftovers() == []
    r = run.result
    # rotor-twin stops its nodes at once: each took (from its SIGINT) what its summary says
    logs = "\n".join(f"{f.name}: ..." + "\n".join(f.read_text(errors="replace").splitlines()[-6:])
                     for f in sorted((tmp_path / "run" / "logs").glob("*.log")))
    assert stopped_in < 30, f"took {stopped_in:.1f} s to stop: {r.summary.get('stopping')}\n{r.explain()}\n{logs}"
    assert not r.ok and "the harness stopped the run before its end" in r.not_ok_because
    assert r.summary.get("interrupted") is True, r.explain()  # it stopped itself in order: it wrote its summary
    assert r.strays == ()


CLAIM = "from rotor_monitor.testing import fresh_domain_id; print(fresh_domain_id(), flush=True); input()"


def test_a_domain_held_by_another_process_is_not_handed_out():
    """Another process's claim is skipped (101 claims from every starting point of the cycle), and
    the kernel frees it when that process ends."""
    import fcntl

    from rotor_monitor.testing import fresh_domain_id, release_domain
    from rotor_monitor.testing.ros_domain import LOCK_DIR

    other = subprocess.Popen([sys.executable, "-c", CLAIM], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        theirs = int(other.stdout.readline())
        seen = set()
        for _ in range(101):
            seen.add(d := fresh_domain_id())
            release_domain(d)
        assert theirs not in seen and len(seen) > 50, sorted(seen)
    finally:
        other.communicate("\n", timeout=30)
    assert other.returncode == 0
    with open(LOCK_DIR / f"{theirs}.lock", "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)  # free again


USER_TEST = '''
import sys

import rotor_monitor.testing.pytest_plugin
from rotor_monitor.testing.node_processes import describe_process


def test_my_twin(twin_factory):
    assert rotor_monitor.testing.pytest_plugin.__file__.startswith(sys.prefix)  # the installed copy
    with twin_factory(preset="off", lockstep=True, duration_s=1, record=False, rerun="off") as run:
        assert run.wait_started(120)  # every node is a running process
        commands = [describe_process(p).split(": ", 1)[1] for p in run.leftovers()]
    assert any("rotor_sim.sim_node" in c and c.startswith(sys.executable) for c in commands), commands
    r = run.result
    assert r.ok, r.explain()
    assert r.peak_rho > 0 and r.summary["simulator"]["ticks"] >= 1000
    assert r.bag is None and r.rrd == ()
'''

PROBE = """
import importlib.util, json, setuptools, sys
print(json.dumps({"ours": [p for p in sys.argv[1:] if importlib.util.find_spec(p)],
                  "deps": [p for p in ("rclpy", "pytest", "numpy", "yaml") if importlib.util.find_spec(p)],
                  "wheels": bool(importlib.util.find_spec("wheel"))  # setuptools has bdist_wheel itself from 70.1 on
                            or tuple(map(int, setuptools.__version__.split(".")[:2])) >= (70, 1)}))
"""


def probe(py: Path, env: dict, cwd: Path) -> dict:
    """What the venv's python finds: which of our packages, which dependencies, whether it builds wheels."""
    res = subprocess.run([py, "-c", PROBE, *PACKAGES], env=env, capture_output=True, text=True, cwd=cwd, timeout=120)
    assert res.returncode == 0, res.stderr
    return json.loads(res.stdout)


def _venv_env() -> dict[str, str]:
    """This process's environment (the ROS wheels' LD_LIBRARY_PATH, set by the project venv's
    ros_wheels_bootstrapper, among it) without what would point a process at this repository."""
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTEST_", "VIRTUAL_ENV", "COV_"))}
    env.pop("PYTHONPATH", None)
    env["PYTHONNOUSERSITE"] = "1"
    return env


def test_the_fixture_works_in_a_fresh_venv(tmp_path):
    """A venv whose third-party packages are the project venv's, through a .pth line: the directory
    joins sys.path but its own .pth files (the editable installs of our packages) are not processed,
    so our packages are importable there only once installed."""
    venv, env = tmp_path / "venv", _venv_env()
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    py = venv / "bin" / "python"
    site = Path(subprocess.run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], env=env,
                               capture_output=True, text=True, check=True).stdout.strip())
    deps = dict.fromkeys(sysconfig.get_paths()[k] for k in ("purelib", "platlib"))
    (site / "project_deps.pth").write_text("".join(f"{d}\n" for d in deps))

    found = probe(py, env, tmp_path)
    assert found["ours"] == [] and found["deps"] == ["rclpy", "pytest", "numpy", "yaml"], found

    src = tmp_path / "src"  # copies: a build leaves nothing in the repository's tree
    for pkg in PACKAGES:
        shutil.copytree(REPO / "src" / pkg, src / pkg, ignore=shutil.ignore_patterns("*.egg-info", "__pycache__",
                                                                                   "build", "dist"))
    if found["wheels"]:  # pip, offline, with the venv's setuptools
        steps = [([py, "-m", "pip", "install", "--quiet", "--no-deps", "--no-build-isolation", "--no-index",
                   *(str(src / p) for p in PACKAGES)], tmp_path)]
    else:  # setuptools without bdist_wheel (no `wheel` package): the ament_python install colcon runs
        steps = [([py, "setup.py", "--quiet", "install", "--single-version-externally-managed", "--record",
                   "installed.txt"], src / p) for p in PACKAGES]
    for cmd, cwd in steps:
        res = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    found = probe(py, env, tmp_path)
    assert found["ours"] == list(PACKAGES), found

    tests = tmp_path / "user_tests"  # outside the repository: no conftest, no pytest configuration
    tests.mkdir()
    assert not tests.resolve().is_relative_to(REPO)
    (tests / "test_my_twin.py").write_text(textwrap.dedent(USER_TEST))
    res = subprocess.run([py, "-m", "pytest", "-q", "-p", "no:cacheprovider", "test_my_twin.py"], env=env,
                         cwd=tests, capture_output=True, text=True, timeout=240)
    assert res.returncode == 0, res.stdout[-6000:] + res.stderr[-3000:]
    assert "1 passed" in res.stdout, res.stdout

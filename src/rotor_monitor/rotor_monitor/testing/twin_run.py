"""``rotor-twin run`` as a context manager for a test: a fresh ROS domain, the run in a process
group of its own, and nothing left running at the end, pass or fail.

    with twin(preset="off", duration_s=2) as run:
        ...                      # the run goes on meanwhile; run.env is its domain's environment
    assert run.result.ok, run.result.explain()

The run is ``sys.executable -m rotor_monitor.cli.main run ...``: the interpreter of the test, so
the twin the test imports is the twin that runs, in any virtual environment.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Sequence
from pathlib import Path

from rotor_monitor.launch.params_file import NODES
from rotor_monitor.launch.process_group import stop_group
from rotor_monitor.launch.supervisor import NodeProcess
from rotor_monitor.testing.node_processes import (
    CONTROLLER,
    Nodes,
    end_processes,
    marked_env,
    marked_processes,
    process_argv,
    wait_unmarked,
)
from rotor_monitor.testing.ros_domain import fresh_domain_id, release_domain, ros_env
from rotor_monitor.testing.twin_result import OUTPUT_FILE, SUMMARY_FILE, TwinResult, read_result

CONTROLLERS = ("builtin", "external")
#: the run's own stop (rotor_monitor.cli.run: the monitor's drain, SIGINT grace, SIGTERM, SIGKILL)
#: and the summary after it; added to the run's own time limit for the default ``timeout_s``
STOP_MARGIN_S = 90.0
PARAMS_FILE = "params.yaml"


def default_timeout_s(duration_s: float, lockstep: bool) -> float:
    """How long :class:`TwinRun` waits for a run to end by itself: the time limit ``rotor-twin run``
    sets itself (lockstep: 120 s + 100 wall s per simulated second; real time: 120 s + 3 s per
    simulated second), plus :data:`STOP_MARGIN_S` for its stop and summary."""
    limit = duration_s * 100 + 120 if lockstep else duration_s * 3 + 120
    return limit + STOP_MARGIN_S


class TwinRun:
    """One ``rotor-twin run`` of a test; made by :func:`twin`, started on ``with`` (or :meth:`start`).

    Attributes once started: ``domain_id``; ``env``, the environment a process of yours needs to
    join the run (``ROS_DOMAIN_ID``, discovery on localhost only, the run's mark, by which every
    process started with it is found and stopped at the end); ``out_dir``; ``argv``, the command.
    ``result`` (:class:`TwinResult`) once the run has ended: on leaving the ``with`` block, or after
    :meth:`wait` or :meth:`stop`.

    Leaving the block waits for the run to end by itself (at most ``timeout_s``: by default
    :func:`default_timeout_s`); when the block raises, the run is stopped at once and the exception
    goes on.  Either way the run's process group gets SIGINT (its own orderly stop: it stops its
    nodes and writes its summary), SIGTERM after ``grace_s`` (90 s: longer than the run's own stop of a
    node that ignores SIGINT, its 10 s grace and the simulator's 60 s flush, then SIGTERM and SIGKILL 3 s
    apart, so the run still writes its summary) and SIGKILL 5 s later; then the
    processes started with :meth:`start_process` are stopped, and any process still carrying the
    run's mark (a node, a viewer it spawned, anything started with ``env``) is ended."""

    def __init__(self, preset: str | None = "default", config: str | os.PathLike | None = None,
                 controller: str = "builtin", lockstep: bool = True, duration_s: float = 5.0,
                 out_dir: str | os.PathLike | None = None, record: bool = True, rerun: str = "save",
                 extra_args: Sequence[str] = (), domain_id: int | None = None, timeout_s: float | None = None,
                 grace_s: float = 90.0):
        if controller not in CONTROLLERS:
            raise ValueError(f"controller={controller!r}: expected one of {CONTROLLERS}")
        if not duration_s > 0:
            raise ValueError(f"duration_s={duration_s!r}: expected a positive number of simulated seconds")
        if config is not None and preset not in (None, "default"):
            raise ValueError(f"preset={preset!r} and config={config!r}: give one of them")
        self.preset, self.config = preset, config
        self.controller, self.lockstep, self.duration_s = controller, bool(lockstep), float(duration_s)
        self.record, self.rerun, self.extra_args = bool(record), rerun, tuple(str(a) for a in extra_args)
        self.timeout_s = float(timeout_s) if timeout_s else default_timeout_s(self.duration_s, self.lockstep)
        self.grace_s = float(grace_s)
        self.out_dir: Path | None = Path(out_dir).absolute() if out_dir is not None else None
        self.domain_id: int | None = domain_id
        self._own_domain = domain_id is None
        self.env: dict[str, str] | None = None
        self.mark: str | None = None
        self.argv: list[str] = []
        self.proc: subprocess.Popen | None = None
        self.processes: Nodes | None = None
        self.result: TwinResult | None = None
        self._t0 = 0.0

    # -- starting ------------------------------------------------------------------------------
    def _command(self) -> list[str]:
        argv = [sys.executable, "-m", "rotor_monitor.cli.main", "run"]
        if self.config is not None:
            argv += ["--config", str(Path(self.config).absolute())]
        else:
            argv += ["--preset", self.preset or "default"]
        argv += ["--controller", self.controller, "--duration", repr(self.duration_s), "--out", str(self.out_dir),
                 "--domain-id", str(self.domain_id), "--rerun", self.rerun]
        if self.lockstep:
            argv.append("--lockstep")
        if not self.record:
            argv.append("--no-record")
        return argv + list(self.extra_args)

    def start(self) -> TwinRun:
        """Claim a domain (unless one was given), start the run; returns self."""
        if self.proc is not None:
            raise RuntimeError("this run was started already: make a new one with twin()")
        if self.out_dir is None:
            self.out_dir = Path(tempfile.mkdtemp(prefix="rotor-twin-"))
        self.out_dir.mkdir(parents=True, exist_ok=True)
        for name in (SUMMARY_FILE, PARAMS_FILE):
            if (self.out_dir / name).exists():
                raise FileExistsError(f"{self.out_dir / name}: out_dir holds an earlier run; give a fresh one")
        if self.domain_id is None:
            self.domain_id = fresh_domain_id()
        try:
            self.env, self.mark = marked_env(ros_env(self.domain_id))
            self.env["RERUN_ANALYTICS"] = "0"
            self.argv = self._command()
            self.processes = Nodes(self.env, self.out_dir / "test_processes")
            with open(self.out_dir / OUTPUT_FILE, "wb") as fh:
                self.proc = subprocess.Popen(self.argv, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                                             env=self.env, start_new_session=True)
        except BaseException:
            self._release()
            raise
        self._t0 = time.monotonic()
        return self

    def __enter__(self) -> TwinRun:
        return self.start()

    def __exit__(self, exc_type, exc, tb) -> bool:
        if self.result is None and self.proc is not None:
            if exc_type is None:
                self.wait()
            else:
                self.stop()
        return False

    # -- while it runs ------------------------------------------------------------------------
    @property
    def running(self) -> bool:
        """True while the ``rotor-twin run`` process has not exited."""
        return self.proc is not None and self.proc.poll() is None

    @property
    def params_file(self) -> Path | None:
        """OUT/params.yaml (the parameters every node of the run was given) once the run wrote it."""
        path = None if self.out_dir is None else self.out_dir / PARAMS_FILE
        return path if path is not None and path.exists() else None

    def wait_started(self, timeout: float = 60.0) -> bool:
        """True once the run has written its parameters file and every node of the run is a running
        process (the simulator, the monitor, the controller unless external); False if the run
        ended first or ``timeout`` seconds passed.  The nodes may still be joining the domain."""
        if self.proc is None:
            raise RuntimeError("start the run first (with twin(...) as run:)")
        modules = [m for name, m in NODES.items() if self.controller == "builtin" or name != CONTROLLER]
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if not self.running:
                return False
            if self.params_file is not None:
                running = [process_argv(pid) for pid in self.leftovers()]
                if all(any(m in argv for argv in running) for m in modules):
                    return True
            time.sleep(0.1)
        return False

    def start_process(self, name: str, argv: Iterable[str]) -> NodeProcess:
        """Start a process of yours (your controller) on the run's domain, with :attr:`env`; its
        output goes to ``OUT/test_processes/<name>.log``; it is stopped when the run ends."""
        if self.processes is None:
            raise RuntimeError("start the run first (with twin(...) as run:)")
        return self.processes.start_argv(name, list(argv))

    def leftovers(self) -> list[int]:
        """The processes still running with the run's mark (its nodes, yours): empty after the end."""
        return [] if self.mark is None else marked_processes(self.mark)

    # -- ending --------------------------------------------------------------------------------
    def wait(self, timeout: float | None = None) -> TwinResult:
        """Wait for the run to end by itself (up to ``timeout`` s, by default what is left of
        ``timeout_s``), stop it when it does not, clean up: :attr:`result`."""
        if self.result is not None:
            return self.result
        if self.proc is None:
            raise RuntimeError("the run was not started")
        left = self.timeout_s - (time.monotonic() - self._t0) if timeout is None else timeout
        try:
            self.proc.wait(timeout=max(left, 0.0))
        except subprocess.TimeoutExpired:
            return self._finish(timed_out=True)
        except BaseException:  # Ctrl-C while waiting: nothing is left running either
            self._finish(interrupted=True)
            raise
        return self._finish()

    def stop(self) -> TwinResult:
        """Stop the run now (SIGINT: it stops its nodes and writes its summary), clean up: :attr:`result`."""
        if self.result is not None:
            return self.result
        if self.proc is None:
            raise RuntimeError("the run was not started")
        return self._finish(interrupted=self.running)

    def close(self) -> None:
        """Stop the run if it still runs and clean up (what leaving the ``with`` block after an error does)."""
        if self.proc is not None and self.result is None:
            self.stop()

    def _finish(self, timed_out: bool = False, interrupted: bool = False) -> TwinResult:
        strays: list[str] = []
        try:
            _stop_group(self.proc, self.grace_s)
            if self.processes is not None:
                self.processes.stop_all()
            if wait_unmarked(self.mark, 3.0):
                strays = end_processes(self.mark)
        finally:
            self._release()
        self.result = read_result(self.out_dir, self.proc.returncode, timed_out=timed_out, interrupted=interrupted,
                                  strays=strays)
        return self.result

    def _release(self) -> None:
        if self._own_domain and self.domain_id is not None:
            release_domain(self.domain_id)


def _stop_group(proc: subprocess.Popen, grace_s: float) -> None:
    """SIGINT to the process group of ``proc``, SIGTERM after ``grace_s``, SIGKILL 5 s later."""
    stop_group(proc, ((signal.SIGINT, grace_s), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)))
    proc.wait()  # what else was in its group carries the run's mark: the sweep after this ends it


def twin(preset: str | None = "default", config: str | os.PathLike | None = None, controller: str = "builtin",
         lockstep: bool = True, duration_s: float = 5.0, out_dir: str | os.PathLike | None = None,
         record: bool = True, rerun: str = "save", extra_args: Sequence[str] = (), domain_id: int | None = None,
         timeout_s: float | None = None) -> TwinRun:
    """``rotor-twin run`` for a test, as a context manager (``with twin(...) as run:``): a :class:`TwinRun`.

    ``preset`` or ``config`` (a parameters YAML file, as ``--config``), ``controller`` (``"builtin"``,
    or ``"external"``: no controller node, yours joins on ``run.env``), ``lockstep``, ``duration_s``
    (simulated seconds), ``out_dir`` (default: a new temporary directory, kept), ``record`` (the bag
    OUT/bag), ``rerun`` (``"save"``: OUT/twin.rrd; ``"off"``, ...), ``extra_args`` (more
    ``rotor-twin run`` flags, after these: ``["--run-up", "0"]``), ``domain_id`` (default: a fresh
    one, :func:`~rotor_monitor.testing.fresh_domain_id`), ``timeout_s`` (default:
    :func:`default_timeout_s`)."""
    return TwinRun(preset=preset, config=config, controller=controller, lockstep=lockstep, duration_s=duration_s,
                   out_dir=out_dir, record=record, rerun=rerun, extra_args=extra_args, domain_id=domain_id,
                   timeout_s=timeout_s)

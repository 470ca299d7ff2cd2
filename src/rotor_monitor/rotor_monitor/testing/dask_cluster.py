"""A throw-away Dask distributed cluster on 127.0.0.1, for tests and benchmarks of ``rotor-twin map --scheduler``.

    with local_dask_cluster(2, tmp_dir) as address:   # "tcp://127.0.0.1:PORT"
        rotor-twin map ... --scheduler address --workers 2

One ``dask scheduler`` and ``n_workers`` ``dask worker --nthreads 1`` processes, started from this
Python environment's ``dask`` command (free ports, no dashboards, logs and worker directories in
``workdir``), each in a session of its own so that a nanny and its worker stop together; stopped
(SIGTERM, then SIGKILL) on leaving.  A user's own cluster is started the same way by hand
(docs/SWEEPS.md); this is not a cluster manager, only the one-machine case the suite needs.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

__all__ = ["DASK", "local_dask_cluster"]

DASK = Path(sys.executable).with_name("dask")  # the dask command of this environment


def _start(args: list[str], log: Path) -> subprocess.Popen:
    with open(log, "w") as fh:
        return subprocess.Popen([str(DASK), *args], stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)


def _stop(procs: list[subprocess.Popen], timeout: float = 20.0) -> None:
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=5)


def _address(scheduler_file: Path, proc: subprocess.Popen, timeout: float) -> str:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if proc.poll() is not None:
            raise RuntimeError(f"dask scheduler exited with {proc.returncode} (log beside {scheduler_file})")
        try:
            return json.loads(scheduler_file.read_text())["address"]
        except (OSError, ValueError, KeyError):
            time.sleep(0.2)
    raise RuntimeError(f"dask scheduler wrote no address to {scheduler_file} within {timeout:g} s")


@contextmanager
def local_dask_cluster(n_workers: int, workdir: str | Path, timeout: float = 60.0) -> Iterator[str]:
    """The address of a fresh scheduler with ``n_workers`` single-thread workers on 127.0.0.1."""
    if n_workers < 1:
        raise ValueError(f"n_workers: expected at least 1, got {n_workers}")
    if not DASK.is_file():
        raise FileNotFoundError(f"{DASK} missing: pip install -r requirements.txt")
    work = Path(workdir)
    work.mkdir(parents=True, exist_ok=True)
    sf = work / "scheduler.json"
    procs = [_start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file",
                     str(sf)], work / "scheduler.log")]
    try:
        address = _address(sf, procs[0], timeout)
        for i in range(1, n_workers + 1):
            procs.append(_start(["worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--no-dashboard",
                                 "--name", f"w{i}", "--local-directory", str(work / f"w{i}")],
                                work / f"worker{i}.log"))
        yield address
    finally:
        _stop(procs)

"""The acceptance test of ``rotor-twin map --scheduler``: a Dask scheduler and two workers started
from the project's environment on 127.0.0.1 (free ports, no dashboards, killed at the end) give,
for an 8 x 4 grid, NPZ arrays identical to the local default's (a process pool on all cores),
array by array, NaN equal to NaN.  About 30 s on the 2-core machine (kernel compilation in the
pool's and the workers' processes is most of it), so marked slow."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from rotor_monitor.cli.main import main

DASK = Path(sys.executable).with_name("dask")
GRID = [
    "--preset",
    "off",
    "--x",
    "sigma",
    "-0.3",
    "0.3",
    "8",
    "--y",
    "mu_r",
    "0",
    "0.2",
    "4",
    "--transient",
    "20",
    "--record",
    "40",
    "--dense",
    "5",
]


def _start(args: list[str], log: Path) -> subprocess.Popen:
    with open(log, "w") as fh:  # its own session: the nanny and its worker are killed as a group
        return subprocess.Popen([str(DASK), *args], stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGTERM)
    for p in procs:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(timeout=5)


def _address(scheduler_file: Path, proc: subprocess.Popen, timeout: float = 30.0) -> str:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        assert proc.poll() is None, "dask scheduler exited"
        try:
            return json.loads(scheduler_file.read_text())["address"]
        except (OSError, ValueError, KeyError):
            time.sleep(0.2)
    raise AssertionError("dask scheduler wrote no address")


@pytest.fixture
def cluster(tmp_path):
    """``tcp://127.0.0.1:PORT`` of a scheduler with two single-thread workers."""
    if not DASK.is_file():
        pytest.fail(f"{DASK} missing: pip install -r requirements.txt")
    sf = tmp_path / "scheduler.json"
    procs = [
        _start(
            ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", str(sf)],
            tmp_path / "scheduler.log",
        )
    ]
    try:
        address = _address(sf, procs[0])
        for i in (1, 2):
            procs.append(
                _start(
                    [
                        "worker",
                        address,
                        "--host",
                        "127.0.0.1",
                        "--nthreads",
                        "1",
                        "--no-dashboard",
                        "--name",
                        f"w{i}",
                        "--local-directory",
                        str(tmp_path / f"w{i}"),
                    ],
                    tmp_path / f"worker{i}.log",
                )
            )
        yield address
    finally:
        _stop(procs)


@pytest.mark.slow
def test_a_dask_cluster_gives_the_local_arrays_bit_for_bit(cluster, tmp_path, capsys):
    assert main(["map", *GRID, "--out", str(tmp_path / "local")]) == 0  # the default: local pool, batches timed
    local_out = capsys.readouterr().out
    assert "local processes" in local_out
    assert (
        main(
            [
                "map",
                *GRID,
                "--scheduler",
                cluster,
                "--workers",
                "2",
                "--batch",
                "4",
                "--timeout",
                "60",
                "--out",
                str(tmp_path / "dask"),
            ]
        )
        == 0
    )
    dask_out = capsys.readouterr().out
    assert "2 worker(s)" in dask_out and "32 computed" in dask_out and "8 tasks" in dask_out, dask_out
    name = "map-off-sigma-mu_r.npz"
    a, b = np.load(tmp_path / "local" / name), np.load(tmp_path / "dask" / name)
    assert sorted(a.files) == sorted(b.files)
    for k in a.files:
        x, y = a[k], b[k]
        assert x.dtype == y.dtype and x.shape == y.shape, k
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), k
    assert a["label"].shape == (4, 8)
    assert len(set(a["label"].ravel())) >= 2  # not a trivial map

"""The acceptance test of ``rotor-twin map --scheduler``: a Dask scheduler and two workers started
from the project's environment on 127.0.0.1 (free ports, no dashboards, killed at the end) give,
for an 8 x 4 grid, NPZ arrays identical to the local default's (a process pool on all cores),
array by array, NaN equal to NaN.  About 30 s on the 2-core machine (kernel compilation in the
pool's and the workers' processes is most of it), so marked slow."""

from __future__ import annotations

import numpy as np
import pytest
from rotor_monitor.cli.main import main
from rotor_monitor.testing.dask_cluster import DASK, local_dask_cluster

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


@pytest.fixture
def cluster(tmp_path):
    """``tcp://127.0.0.1:PORT`` of a scheduler with two single-thread workers."""
    if not DASK.is_file():
        pytest.fail(f"{DASK} missing: pip install -r requirements.txt")
    with local_dask_cluster(2, tmp_path / "cluster", timeout=30.0) as address:
        yield address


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

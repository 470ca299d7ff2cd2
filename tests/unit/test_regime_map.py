"""``rotor-twin map`` without a cluster: a point's result does not depend on its batch, an
interrupted map resumes from its checkpoint computing only what it lacks, and bad input is one
line naming the flag (an unreachable --scheduler too).  Grids are tiny (few revolutions per point)
and run in this process (``--workers 1``)."""

from __future__ import annotations

import json
import socket

import numpy as np
import pytest
from rotor_monitor.cli.main import main
from rotor_monitor.sweeps.map_cluster import InProcess, executor
from rotor_monitor.sweeps.regime_map import (
    Checkpoint,
    axis_values,
    batch_size,
    compute_batch,
    compute_map,
    make_spec,
)
from rotor_sim.model.groups import groups
from rotor_sim.model.params import ParameterError
from rotor_sim.model.presets import preset

CHEAP = dict(n_transient=20, n_record=40, n_dense=5)
CHEAP_FLAGS = ["--transient", "20", "--record", "40", "--dense", "5"]


def spec_of(nx=4, ny=2, **kw):
    settings = {**CHEAP, **kw}
    return make_spec(
        preset("off"),
        axis_values("--x", "sigma", -0.3, 0.3, nx),
        axis_values("--y", "mu_r", 0.0, 0.2, ny),
        preset="off",
        **settings,
    )


def same_arrays(a: dict, b: dict) -> list[str]:
    """Names of the arrays that differ (NaN equal to NaN)."""
    return [k for k in a if not np.array_equal(a[k], b[k], equal_nan=np.asarray(a[k]).dtype.kind == "f")]


class Recording(InProcess):
    """This process, remembering which points it was asked for; with ``cost``, reporting that
    many compute seconds per point instead of the measured ones."""

    def __init__(self, cost: float | None = None):
        self.asked: list[int] = []
        self.cost = cost

    def submit(self, spec, indices):
        self.asked.extend(indices)
        return super().submit(spec, indices)

    def wait_first(self, handles):
        out = super().wait_first(handles)
        if self.cost is None:
            return out
        return [(h, {**res, "seconds": self.cost * len(res["points"])}) for h, res in out]


def test_a_point_does_not_depend_on_its_batch_nor_on_threads():
    spec = spec_of()
    whole = compute_batch(spec, list(range(spec.n_points)))["points"]
    alone = {k: compute_batch(spec, [k], threads=1)["points"][k] for k in range(spec.n_points)}
    pairs = {}
    for b in ([5, 0], [3, 7], [1, 6], [2, 4]):
        pairs.update(compute_batch(spec, b)["points"])
    for k in range(spec.n_points):  # json: NaN == NaN and floats compared exactly (repr)
        assert json.dumps(whole[k]) == json.dumps(alone[k]) == json.dumps(pairs[k]), k
    kinds = {r["kind"] for r in whole.values()}
    assert len(kinds) >= 2, kinds  # not a trivial grid


def test_an_interrupted_map_resumes_where_it_stopped(tmp_path):
    spec = spec_of()
    full_ck = Checkpoint(tmp_path / "full.checkpoint.jsonl", spec)
    full, st = compute_map(spec, InProcess(), full_ck, batch=3)
    assert (st.computed, st.resumed, st.tasks) == (8, 0, 3)
    records = full_ck.load()
    assert sorted(records) == list(range(8))

    # a checkpoint holding two finished batches of the first half and a cut-off write
    ck = Checkpoint(tmp_path / "half.checkpoint.jsonl", spec)
    ck.load()
    ck.append({k: records[k] for k in (0, 1)})
    ck.append({k: records[k] for k in (2, 3)})
    with open(ck.path, "a") as fh:
        fh.write('{"points": {"4": {"kind": "peri')  # the batch being written when it stopped
    ex = Recording()
    resumed, st2 = compute_map(spec, ex, ck, batch=2)
    assert sorted(ex.asked) == [4, 5, 6, 7]
    assert (st2.resumed, st2.computed) == (4, 4)
    assert not same_arrays(full.arrays, resumed.arrays)

    # finished: a rerun computes nothing; other settings start afresh
    ex = Recording()
    again, st3 = compute_map(spec, ex, Checkpoint(ck.path, spec))
    assert ex.asked == [] and st3.resumed == 8 and not same_arrays(full.arrays, again.arrays)
    other = spec_of(n_record=50)
    assert other.key() != spec.key()
    assert Checkpoint(ck.path, other).load() == {}


def test_the_batch_is_about_a_second_of_work():
    assert batch_size(0.25) == 6  # TASK_SECONDS = 1.5
    assert batch_size(0.4) == 4
    assert batch_size(2.0) == 1
    assert batch_size(0.0) == 1
    spec = spec_of(nx=5, ny=3)
    # a timed round of one point per slot, then tasks cut from the cost per point measured so far
    _, st = compute_map(spec, Recording(cost=0.5))
    assert st.batch_sizes == [1, 3, 3, 3, 3, 2] and st.tasks == 6 and st.first_round == 1
    assert st.task_seconds == [0.5, 1.5, 1.5, 1.5, 1.5, 1.0]
    _, st = compute_map(spec, Recording(cost=2.0))
    assert st.batch_sizes == [1] * 15
    ex = Recording()
    _, st = compute_map(spec, ex, batch=6)  # --batch: fixed
    assert st.batch_sizes == [6, 6, 3] and sorted(ex.asked) == list(range(15))


def test_the_map_command_writes_figure_npz_and_csv_and_resumes(tmp_path, capsys):
    argv = [
        "map",
        "--preset",
        "off",
        "--x",
        "sigma",
        "-0.3",
        "0.3",
        "3",
        "--y",
        "kp",
        "0",
        "1",
        "2",
        *CHEAP_FLAGS,
        "--workers",
        "1",
        "--out",
        str(tmp_path),
    ]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "6 computed, 0 from the checkpoint" in out
    stem = tmp_path / "map-off-sigma-p"
    for suffix in (".png", ".npz", ".csv", ".checkpoint.jsonl"):
        assert stem.with_suffix(suffix).is_file(), suffix
    data = np.load(stem.with_suffix(".npz"))
    assert data["label"].shape == (2, 3) and str(data["x_name"]) == "sigma" and str(data["y_name"]) == "p"
    assert np.array_equal(data["y_values"], [0.0, 1.0])
    assert len(stem.with_suffix(".csv").read_text().splitlines()) == 1 + 6
    assert main(argv) == 0
    assert "0 computed, 6 from the checkpoint" in capsys.readouterr().out
    again = np.load(stem.with_suffix(".npz"))
    assert not same_arrays({k: data[k] for k in data.files}, {k: again[k] for k in again.files})


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    ("flags", "needle"),
    [
        (["--x", "sgma", "0", "1", "3"], "--x: unknown 'sgma'"),
        (["--x", "sigma", "0", "1", "0"], "--x sigma: N: expected a whole number >= 1"),
        (["--y", "mu_r", "0", "1", "two"], "--y mu_r: N: expected a whole number >= 1"),
        (["--y", "sigma", "0", "1", "2"], "--y sigma: sets the same group as --x sigma"),
        (["--scheduler", "127.0.0.1:8786"], "--scheduler: expected local or a Dask scheduler address"),
        (["--batch", "0"], "--batch: expected at least 1"),
        (["--workers", "0"], "--workers: expected at least 1"),
        (["--scheduler", "tcp://127.0.0.1:{port}", "--timeout", "1"], "cannot reach the Dask scheduler"),
    ],
)
def test_bad_input_is_one_line_naming_the_flag(tmp_path, capsys, flags, needle):
    argv = {"--x": ["sigma", "-0.3", "0.3", "2"], "--y": ["mu_r", "0", "0.2", "2"]}
    rest = []
    i = 0
    while i < len(flags):
        if flags[i] in argv:
            argv[flags[i]] = flags[i + 1 : i + 5]
            i += 5
        else:
            rest.append(flags[i].format(port=free_port()))
            i += 1
    cmd = [
        "map",
        "--preset",
        "off",
        "--x",
        *argv["--x"],
        "--y",
        *argv["--y"],
        *CHEAP_FLAGS,
        *rest,
        "--out",
        str(tmp_path / "out"),
    ]
    assert main(cmd) == 2
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    assert err.startswith("rotor-twin: error: ") and err.count("\n") == 1, err
    assert needle in err, err
    if "tcp://" in needle or "reach" in needle:
        assert "--scheduler tcp://127.0.0.1:" in err


def test_an_unknown_scheduler_form_is_refused_before_dask_is_needed():
    with pytest.raises(ParameterError, match="--scheduler"):
        executor("cluster-1")
    assert isinstance(executor("local", 1), InProcess)


def test_point_k_is_row_y_column_x_and_fixed_groups_hold():
    spec = make_spec(
        preset("off"),
        axis_values("--x", "sigma", -0.3, 0.3, 3),
        axis_values("--y", "mu_r", 0.0, 0.2, 2),
        {"f": 0.4, "mu_r": 0.5, "Omega": 2.0},
        **CHEAP,
    )
    assert spec.fixed == {"f": 0.4}  # the axes win over --set of their group (and Omega of sigma)
    g = groups(spec.point(1 * 3 + 2))  # iy = 1, ix = 2
    assert g.sigma == pytest.approx(0.3) and g.mu_r == pytest.approx(0.2) and g.f == pytest.approx(0.4)
    res, _ = compute_map(spec, InProcess(), batch=6)
    assert res.arrays["label"].shape == (2, 3)
    rec = compute_batch(spec, [5])["points"][5]
    assert res.arrays["kind"][1, 2] == rec["kind"]
    assert np.array_equal(res.arrays["lyapunov"][1, 2], rec["lyapunov"], equal_nan=True)

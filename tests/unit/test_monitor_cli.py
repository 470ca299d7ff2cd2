"""``rotor-monitor classify``: CSV / NPZ / MCAP round trips through ``main(argv)`` in-process,
the JSON schema, and every bad-file case (exit code 2, a message naming the file and the
field, never a traceback)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from rotor_monitor.cli.classify import main
from rotor_sim.ros.topics import DISPLACEMENT, SHAFT
from support import synthetic_orbits as so
from support.bag_fixtures import write_twin_bag

WINDOW_KEYS = {"t_start", "t_end", "class", "period", "confidence", "reason", "evidence"}
EVIDENCE_KEYS = {"n_revolutions", "section_kind", "n_section_points", "section_points", "cluster_count",
                 "return_distance", "long_return_distance", "return_distances", "return_tolerance", "point_error",
                 "zero_one_K", "broadband",
                 "spectrum", "scale_m", "envelope_m", "envelope_trend", "rub_fraction", "rho_max",
                 "settles_to_period", "section_period"}


@pytest.fixture(scope="module")
def orbit3():
    """A period-3 orbit (shaft phase known), 160 revolutions, with velocities."""
    data, truth = so.periodic(3, np.random.default_rng(3), n_rev=160)
    assert truth == ("periodic", 3)
    return data


def write_csv(path, cols: dict, header=None, fmt=repr):
    names = list(cols)
    with open(path, "w") as fh:
        fh.write((header or ",".join(names)) + "\n")
        for row in zip(*cols.values()):
            fh.write(",".join(fmt(float(v)) for v in row) + "\n")
    return path


def run(capsys, *argv):
    rc = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return rc, out, err


def classify_json(capsys, *argv):
    rc, out, err = run(capsys, "classify", *argv, "--json")
    assert rc == 0, err
    return json.loads(out)


def check_schema(doc):
    assert {"class", "period", "windows", "confidence", "reason", "rub_fraction"} <= set(doc)
    assert doc["class"] in ("periodic", "quasi-periodic", "chaotic", "transient", "unbounded")
    assert (doc["period"] is None) == (doc["class"] != "periodic")
    assert doc["windows"]
    for w in doc["windows"]:
        assert set(w) == WINDOW_KEYS
        assert set(w["evidence"]) == EVIDENCE_KEYS
        assert 0 <= w["confidence"] <= 1
        sp = w["evidence"]["spectrum"]
        assert {"peaks", "broadband", "bases_hz", "incommensurate_pairs", "reference"} <= set(sp)
        for p in sp["peaks"]:
            assert {"freq_hz", "power_fraction", "ratio", "label", "kind", "direction"} == set(p)


# -- round trips ------------------------------------------------------------------------------
def test_csv_round_trip(tmp_path, capsys, orbit3):
    f = write_csv(tmp_path / "orbit.csv", {k: orbit3[k] for k in ("t", "x", "y", "phase")})
    doc = classify_json(capsys, f)
    check_schema(doc)
    assert (doc["class"], doc["period"]) == ("periodic", 3)
    assert doc["forced"] is True and doc["rub_fraction"] is None
    assert doc["n_samples"] == len(orbit3["t"])


def test_csv_without_phase_and_with_extra_columns(tmp_path, capsys, orbit3):
    """No phase: the forcing period is unknown; period counted in dominant periods (the 1X
    line is the strongest, so it is still 3).  Unknown columns are ignored."""
    cols = {"t": orbit3["t"], "x": orbit3["x"], "note": orbit3["t"] * 0, "y": orbit3["y"]}
    doc = classify_json(capsys, write_csv(tmp_path / "o.csv", cols))
    assert (doc["class"], doc["period"], doc["forced"]) == ("periodic", 3, False)
    assert doc["windows"][0]["evidence"]["section_kind"] == "crossing"


def test_csv_human_summary_and_air_gap(tmp_path, capsys, orbit3):
    f = write_csv(tmp_path / "orbit.csv", {k: orbit3[k] for k in ("t", "x", "y", "phase")})
    rc, out, _ = run(capsys, "classify", f, "--air-gap", 1.2e-4)
    assert rc == 0
    assert "class            periodic-3" in out
    rub = float(out.split("rub fraction")[1].split()[0])
    r = np.hypot(orbit3["x"], orbit3["y"])
    assert rub == pytest.approx(np.mean(r > 1.2e-4), abs=1e-4) and 0 < rub < 1


def test_npz_round_trip_with_twin_output(tmp_path, capsys):
    from rotor_controller.offline.closed_loop import simulate_sampled
    from rotor_sim.model.presets import preset
    tr = simulate_sampled(preset("pd"), n_periods=3000)
    f = tmp_path / "pd.npz"
    np.savez(f, **tr.to_dict(), air_gap_m=tr.air_gap_m)
    doc = classify_json(capsys, f)
    check_schema(doc)
    assert (doc["class"], doc["period"], doc["rub_fraction"]) == ("periodic", 1, 0.0)
    # --air-gap overrides the stored clearance
    doc = classify_json(capsys, f, "--air-gap", 1e-4)
    assert doc["rub_fraction"] > 0.9


@pytest.mark.parametrize("omega", ["scalar", "per-sample"])
def test_npz_with_omega_instead_of_phase(tmp_path, capsys, orbit3, omega):
    om = (orbit3["phase"][1] - orbit3["phase"][0]) / (orbit3["t"][1] - orbit3["t"][0])
    value = np.float64(om) if omega == "scalar" else np.full(len(orbit3["t"]), om)
    f = tmp_path / "o.npz"
    np.savez(f, t=orbit3["t"], x=orbit3["x"], y=orbit3["y"], omega=value)
    doc = classify_json(capsys, f)
    assert (doc["class"], doc["period"], doc["forced"]) == ("periodic", 3, True)


def test_npz_without_phase_or_omega(tmp_path, capsys, orbit3):
    f = tmp_path / "o.npz"
    np.savez(f, t=orbit3["t"], x=orbit3["x"], y=orbit3["y"])
    doc = classify_json(capsys, f)
    assert (doc["class"], doc["period"], doc["forced"]) == ("periodic", 3, False)


def test_mcap_file_and_bag_directory(tmp_path, capsys, orbit3):
    kw = dict(phase=orbit3["phase"], omega=410.0, vx=orbit3["vx"], vy=orbit3["vy"])
    f = write_twin_bag(tmp_path / "run.mcap", orbit3["t"], orbit3["x"], orbit3["y"], **kw,
                       t0_ns=1_717_000_000_123_000_000)  # wall-clock stamps keep their resolution
    doc = classify_json(capsys, f)
    check_schema(doc)
    assert (doc["class"], doc["period"], doc["forced"]) == ("periodic", 3, True)
    bag = tmp_path / "rosbag2_run"
    bag.mkdir()
    (bag / "metadata.yaml").write_text("rosbag2_bagfile_information:\n  storage_identifier: mcap\n")
    (bag / "rosbag2_run_0.mcap").write_bytes(f.read_bytes())
    assert classify_json(capsys, bag)["period"] == 3


def test_bag_written_by_the_twins_recorder(tmp_path, capsys, orbit3):
    """A rosbag2 directory as the monitor's recorder writes it (rotor_monitor.record.bag_writer:
    full schemas, zstd chunks, receive time as log time), messages serialized by rclpy."""
    pytest.importorskip("rclpy")
    bag_writer = pytest.importorskip("rotor_monitor.record.bag_writer")
    from geometry_msgs.msg import PointStamped
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    bag = tmp_path / "twin_run"
    t0 = 1_717_000_000_000_000_000
    with bag_writer.BagWriter(bag) as w:
        w.add_topic(DISPLACEMENT, "geometry_msgs/msg/PointStamped")
        w.add_topic(SHAFT, "sensor_msgs/msg/JointState")
        for k, (x, y, ph) in enumerate(zip(orbit3["x"], orbit3["y"], orbit3["phase"])):
            ns = k * 1_000_000
            d = PointStamped()
            d.header.stamp.sec, d.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            d.point.x, d.point.y = float(x), float(y)
            j = JointState(name=["shaft"], position=[float(ph)], velocity=[410.0])
            j.header.stamp = d.header.stamp
            w.write(DISPLACEMENT, serialize_message(d), t0 + ns + 20_000, ns)
            w.write(SHAFT, serialize_message(j), t0 + ns + 30_000, ns)
    assert (bag / "metadata.yaml").exists() and (bag / "twin_run_0.mcap").exists()
    doc = classify_json(capsys, bag)
    assert (doc["class"], doc["period"], doc["forced"], doc["n_samples"]) == ("periodic", 3, True, len(orbit3["t"]))


def test_mcap_without_shaft_topic(tmp_path, capsys, orbit3):
    f = write_twin_bag(tmp_path / "disp.mcap", orbit3["t"], orbit3["x"], orbit3["y"])
    doc = classify_json(capsys, f)
    assert (doc["class"], doc["period"], doc["forced"]) == ("periodic", 3, False)


def test_window_and_hop_options(tmp_path, capsys, orbit3):
    f = write_csv(tmp_path / "orbit.csv", {k: orbit3[k] for k in ("t", "x", "y", "phase")})
    doc = classify_json(capsys, f, "--window", 64, "--hop", 16)
    assert doc["window_rev"] == 64 and doc["hop_rev"] == 16
    assert len(doc["windows"]) == 7  # 160 revolutions: starts 0, 16, ..., 96
    assert classify_json(capsys, f, "--window", 200)["windows"].__len__() == 1


def test_help(capsys):
    assert main(["classify", "--help"]) == 0
    out = capsys.readouterr().out
    for opt in ("--json", "--window", "--hop", "--air-gap", "FILE"):
        assert opt in out
    assert main(["--help"]) == 0


# -- bad files ----------------------------------------------------------------------------------
def bad(capsys, tmp_path, path, *words, argv=()):
    rc, out, err = run(capsys, "classify", path, *argv)
    assert rc == 2, (out, err)
    assert err.startswith("rotor-monitor: error: "), err
    assert str(path) in err, err
    for w in words:
        assert w in err, err
    return err


def test_csv_missing_column(tmp_path, capsys, orbit3):
    f = write_csv(tmp_path / "noy.csv", {"t": orbit3["t"], "x": orbit3["x"]})
    bad(capsys, tmp_path, f, "missing column", "y")


def test_csv_nan(tmp_path, capsys, orbit3):
    x = orbit3["x"].copy()
    x[40] = np.nan
    f = write_csv(tmp_path / "nan.csv", {"t": orbit3["t"], "x": x, "y": orbit3["y"]})
    bad(capsys, tmp_path, f, "x:", "value 40", "not finite")


def test_csv_not_a_number(tmp_path, capsys, orbit3):
    f = write_csv(tmp_path / "word.csv", {k: orbit3[k][:50] for k in ("t", "x", "y")})
    lines = f.read_text().splitlines()
    lines[5] = lines[5].split(",")[0] + ",abc," + lines[5].split(",")[2]
    f.write_text("\n".join(lines) + "\n")
    bad(capsys, tmp_path, f, "line 6", "column x", "'abc'")


def test_csv_short_row(tmp_path, capsys, orbit3):
    f = write_csv(tmp_path / "row.csv", {k: orbit3[k][:50] for k in ("t", "x", "y")})
    f.write_text(f.read_text() + "1.0,2.0\n")
    bad(capsys, tmp_path, f, "line 52", "fields")


def test_csv_non_monotonic_time(tmp_path, capsys, orbit3):
    t = orbit3["t"].copy()
    t[100] = t[98]
    f = write_csv(tmp_path / "t.csv", {"t": t, "x": orbit3["x"], "y": orbit3["y"]})
    bad(capsys, tmp_path, f, "t:", "not strictly increasing", "sample 100")


@pytest.mark.parametrize("content", ["", "\n\n", "t,x,y\n"])
def test_csv_empty(tmp_path, capsys, content):
    f = tmp_path / "empty.csv"
    f.write_text(content)
    err = bad(capsys, tmp_path, f)
    assert "empty" in err or "no samples" in err


def test_too_short_series(tmp_path, capsys, orbit3):
    f = write_csv(tmp_path / "short.csv", {k: orbit3[k][:200] for k in ("t", "x", "y", "phase")})
    bad(capsys, tmp_path, f, "revolutions", "at least 32")


def test_unreadable_files(tmp_path, capsys):
    bad(capsys, tmp_path, tmp_path / "missing.csv", "no such file")
    f = tmp_path / "binary.csv"
    f.write_bytes(bytes(range(256)) * 4)
    bad(capsys, tmp_path, f, "not a text")
    d = tmp_path / "nobag"
    d.mkdir()
    (d / "metadata.yaml").write_text("x: 1\n")
    bad(capsys, tmp_path, d, "without any .mcap")


def test_npz_missing_array_and_corrupt(tmp_path, capsys, orbit3):
    f = tmp_path / "noy.npz"
    np.savez(f, t=orbit3["t"], x=orbit3["x"])
    bad(capsys, tmp_path, f, "missing array", "y")
    g = tmp_path / "broken.npz"
    g.write_bytes(f.read_bytes()[:100])
    bad(capsys, tmp_path, g, "not a readable NPZ")
    h = tmp_path / "empty.npz"
    h.write_bytes(b"")
    bad(capsys, tmp_path, h, "empty")


def test_npz_nan_and_length_mismatch(tmp_path, capsys, orbit3):
    ph = orbit3["phase"].copy()
    ph[7] = np.inf
    f = tmp_path / "inf.npz"
    np.savez(f, t=orbit3["t"], x=orbit3["x"], y=orbit3["y"], phase=ph)
    bad(capsys, tmp_path, f, "phase:", "value 7")
    g = tmp_path / "len.npz"
    np.savez(g, t=orbit3["t"], x=orbit3["x"][:-1], y=orbit3["y"])
    bad(capsys, tmp_path, g, "x:", "expected")


@pytest.mark.parametrize("cut", ["half", "tail", "header", "empty"])
def test_truncated_mcap(tmp_path, capsys, orbit3, cut):
    f = write_twin_bag(tmp_path / "full.mcap", orbit3["t"][:600], orbit3["x"][:600], orbit3["y"][:600],
                       phase=orbit3["phase"][:600])
    data = f.read_bytes()
    n = {"half": len(data) // 2, "tail": len(data) - 50, "header": 20, "empty": 0}[cut]
    g = tmp_path / "cut.mcap"
    g.write_bytes(data[:n])
    err = bad(capsys, tmp_path, g)
    assert "truncated" in err or "empty" in err


def test_mcap_without_displacement(tmp_path, capsys):
    from mcap_ros2.writer import Writer
    from support.bag_fixtures import JOINT_STATE
    f = tmp_path / "other.mcap"
    with open(f, "wb") as fh, Writer(fh) as w:
        s = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE)
        w.write_message(SHAFT, s, {"header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
                                   "name": ["shaft"], "position": [0.0], "velocity": [1.0], "effort": []},
                        log_time=0)
    bad(capsys, tmp_path, f, DISPLACEMENT)


@pytest.mark.parametrize("argv", [("--window", "0"), ("--hop", "-1"), ("--air-gap", "nan"),
                                  ("--section-phase", "inf"), ("--window", "abc")])
def test_bad_option_values(tmp_path, capsys, orbit3, argv):
    f = write_csv(tmp_path / "orbit.csv", {k: orbit3[k] for k in ("t", "x", "y")})
    rc, _, err = run(capsys, "classify", f, *argv)
    assert rc == 2 and argv[0] in err


def test_console_script_exit_code_without_traceback(tmp_path):
    """Out of process, as a user runs it: exit status 2 and one error line."""
    f = tmp_path / "bad.csv"
    f.write_text("time,x,y\n0,0,0\n")
    out = subprocess.run([sys.executable, "-m", "rotor_monitor.cli.classify", "classify", str(f)],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 2
    assert "Traceback" not in out.stderr and "missing column" in out.stderr and "bad.csv" in out.stderr

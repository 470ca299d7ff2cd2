"""The Rerun stream (pure, no DDS): a synthetic run saved to .rrd passes ``rerun rrd verify``, lists the
expected entities with one row per sample, rub events are logged on their transitions (and their onsets
as markers), what the live classifier concludes (class timeline, Poincaré map, spectra) has a row per
window and per point, ``rotor-twin to-rerun`` draws a bag as the monitor would, and the ``serve`` sink
listens on 127.0.0.1 only."""

from __future__ import annotations

import math
import os
import socket

import numpy as np
import pytest
import rerun.blueprint as rrb
from rotor_monitor.live.live_classifier import LiveClassifier
from rotor_monitor.viz import conclusions, rerun_stream
from rotor_monitor.viz.modes import MODES as RERUN_MODES
from rotor_sim.ros.topics import MOTION, POINCARE
from support import rrd_tools, synthetic_orbits

T = 1_000_000
C0 = 5e-4
PER_SAMPLE = [("/displacement/x", "Scalars:scalars"), ("/displacement/y", "Scalars:scalars"),
              ("/rho/value", "Scalars:scalars"), ("/orbit/rotor", "Points2D:positions"),
              ("/currents", "Scalars:scalars"), ("/rub/force", "Scalars:scalars")]


def synthetic(stream, n: int) -> int:
    """n samples of an orbit that leaves the air gap every other 100 samples; returns the rub transitions."""
    transitions, rubbing = 0, False
    for k in range(n):
        r = C0 * (1.1 if (k // 100) % 2 else 0.8)
        x, y = r * math.cos(0.41 * k), r * math.sin(0.41 * k)
        stream.displacement(k * T, x, y)
        stream.currents(k * T, [1.25 + 1e-3 * k, 1.25, 1.25, 1.25])
        f = 8.75e6 * max(0.0, math.hypot(x, y) - C0)
        stream.contact(k * T, f, 0.0)
        if (f > 0) != rubbing:
            rubbing, transitions = f > 0, transitions + 1
    return transitions


def test_saved_recording_verifies_and_has_a_row_per_sample(tmp_path):
    path = tmp_path / "twin.rrd"
    s = rerun_stream.open_stream("save", C0, path=path)
    n = 2001
    transitions = synthetic(s, n)
    s.close()
    res = rrd_tools.verify(path)
    assert res.returncode == 0, res.stdout + res.stderr
    entities = rrd_tools.stats_entities(path)
    assert {e for e, _ in PER_SAMPLE} | {"/orbit/stator", "/orbit/path", "/displacement/air_gap", "/rho/air_gap",
                                         "/rub/events"} <= entities
    rows = rrd_tools.rows(path)
    for key in PER_SAMPLE:
        assert rows[key] == n, key
    assert rows[("/orbit/stator", "LineStrips2D:strips")] == 1  # static, logged once
    assert rows[("/rub/events", "TextLog:text")] == transitions == 20
    # each rub start is a marker on the force and on r/c0
    assert rows[("/rub/onset", "Scalars:scalars")] == rows[("/rho/rub_onset", "Scalars:scalars")] == 10
    for entity in ("/rho/value", "/rub/force", "/currents", "/displacement/x"):  # peaks at every zoom
        assert rows[(entity, "SeriesLines:aggregation_policy")] == 1, entity
    assert rows[("/orbit/path", "LineStrips2D:strips")] == s.batches
    # rows of the air-gap lines (a +c0/-c0 pair, and 1): the first and the last sample at least
    assert rows[("/rho/air_gap", "Scalars:scalars")] == rows[("/displacement/air_gap", "Scalars:scalars")] \
        == s.references >= 2
    assert s.rows["/displacement/x"] == n


@pytest.mark.parametrize("mode_batch_s", [0.0, 0.25])
def test_chunks_follow_the_batch_length(tmp_path, mode_batch_s):
    """A .rrd sink keeps an index entry per chunk in memory until closed (module docstring), so
    the chunk count must follow simulated time / batch, and the constant air-gap lines must not
    add two chunks per batch: 20 s of data, batched 2 s (the save default) or 0.25 s."""
    path = tmp_path / "twin.rrd"
    s = rerun_stream.open_stream("save", C0, path=path, batch_s=mode_batch_s)
    batch_s = mode_batch_s or rerun_stream.SAVE_BATCH_S
    assert s.batch_s == batch_s
    seconds = 20
    synthetic(s, seconds * 1000)
    s.close()
    chunks = rrd_tools.chunks(path)
    # 32 samples between two batch checks: a batch is at most 32 ms longer than batch_s; one more at close
    expected = math.ceil(seconds / batch_s) + 1
    assert expected * 0.8 <= chunks["/displacement/x"] <= expected, chunks
    for entity in ("/displacement/y", "/rho/value", "/orbit/rotor", "/orbit/path", "/currents", "/rub/force"):
        assert chunks[entity] == chunks["/displacement/x"], (entity, chunks)
    # air gap: the first batch, then every REFERENCE_EVERY_S, and the last sample
    assert chunks["/displacement/air_gap"] == chunks["/rho/air_gap"] <= seconds / rerun_stream.REFERENCE_EVERY_S + 2


def orbit(n_rev: float = 200, period: int = 2, seed: int = 1) -> dict:
    """A period-n orbit with its velocity and shaft phase, sampled at 1 kHz (tests/support/synthetic_orbits.py)."""
    data, truth = synthetic_orbits.periodic(period, np.random.default_rng(seed), n_rev=n_rev)
    assert truth == ("periodic", period)
    return data


def classified(stream, data) -> list:
    """Feed ``data`` to ``stream`` and to a live classifier as the monitor does (monitor_node.join and
    publish_class); returns the window verdicts."""
    live, verdicts = LiveClassifier(C0, 128, 32), []
    for t, x, y, vx, vy, phase in zip(data["t"], data["x"], data["y"], data["vx"], data["vy"], data["phase"]):
        stream.displacement(int(round(t * 1e9)), x, y)
        live.add(t, x, y, vx, vy, phase)
        if live.due():
            res, pt, pz = live.classify()
            stream.conclusion(res, pt, pz, live.buf)
            verdicts.append((res, len(pt)))
    return verdicts


def test_conclusions_have_a_row_per_window_and_per_poincare_point(tmp_path):
    path = tmp_path / "twin.rrd"
    s = rerun_stream.open_stream("save", C0, path=path)
    verdicts = classified(s, orbit())
    s.close()
    windows, points = len(verdicts), sum(n for _, n in verdicts)
    assert windows == 3 and all(r.cls == "periodic" and r.period == 2 for r, _ in verdicts), verdicts
    assert points >= 190  # one a revolution
    res = rrd_tools.verify(path)
    assert res.returncode == 0, res.stdout + res.stderr
    spectrum, lines, orders = conclusions.SPECTRUM, conclusions.SPECTRUM_LINES, conclusions.SPECTRUM_ORDER_MARKS
    assert {POINCARE, MOTION, conclusions.CONFIDENCE, spectrum, lines, orders} <= rrd_tools.stats_entities(path)
    rows = rrd_tools.rows(path)
    assert rows[(POINCARE, "Points2D:positions")] == rows[(POINCARE, "Points2D:class_ids")] == points
    assert rows[(POINCARE, "AnnotationContext:context")] == 1  # class names and colours, static
    assert rows[(MOTION, "TextLog:text")] == rows[(MOTION, "TextLog:color")] == windows
    assert rows[(conclusions.CONFIDENCE, "Scalars:scalars")] == windows
    assert rows[(spectrum, "LineStrips2D:strips")] == rows[(lines, "Points2D:labels")] == windows
    assert rows[(orders, "LineStrips2D:strips")] == rows[(conclusions.SPECTRUM_GRID, "LineStrips2D:strips")] == 1
    assert (s.conclusions.windows, s.conclusions.points, s.conclusions.spectra) == (windows, points, windows)
    assert s.rows[MOTION] == windows and s.rows[POINCARE] == points


def test_a_window_reads_as_its_class_period_confidence_and_evidence(tmp_path):
    s = rerun_stream.open_stream("save", C0, path=tmp_path / "twin.rrd")
    res = classified(s, orbit(n_rev=130))[0][0]
    text = s.conclusions._text[0]
    s.close()
    assert text.startswith("periodic-2: period 2, confidence ")
    for word in (res.reason, "evidence:", "section points", "clusters 2", "broadband", "0-1 K", "rub fraction",
                 "r/c0 max", "lines 1X"):
        assert word in text, (word, text)
    names = {conclusions.class_name(c, p) for c, p in [("periodic", 3), ("quasi-periodic", None), ("chaotic", None),
                                                        ("transient", None), ("unbounded", None)]}
    assert names == {"periodic-3", "quasi-periodic", "chaotic", "transient", "unbounded"}
    ids = {conclusions.class_id(c, p) for c, p in [("periodic", 1), ("periodic", 2), ("chaotic", None),
                                                    ("quasi-periodic", None), (None, None)]}
    assert len(ids) == 5  # every class its own colour; periodic-n one per period
    info = conclusions.class_info()
    assert len({i for i, _, _ in info}) == len(info)
    assert len({c for _, n, c in info if n != "periodic"}) == len(info) - 1  # a colour each ("periodic" as -1)
    names = {n for _, n, _ in info}
    assert {"periodic-1", "periodic-12", "quasi-periodic", "chaotic", "transient", "unbounded"} <= names
    assert isinstance(conclusions.annotation_context(), rerun_stream.rr.AnnotationContext)


def test_the_spectrum_reads_each_line_at_its_order_and_amplitude():
    """A whirl line a e^{i k Ω t} reads a at order k (on a bin: a window of whole revolutions, as the live
    classifier's, puts the spin's harmonics on bins); the thinned strip keeps the lines' tops."""
    t = np.arange(2000) * 1e-3
    omega = 2 * math.pi * 65.0  # 130 revolutions in the window
    z = 1e-4 * np.exp(1j * omega * t) + 1e-5 * np.exp(-0.5j * omega * t)
    samples = np.c_[t, z.real, z.imag, np.zeros_like(t), np.zeros_like(t), omega * t]
    freqs, amp, f_spin = conclusions.window_spectrum(samples)
    assert f_spin == pytest.approx(omega / (2 * math.pi))
    for order, a in [(1.0, 1e-4), (-0.5, 1e-5)]:
        near = np.abs(freqs / f_spin - order) < 0.05
        assert amp[near].max() == pytest.approx(a, rel=1e-3), order
    c = conclusions.Conclusions(lambda *a, **k: None, lambda *a: None, C0)
    x, top = conclusions._thin(freqs / f_spin, amp, 100)
    assert len(x) <= 100 and top.max() == amp.max() and x[np.argmax(top)] == pytest.approx(1.0, abs=0.02)
    assert c.height(C0) == pytest.approx(-conclusions.SPECTRUM_HEIGHT)  # c0 at the top, drawn upwards
    assert c.height(C0 * 10 ** (-conclusions.DB_RANGE / 20)) == pytest.approx(0.0)
    assert conclusions.window_spectrum(samples[:, :5]) is None  # no shaft phase: no orders


def test_to_rerun_draws_a_bag_as_the_monitor_does(tmp_path):
    """The same recording from a bag (with a resent sample) as from the samples fed live: the samples,
    the rub onsets, and every window's verdict, Poincaré points and spectrum."""
    from rclpy.serialization import serialize_message
    from rotor_monitor.cli import main as twin_cli
    from rotor_monitor.cli.to_rerun import convert
    from rotor_monitor.record.topic_recorder import TWIN_TOPICS, TopicRecorder, twin_bag_writer
    from rotor_sim.model.params import TwinParams, to_ros_yaml
    from rotor_sim.ros.messages import currents_msg, stamp_from_ns, state_msgs
    from rotor_sim.ros.topics import COIL_CURRENTS

    data = orbit()
    force = [50.0 if (k // 400) % 2 else 0.0 for k in range(len(data["t"]))]
    p = TwinParams()
    rec = TopicRecorder(twin_bag_writer(tmp_path / "bag", p, to_ros_yaml(p), source="test"), T)
    for topic, typ in TWIN_TOPICS.items():
        rec.add_topic(topic, typ)
    recv = 1_700_000_000_000_000_000
    for k, (x, y, vx, vy, phase) in enumerate(zip(data["x"], data["y"], data["vx"], data["vy"], data["phase"])):
        st = stamp_from_ns(k * T)
        msgs = {**state_msgs(st, x, y, vx, vy, phase, 410.0, force[k], 0.0), COIL_CURRENTS: currents_msg(st, [1.0] * 4)}
        for _ in range(2 if k == 700 else 1):  # sample 700 resent (a lockstep resend)
            for topic, msg in msgs.items():
                recv += 1000
                rec.on_message(topic, serialize_message(msg), recv)
    rec.close()

    live = rerun_stream.open_stream("save", C0, path=tmp_path / "live.rrd")
    verdicts = classified(live, data)
    for k in [*range(len(data["t"])), 700]:  # the monitor draws the resent currents and force again
        live.currents(k * T, [1.0] * 4)
        live.contact(k * T, force[k], 0.0)
    live.close()
    assert twin_cli.main(["to-rerun", str(tmp_path / "bag"), "--out", str(tmp_path / "bag.rrd")]) == 0
    assert rrd_tools.verify(tmp_path / "bag.rrd").returncode == 0
    expected, got = rrd_tools.rows(tmp_path / "live.rrd"), rrd_tools.rows(tmp_path / "bag.rrd")
    drawn = {key: n for key, n in expected.items() if key[0].startswith(("/displacement", "/rho", "/orbit/rotor",
                                                                          "/currents", "/rub", "/monitor"))}
    assert {key: got[key] for key in drawn} == drawn
    assert drawn[(MOTION, "TextLog:text")] == len(verdicts) == 3 and drawn[("/rub/onset", "Scalars:scalars")] == 4
    rows = convert(tmp_path / "bag", tmp_path / "plain.rrd", classify=False)
    assert rows["/displacement/x"] == len(data["t"]) and MOTION not in rows and POINCARE not in rows


def test_blueprint_and_modes():
    assert isinstance(rerun_stream.blueprint(), rrb.Blueprint)
    assert rerun_stream.MODES is RERUN_MODES  # one list, named without importing the SDK (viz/modes.py)
    assert rerun_stream.open_stream("off", C0) is None
    with pytest.raises(ValueError, match="accepted"):
        rerun_stream.open_stream("viewer", C0)
    with pytest.raises(ValueError, match="rerun_file"):
        rerun_stream.open_stream("save", C0)


def _listening(port: int) -> set[str]:
    """Local addresses with a socket listening on ``port`` (from /proc/net/tcp and tcp6)."""
    out = set()
    for name in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = open(name).read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            addr, p = local.rsplit(":", 1)
            if state == "0A" and int(p, 16) == port:
                out.add(addr)
    return out


def test_serve_binds_to_loopback_only():
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    s = rerun_stream.open_stream("serve", C0, port=port)
    try:
        synthetic(s, 300)
        s.flush()
        assert _listening(port) == {"0100007F"}  # 127.0.0.1, and nothing on 0.0.0.0 or ::
    finally:
        s.close()
    assert s.server.poll() is not None and not _listening(port)  # the server it started is gone


def test_connect_streams_to_a_receiver_row_for_row(tmp_path):
    """``connect``: the stream reaches a gRPC receiver (here the rerun CLI saving what it gets, a
    stand-in for a viewer: no display on CI) with every row of the synthetic run."""
    import signal
    import subprocess
    import time

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    got = tmp_path / "received.rrd"
    env = {**os.environ, "RERUN_ANALYTICS": "0", "TELEMETRY_ENABLED": "false"}
    receiver = subprocess.Popen([rrd_tools.RERUN, "--save", str(got), "--port", str(port)], env=env,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + 30
        while not _listening(port) and time.monotonic() < deadline:
            time.sleep(0.1)
        s = rerun_stream.open_stream("connect", C0, url=f"rerun+http://127.0.0.1:{port}/proxy")
        n = 500
        synthetic(s, n)
        s.close()  # flushes and disconnects
        time.sleep(1.0)
    finally:
        receiver.send_signal(signal.SIGINT)
        try:
            receiver.wait(timeout=10)
        except subprocess.TimeoutExpired:
            receiver.kill()
    rows = rrd_tools.rows(got)
    for key in PER_SAMPLE:
        assert rows[key] == n, (key, rows)
    assert rows[("/orbit/stator", "LineStrips2D:strips")] == 1

"""The Rerun stream (pure, no DDS): a synthetic run saved to .rrd passes ``rerun rrd verify``, lists the
expected entities with one row per sample, rub events are logged on their transitions, and the
``serve`` sink listens on 127.0.0.1 only."""

from __future__ import annotations

import math
import os
import socket

import pytest
from rotor_monitor.viz import rerun_stream
from rotor_monitor.viz.modes import MODES as RERUN_MODES
from support import rrd_tools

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


def test_blueprint_and_modes():
    assert isinstance(rerun_stream.blueprint(), rerun_stream.rrb.Blueprint)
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

"""Streaming the twin to Rerun (rerun-sdk 0.41), batched.

Everything is logged on the timeline ``sim_time`` taken from the message stamps (sample k at
k·T), so a live run, a replay and an offline conversion of a bag give the same recording:

==========================  ==============================================================
``/displacement/x``, ``/y``  x, y of the rotor centre [mm], one row per sample
``/displacement/air_gap``    +c0 and -c0 [mm] (the stator), at most every ``REFERENCE_EVERY_S``
``/rho/value``               r/c0, one row per sample; ``/rho/air_gap`` = 1 (contact), likewise
``/orbit/stator``            the stator circle r = c0 [mm] (static, logged once)
``/orbit/path``              the orbit of each batch as one line strip [mm]
``/orbit/rotor``             the rotor centre [mm], one row per sample
``/currents``                the four pole currents [A], one row per /amb/coil_currents
``/rub/force``               |contact force| [N], one row per /rotor/contact
``/rub/events``              a text row when a rub starts and when it ends
``/rub/onset``               a marker at each rub start (its force [N]); ``/rho/rub_onset`` at 1
``/monitor/...``             what the live classifier concludes, per window (:mod:`.conclusions`)
``/commissioning/...``       a commissioning run's sensitivity as it is measured (:mod:`.frf_view`)
==========================  ==============================================================

The time series are drawn with min/max aggregation (``SeriesLines`` ``aggregation_policy``):
zoomed out, a pixel column shows the lowest and the highest sample it covers, so a peak of
r/c0 or of the contact force is visible at every zoom.  The layout is :mod:`.blueprint`'s.

Samples are buffered and sent with ``send_columns`` once a batch covers ``batch_s`` of
simulated time (or ``max_wait_s`` of wall time passed), a handful of calls per batch instead
of one ``log`` per message at 1 kHz.

Each ``send_columns`` call is one chunk, and a .rrd file sink keeps an index entry of every
chunk in memory until the file is closed, for the footer that ``rerun rrd verify`` requires
(rerun-sdk 0.41: ≈ 0.75 KiB per chunk; 30 minutes of 1 kHz data in 0.25 s batches grew the
process by 51 MiB). So ``save`` batches 10 s of simulated time by default (``SAVE_BATCH_S``: 6
chunks a minute; a recording of hours stays within a few MiB) and the live sinks 0.25 s, and
the constant air-gap lines are sent only every ``REFERENCE_EVERY_S`` (``bench/bench_recording_memory.py``;
docs/BENCHMARKS.md, "Long runs").  Writing the .rrd in pieces (a new file sink, or a new
stream, every minute) was measured and left out: each piece kept ~1.7 MiB alive in rerun-sdk
0.41, more than the index it would have freed.
"""

from __future__ import annotations

import math
import os
import shutil
import socket
import subprocess
import time
from pathlib import Path

os.environ.setdefault("RERUN_ANALYTICS", "0")
os.environ.setdefault("TELEMETRY_ENABLED", "false")

import numpy as np  # noqa: E402
import rerun as rr  # noqa: E402

from rotor_monitor.launch.process_group import stop_group  # noqa: E402
from rotor_monitor.viz.blueprint import TIMELINE, blueprint  # noqa: E402
from rotor_monitor.viz.conclusions import Conclusions  # noqa: E402
from rotor_monitor.viz.frf_view import FrfView  # noqa: E402
from rotor_monitor.viz.modes import MODES  # noqa: E402

__all__ = ["APP_ID", "MODES", "TIMELINE", "RerunStream", "blueprint", "open_stream", "stop_server"]

APP_ID = "rotor_twin"
POLES = ("pole_1_pos_x", "pole_2_pos_y", "pole_3_neg_x", "pole_4_neg_y")
MM = 1e3
SAVE_BATCH_S = 10.0  # simulated time per batch for a .rrd file (few chunks: the footer index stays small)
LIVE_BATCH_S = 0.25  # ... for a viewer (connect, serve, spawn): a lively display
REFERENCE_EVERY_S = 5.0  # the air-gap lines are constant: a point pair this often draws them


def _times(ns: list[int]) -> rr.TimeColumn:
    return rr.TimeColumn(TIMELINE, duration=np.asarray(ns, dtype=np.int64).astype("timedelta64[ns]"))


def _rerun_cli() -> str:
    """The ``rerun`` binary itself (not the Python wrapper in bin/, whose child would outlive a kill)."""
    try:
        import rerun_cli

        binary = Path(rerun_cli.__file__).with_name("rerun")
        if binary.exists():
            return str(binary)
    except ImportError:
        pass
    found = shutil.which("rerun")
    if not found:
        raise RuntimeError("rerun serve: no rerun executable found")
    return found


def _wait_port(port: int, timeout_s: float) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return True
        except OSError:
            time.sleep(0.05)
    return False


class RerunStream:
    """Buffers the twin's samples and sends them to a recording in batches."""

    def __init__(self, rec: rr.RecordingStream, air_gap_m: float, batch_s: float = LIVE_BATCH_S,
                 max_wait_s: float | None = None, server: subprocess.Popen | None = None,
                 reference_every_s: float = REFERENCE_EVERY_S):
        self.rec = rec
        self.c0 = air_gap_m
        self.batch_s = batch_s
        self.max_wait_s = max(0.5, batch_s) if max_wait_s is None else max_wait_s
        self.server = server
        self.rows: dict[str, int] = {}
        self.batches = 0
        self.chunks = 0
        self.reference_every_s = reference_every_s
        self.references = 0  # air-gap point pairs sent
        self._reference_t: int | None = None  # the last air-gap point pair
        self._last_t: int | None = None  # the last sample sent
        self.closed = False
        self._disp_t: list[int] = []
        self._x: list[float] = []
        self._y: list[float] = []
        self._cur_t: list[int] = []
        self._cur: list[float] = []
        self._f_t: list[int] = []
        self._f: list[float] = []
        self._a_t: list[int] = []  # a passive absorber's displacement relative to the disc (MODEL.md §5.3)
        self._a: list[float] = []
        self._ev_t: list[int] = []
        self._ev: list[str] = []
        self._onset_t: list[int] = []
        self._onset_f: list[float] = []
        self._last_xy: tuple[float, float] | None = None
        self._in_rub_since: int | None = None
        self._last_send = time.monotonic()
        self._log_static()
        self.conclusions = Conclusions(rec.log, self._send, air_gap_m)
        self.frf: FrfView | None = None  # a commissioning run's sensitivity (:meth:`commissioning`)

    def _log_static(self) -> None:
        c0 = self.c0 * MM
        a = np.linspace(0.0, 2 * math.pi, 361)
        log = self.rec.log
        log("/orbit/stator", rr.LineStrips2D([np.c_[c0 * np.cos(a), c0 * np.sin(a)]], colors=[[128, 128, 128]],
                                             labels=["stator (r = c0)"]), static=True)
        log("/orbit/path", rr.LineStrips2D.from_fields(colors=[[40, 120, 220]]), static=True)
        log("/orbit/rotor", rr.Points2D.from_fields(colors=[[230, 80, 30]], radii=[-4.0]), static=True)
        peaks = {"aggregation_policy": "minmax"}  # every zoom shows the extremes (module notes)
        log("/displacement/x", rr.SeriesLines(names=["x"], colors=[[40, 120, 220]], **peaks), static=True)
        log("/displacement/y", rr.SeriesLines(names=["y"], colors=[[230, 80, 30]], **peaks), static=True)
        log("/displacement/air_gap", rr.SeriesLines(names=["+c0", "-c0"], colors=[[128, 128, 128]] * 2),
            static=True)
        log("/rho/value", rr.SeriesLines(names=["r/c0"], colors=[[40, 160, 80]], **peaks), static=True)
        log("/rho/air_gap", rr.SeriesLines(names=["contact (r = c0)"], colors=[[128, 128, 128]]), static=True)
        log("/currents", rr.SeriesLines(names=list(POLES), **peaks), static=True)
        log("/absorber", rr.SeriesLines(names=["x_a - x", "y_a - y"], colors=[[40, 120, 220], [230, 80, 30]], **peaks),
            static=True)
        log("/rub/force", rr.SeriesLines(names=["|F_contact|"], colors=[[200, 40, 40]], **peaks), static=True)
        onset = rr.SeriesPoints(names=["rub onset"], colors=[[200, 40, 40]], markers=["cross"], marker_sizes=[6.0])
        log("/rub/onset", onset, static=True)
        log("/rho/rub_onset", onset, static=True)

    # -- input ----------------------------------------------------------------------------
    def displacement(self, t_ns: int, x: float, y: float) -> None:
        self._disp_t.append(t_ns)
        self._x.append(x)
        self._y.append(y)
        if len(self._disp_t) % 32 == 0:
            self._maybe_send()

    def currents(self, t_ns: int, currents) -> None:
        self._cur_t.append(t_ns)
        self._cur.extend(float(c) for c in currents[:4])

    def absorber(self, t_ns: int, dx: float, dy: float) -> None:
        """The absorber's displacement relative to the disc (m; drawn in mm)."""
        self._a_t.append(t_ns)
        self._a.extend((dx, dy))

    def contact(self, t_ns: int, fx: float, fy: float) -> None:
        f = math.hypot(fx, fy)
        self._f_t.append(t_ns)
        self._f.append(f)
        if f > 0.0 and self._in_rub_since is None:
            self._in_rub_since = t_ns
            self._ev_t.append(t_ns)
            self._ev.append(f"rub starts at t = {t_ns * 1e-9:.4f} s")
            self._onset_t.append(t_ns)
            self._onset_f.append(f)
        elif f == 0.0 and self._in_rub_since is not None:
            self._ev_t.append(t_ns)
            self._ev.append(f"rub ends at t = {t_ns * 1e-9:.4f} s after {(t_ns - self._in_rub_since) * 1e-6:.2f} ms")
            self._in_rub_since = None

    def conclusion(self, res, points_t, points_z, samples=None) -> None:
        """A classification window: its verdict (or None), new Poincaré points, samples (:mod:`.conclusions`)."""
        self.conclusions.add(res, points_t, points_z, samples)

    def commissioning(self, frf, limits, model=None) -> None:
        """Draw ``frf`` (:class:`~rotor_monitor.live.live_frf.LiveFrf`) as it is measured (:mod:`.frf_view`)."""
        self.frf = FrfView(self.rec.log, self._send, frf, limits, model)

    def frf_update(self, t_ns: int, changed) -> None:
        if self.frf is not None:
            self.frf.update(t_ns, changed)

    def _maybe_send(self) -> None:
        span = self._disp_t[-1] - self._disp_t[0]
        if span >= self.batch_s * 1e9 or time.monotonic() - self._last_send >= self.max_wait_s:
            self.flush()

    # -- output ---------------------------------------------------------------------------
    def _send(self, entity: str, times: list[int], columns) -> None:
        self.rec.send_columns(entity, indexes=[_times(times)], columns=columns)
        self.rows[entity] = self.rows.get(entity, 0) + len(times)
        self.chunks += 1  # one send_columns, one chunk of the recording

    def flush(self, final: bool = False) -> None:
        """Send everything buffered (``final``: also close the air-gap lines at the last sample)."""
        self._last_send = time.monotonic()
        if self._disp_t:
            t = self._disp_t
            x = np.asarray(self._x) * MM
            y = np.asarray(self._y) * MM
            self._send("/displacement/x", t, rr.Scalars.columns(scalars=x))
            self._send("/displacement/y", t, rr.Scalars.columns(scalars=y))
            self._send("/rho/value", t, rr.Scalars.columns(scalars=np.hypot(x, y) / (self.c0 * MM)))
            self._reference(t[0], t[-1])
            self._last_t = t[-1]
            self._send("/orbit/rotor", t, rr.Points2D.columns(positions=np.c_[x, y]))
            strip = np.c_[x, y]
            if self._last_xy is not None:
                strip = np.vstack([self._last_xy, strip])
            self._send("/orbit/path", [t[-1]], rr.LineStrips2D.columns(strips=[strip]))
            self._last_xy = (float(x[-1]), float(y[-1]))
            self.batches += 1
            self._disp_t, self._x, self._y = [], [], []
        if self._cur_t:
            n = len(self._cur_t)
            self._send("/currents", self._cur_t, rr.Scalars.columns(scalars=np.asarray(self._cur)).partition([4] * n))
            self._cur_t, self._cur = [], []
        if self._a_t:
            n = len(self._a_t)
            self._send("/absorber", self._a_t, rr.Scalars.columns(scalars=np.asarray(self._a) * MM).partition([2] * n))
            self._a_t, self._a = [], []
        if self._f_t:
            self._send("/rub/force", self._f_t, rr.Scalars.columns(scalars=np.asarray(self._f)))
            self._f_t, self._f = [], []
        if final and self._last_t is not None and self._last_t != self._reference_t:
            self._reference(self._last_t, self._last_t, final=True)
        if self._ev_t:
            self._send("/rub/events", self._ev_t, rr.TextLog.columns(text=self._ev, level=["WARN"] * len(self._ev)))
            self._ev_t, self._ev = [], []
        if self._onset_t:
            self._send("/rub/onset", self._onset_t, rr.Scalars.columns(scalars=np.asarray(self._onset_f)))
            self._send("/rho/rub_onset", self._onset_t, rr.Scalars.columns(scalars=np.ones(len(self._onset_t))))
            self._onset_t, self._onset_f = [], []
        self.conclusions.flush()
        if self.frf is not None:
            self.frf.flush()

    def _reference(self, first: int, last: int, final: bool = False) -> None:
        """The air-gap lines: a point pair at the first sample, then one every ``reference_every_s``."""
        if self._reference_t is None:
            ends = [first, last] if last != first else [first]
        elif final or last - self._reference_t >= self.reference_every_s * 1e9:
            ends = [last]
        else:
            return
        c0 = self.c0 * MM
        n = len(ends)
        self._send("/displacement/air_gap", ends,
                   rr.Scalars.columns(scalars=np.tile([c0, -c0], n)).partition([2] * n))
        self._send("/rho/air_gap", ends, rr.Scalars.columns(scalars=np.ones(n)))
        self._reference_t = last
        self.references += n

    def close(self) -> None:
        """Send the rest, finish the sink (the .rrd footer), stop a server started for ``serve``."""
        if self.closed:
            return
        self.closed = True
        try:
            self.flush(final=True)
            self.rec.flush(timeout_sec=10.0)
        finally:
            self.rec.disconnect()
            if self.server is not None:
                stop_server(self.server)


def stop_server(proc: subprocess.Popen) -> None:
    """Stop the server's whole process group: SIGTERM, then SIGKILL."""
    stop_group(proc)


def open_stream(mode: str, air_gap_m: float, *, path: str | Path | None = None, url: str = "",
                port: int = 9876, recording_id: str | None = None, batch_s: float = 0.0,
                commissioning: bool = False, absorber: bool = False) -> RerunStream | None:
    """A :class:`RerunStream` on the sink ``mode`` (``off`` gives None).

    ``batch_s``: simulated time per batch; 0 = ``SAVE_BATCH_S`` for ``save``, else ``LIVE_BATCH_S``.
    ``save`` writes ``path`` (.rrd); ``connect`` streams to ``url`` (default the local viewer);
    ``spawn`` starts a viewer (needs a display); ``serve`` starts a gRPC server bound to
    127.0.0.1:``port`` only (the SDK's own server would listen on every interface) and streams
    to it; a viewer connects with ``rerun rerun+http://127.0.0.1:PORT/proxy``.  ``commissioning``: the
    layout shows the measured sensitivity first (:mod:`.frf_view`); ``absorber``: it has a tab for a passive
    absorber's displacement relative to the disc.
    """
    if mode not in MODES:
        raise ValueError(f"rerun: {mode!r}; accepted: {', '.join(MODES)}")
    if mode == "off":
        return None
    rec = rr.RecordingStream(APP_ID, recording_id=recording_id)
    bp = blueprint(commissioning=commissioning, absorber=absorber)
    server = None
    if mode == "save":
        if not path:
            raise ValueError("rerun save: needs a file (rerun_file)")
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        rec.save(str(path), default_blueprint=bp)
    elif mode == "connect":
        rec.connect_grpc(url or None, default_blueprint=bp)
    elif mode == "spawn":
        rec.spawn(default_blueprint=bp)
    else:  # serve
        env = dict(os.environ, RERUN_ANALYTICS="0", TELEMETRY_ENABLED="false")
        server = subprocess.Popen([_rerun_cli(), "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port)],
                                  stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                  env=env, start_new_session=True)
        up = _wait_port(port, 15.0)
        time.sleep(0.2)
        if not up or server.poll() is not None:  # not listening, or another process holds the port
            stop_server(server)
            raise RuntimeError(f"rerun serve: could not serve on 127.0.0.1:{port} (port in use?)")
        rec.connect_grpc(f"rerun+http://127.0.0.1:{port}/proxy", default_blueprint=bp)
    if batch_s <= 0.0:
        batch_s = SAVE_BATCH_S if mode == "save" else LIVE_BATCH_S
    return RerunStream(rec, air_gap_m, batch_s=batch_s, server=server)

"""A run's waterfall in Rerun (``rotor-twin waterfall --bag``): one .rrd file.

==============================  ===================================================================
``/waterfall/spectrum``         each window's amplitude spectrum at its centre on ``sim_time``: a
                                line strip, x = whirl frequency [Hz], up = dB re c0 (a 2-D view's
                                y points down: y = −(dB + DB_RANGE), c0 at −DB_RANGE)
``/waterfall/orders/<order>``   the amplitude at the orders 1/2X (``1_2X``), 1X, 2X, 3X, −1X [dB re c0]
``/waterfall/spin_speed``       the window's mean spin speed [rad/s]
``/waterfall/components``       the window's components (orders, n.s., continuous), as text
``/waterfall/map``              the whole waterfall as a tensor (window × frequency, dB re c0;
                                static): the viewer draws it as a colour map
==============================  ===================================================================
"""

from __future__ import annotations

import os

os.environ.setdefault("RERUN_ANALYTICS", "0")
os.environ.setdefault("TELEMETRY_ENABLED", "false")

import numpy as np  # noqa: E402
import rerun as rr  # noqa: E402

from rotor_monitor.sweeps.waterfall import Waterfall, order_amplitude, order_name  # noqa: E402
from rotor_monitor.viz.blueprint import TIMELINE  # noqa: E402

ROOT = "/waterfall"
DB_RANGE = 100.0
#: the orders followed over the run (p, q)
ORDERS = ((1, 2), (1, 1), (2, 1), (3, 1), (-1, 1))
APP_ID = "rotor_twin"


def entity_name(p: int, q: int) -> str:
    """The entity of an order: ``1X``, ``-1X``, ``1_2X`` for 1/2X (a slash would nest it)."""
    return order_name(p, q).replace("/", "_")


def _db(a: np.ndarray, c0: float) -> np.ndarray:
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.clip(20 * np.log10(np.asarray(a, float) / c0), -DB_RANGE, 0.0)


def save_waterfall_rrd(wf: Waterfall, path) -> None:
    """Write ``wf`` (a run's waterfall: ``times_s`` set) to the .rrd file ``path``."""
    if wf.times_s is None:
        raise ValueError("a Rerun waterfall needs the instant of each spectrum (a run's, not a sweep's)")
    rec = rr.RecordingStream(APP_ID)
    rec.save(str(path))
    db = _db(wf.amplitude_m, wf.air_gap_m)
    rec.log(f"{ROOT}/map", rr.Tensor(db, dim_names=("window", "frequency"), value_range=(-DB_RANGE, 0.0)),
            static=True)
    for i, t in enumerate(wf.times_s):
        rec.set_time(TIMELINE, duration=float(t))
        f = wf.row_freq_hz(i)
        rec.log(f"{ROOT}/spectrum", rr.LineStrips2D([np.column_stack([f, -(db[i] + DB_RANGE)])], radii=0.5))
        rec.log(f"{ROOT}/spin_speed", rr.Scalars(float(wf.axis[i])))
        for p, q in ORDERS:
            a = order_amplitude(f, wf.amplitude_m[i], wf.f_spin_hz[i], p, q)
            if np.isfinite(a):
                rec.log(f"{ROOT}/orders/{entity_name(p, q)}", rr.Scalars(float(_db(a, wf.air_gap_m))))
        rec.log(f"{ROOT}/components", rr.TextLog(", ".join(wf.comps[i].names) or "no line"))
    rec.flush(timeout_sec=10.0)
    rec.disconnect()

"""The default Rerun layout of the twin (sent with the data; rerun-sdk 0.41).

Left, the time series against ``sim_time``: r/c0 with the contact line and the rub onsets, the
contact force with its onsets, the four pole currents, and (tabs) x, y, the classifier's
confidence and, with a passive absorber, its displacement relative to the disc.  Right: the
orbit of the last ``orbit_window_s`` over the stator circle next to the Poincaré map of the last
``poincare_window_s`` (points coloured by their window's class), the spectrum of the window at
the time cursor, and the class timeline (tab: the rub events).
"""

from __future__ import annotations

import rerun.blueprint as rrb
from rotor_sim.ros.topics import MOTION, POINCARE

from rotor_monitor.viz.conclusions import CONFIDENCE, SPECTRUM, SPECTRUM_HEIGHT, SPECTRUM_ORDERS
from rotor_monitor.viz.frf_view import LOG, PHASE, SENSITIVITY

TIMELINE = "sim_time"


def _recent(seconds: float) -> rrb.VisibleTimeRange:
    return rrb.VisibleTimeRange(TIMELINE, start=rrb.TimeRangeBoundary.cursor_relative(seconds=-seconds),
                                end=rrb.TimeRangeBoundary.cursor_relative())


def blueprint(orbit_window_s: float = 0.5, poincare_window_s: float = 10.0,
              commissioning: bool = False, absorber: bool = False) -> rrb.Blueprint:
    """The layout: the time series on the left; orbit, Poincaré map, spectrum and class timeline on the right
    (``commissioning``: the measured sensitivity and its phase in the first tabs of the bottom right;
    ``absorber``: a tab with the absorber's displacement relative to the disc beside x, y)."""
    margin = 0.3
    spectrum_bounds = rrb.VisualBounds2D(x_range=[-SPECTRUM_ORDERS - margin, SPECTRUM_ORDERS + margin],
                                         y_range=[-SPECTRUM_HEIGHT - margin, margin])
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.TimeSeriesView(origin="/rho", name="r / c0 (x: rub onset)"),
                rrb.TimeSeriesView(origin="/rub", contents=["/rub/force", "/rub/onset"], name="contact force [N]"),
                rrb.TimeSeriesView(origin="/currents", name="coil currents per pole [A]"),
                rrb.Tabs(
                    rrb.TimeSeriesView(origin="/displacement", name="x, y [mm] and air gap"),
                    rrb.TimeSeriesView(origin=CONFIDENCE, name="class confidence"),
                    *([rrb.TimeSeriesView(origin="/absorber", name="absorber relative to the disc [mm]")]
                      if absorber else []),
                ),
            ),
            rrb.Vertical(
                rrb.Horizontal(
                    rrb.Spatial2DView(origin="/orbit", name="orbit [mm]", time_ranges=[_recent(orbit_window_s)]),
                    rrb.Spatial2DView(origin=POINCARE, name="Poincaré map [mm]",
                                      time_ranges=[_recent(poincare_window_s)]),
                ),
                rrb.Spatial2DView(origin=SPECTRUM, name="window spectrum (x: orders of the spin; up: amplitude, "
                                  "20 dB a line)", visual_bounds=spectrum_bounds),
                rrb.Tabs(
                    *([rrb.Spatial2DView(origin=SENSITIVITY, name="measured |S| [dB, up] (x: 20 log10 f/Hz)"),
                       rrb.Spatial2DView(origin=PHASE, name="phase of S [deg / 5, up] (x: 20 log10 f/Hz)"),
                       rrb.TextLogView(origin=LOG, name="commissioning: one row per frequency")]
                      if commissioning else []),
                    rrb.TextLogView(origin=MOTION, name="motion class (one row per window)"),
                    rrb.TextLogView(origin="/rub/events", name="rub events"),
                ),
                row_shares=[3, 2, 2],
            ),
            column_shares=[1, 1],
        ),
        collapse_panels=True,
    )

"""The waterfall figure: the spectra of a :class:`~.waterfall.Waterfall` as a colour map.

x is the whirl frequency in Hz (positive: forward whirl, negative: backward), up the swept
quantity (for a run: its time, with the spin speed on the right-hand axis), the colour the
amplitude in dB re the air gap c0 (from ``DB_RANGE`` dB below c0).  The order lines p/q · f_s
of :data:`ORDER_LINES` are drawn over it (white, labelled at the top): a line that follows them
is synchronous or a sub-harmonic, one that stays at a fixed frequency is a free whirl.  A strip
at the right gives each row's class (the sweep's reference labels) in the class colours of
:mod:`.figures`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rotor_monitor.sweeps.figures import CLASS_COLOURS, GROUP_LABELS, class_key, plt
from rotor_monitor.sweeps.waterfall import Waterfall, order_name

#: the order lines drawn (p, q)
ORDER_LINES = ((1, 3), (1, 2), (1, 1), (2, 1), (3, 1), (-1, 1), (-1, 2))
AXIS_LABELS = {"spin_speed_rad_s": r"spin speed $\Omega$ [rad/s]"}
#: dB below c0 at the bottom of the colour scale
DB_RANGE = 90.0


def waterfall_figure(wf: Waterfall, path, title: str = "", max_order: float = 4.0):
    """Draw ``wf`` to ``path`` (PNG): ±``max_order`` orders of the fastest row."""
    n = wf.amplitude_m.shape[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        db = np.clip(20 * np.log10(wf.amplitude_m / wf.air_gap_m), -DB_RANGE, 0.0)
    has_class = any(wf.classes)
    fig, axes = plt.subplots(1, 2 if has_class else 1, figsize=(11, 6.5), squeeze=False,
                             gridspec_kw={"width_ratios": [30, 1]} if has_class else None, sharey=True)
    ax = axes[0, 0]
    timed = wf.times_s is not None  # a run: up is its time (a hold at one speed keeps its rows)
    order = np.arange(n) if timed else np.argsort(wf.axis, kind="stable")
    y = wf.times_s if timed else wf.axis[order]
    edges = _edges(y)
    mesh = None
    for j, i in enumerate(order):  # one band per spectrum: its own frequency grid (orders x f_s)
        f = wf.row_freq_hz(i)
        mesh = ax.pcolormesh(_edges(f), edges[j:j + 2], db[i][None, :], cmap="viridis", vmin=-DB_RANGE, vmax=0.0,
                             rasterized=True)
    fmax = max_order * float(np.nanmax(wf.f_spin_hz))
    ax.set_xlim(-fmax, fmax)
    ax.set_ylim(edges[0], edges[-1])
    fs = wf.f_spin_hz[order]
    for p, q in ORDER_LINES:
        ax.plot(p / q * fs, y, color="white", lw=0.8, ls="--", alpha=0.8)
        ax.annotate(order_name(p, q), (p / q * fs[-1], edges[-1]), xytext=(0, 3), textcoords="offset points",
                    ha="center", va="bottom", fontsize=8, rotation=90)
    ax.set_xlabel("whirl frequency [Hz] (negative: backward whirl)")
    unit = f" [{wf.axis_unit}]" if wf.axis_unit else ""
    label = AXIS_LABELS.get(wf.axis_name) or GROUP_LABELS.get(wf.axis_name, wf.axis_name) + unit
    if timed:
        ax.set_ylabel("time [s] (window centre)")
        right = ax.twinx()
        right.set_ylim(ax.get_ylim())
        ticks = np.unique(np.linspace(0, n - 1, 7).round().astype(int))
        right.set_yticks(y[ticks], [f"{wf.axis[i]:.4g}" for i in ticks])
        right.set_ylabel(label)
    else:
        ax.set_ylabel(label)
    cb = fig.colorbar(mesh, ax=axes[0, :].tolist(), orientation="horizontal", pad=0.1, fraction=0.05, aspect=50)
    cb.set_label("amplitude [dB re c0]")
    if has_class:
        strip = axes[0, 1]
        for j, i in enumerate(order):
            if wf.classes[i]:
                strip.axhspan(edges[j], edges[j + 1], color=CLASS_COLOURS[class_key(wf.classes[i])])
        strip.set_xticks([])
        strip.set_title("class", fontsize=8)
        handles = [plt.Line2D([], [], color=c, lw=4, label=k) for k, c in CLASS_COLOURS.items()
                   if any(class_key(n) == k for n in wf.classes if n)]
        ax.legend(handles=handles, loc="lower left", fontsize=8, framealpha=0.8)
    if title:
        fig.suptitle(title, fontsize=10)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path


def _edges(c: np.ndarray) -> np.ndarray:
    """Cell edges around the centres ``c`` (ascending): midpoints, the ends extended by half a step."""
    c = np.asarray(c, float)
    if c.size == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    mid = 0.5 * (c[1:] + c[:-1])
    return np.concatenate([[c[0] - (mid[0] - c[0])], mid, [c[-1] + (c[-1] - mid[-1])]])

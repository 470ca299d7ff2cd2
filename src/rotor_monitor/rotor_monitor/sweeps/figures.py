"""Figures of the analysis commands (matplotlib, Agg backend: no display needed).

* :func:`bifurcation_figure`: Poincaré radius r/c0 against the swept group, points coloured by
  class, sweep up and sweep down in different markers, the air gap r/c0 = 1 marked; under it the
  largest Lyapunov exponent of each point with the zero line (:func:`lyapunov_panel`).
* :func:`orbit_figure`: one parameter point on one page: time series, orbit with the stator
  circle, Poincaré map and amplitude spectrum.
* :func:`map_figure`: a 2-D regime map (:mod:`.regime_map`): the class of every grid point in
  the class colours, beside its largest Lyapunov exponent.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator, ScalarFormatter  # noqa: E402

#: colours of the classes (reference labels and, when used, the window classifier's), in the
#: one spelling of :func:`rotor_monitor.motion.window_vote.class_name`
CLASS_COLOURS = {
    "periodic-1": "#1f77b4",
    "periodic-2": "#17becf",
    "periodic-n": "#2ca02c",  # n >= 3
    "quasi-periodic": "#ff7f0e",
    "chaotic": "#d62728",
    "transient": "#7f7f7f",  # not settled to a class
    "unbounded": "#000000",
}
MARKERS = {"up": ("^", 9), "down": ("v", 9)}
#: the narrowest span (in c0) of the Poincaré panel of :func:`orbit_figure`
SECTION_MIN_SPAN = 0.05

GROUP_LABELS = {
    "sigma": r"detuning $\sigma = \bar\Omega - \omega_x$", "Omega": r"$\bar\Omega = \Omega/\omega_s$",
    "f": r"eccentricity $f = e/c_0$", "lambda1": r"asymmetry $\lambda_1$", "lambda3": r"asymmetry $\lambda_3$",
    "p": r"proportional gain $p = k_p c_0/I_0$", "d": r"derivative gain $d = k_d c_0 \omega_s/I_0$",
    "mu": r"damping $\mu$", "mu_r": r"friction $\mu_r$", "alpha": r"cubic stiffness $\alpha$",
    "beta": r"contact stiffness $\beta$", "Gamma": r"bearing group $\Gamma$", "delta": r"sag $\delta$",
    "motor.field_current_a": r"motor field current $I_j$ [A]",
    "stator.offset_x_m": r"stator offset $\xi_x$ [m]", "stator.offset_y_m": r"stator offset $\xi_y$ [m]",
}


def class_key(name: str) -> str:
    """Colour key of a class name (``periodic-7`` → ``periodic-n``)."""
    if name.startswith("periodic-"):
        n = int(name.split("-")[1])
        return name if n <= 2 else "periodic-n"
    if name not in CLASS_COLOURS:
        raise ValueError(f"class {name!r}: expected periodic-n, {', '.join(list(CLASS_COLOURS)[3:])}")
    return name


def bifurcation_figure(result, path, title: str = "", names=None, rho_clip: float = 3.0):
    """Draw a :class:`~rotor_monitor.sweeps.bifurcation.SweepResult` to ``path`` (PNG).

    ``names`` (n_branch, N) overrides the class of each point (default: the reference labels);
    radii above ``rho_clip`` are drawn at the clip line (unbounded points)."""
    names = result.names() if names is None else np.asarray(names)
    fig, (ax, lam_ax) = plt.subplots(2, 1, figsize=(11.5, 7.6), dpi=110, sharex=True,
                                     gridspec_kw={"height_ratios": [3, 1.2]})
    seen = set()
    for b, d in enumerate(result.directions):
        marker, _ = MARKERS.get(d, ("o", 6))
        for k, v in enumerate(result.values):
            r = result.rho[b, k]
            r = np.where(np.isfinite(r), np.minimum(r, rho_clip), rho_clip)
            key = class_key(str(names[b, k]))
            lab = None
            if (key, d) not in seen:
                seen.add((key, d))
                lab = f"{'periodic-n, n ≥ 3' if key == 'periodic-n' else key} ({d})"
            off = (0.18 if d == "down" else -0.18) * _step(result.values) if len(result.directions) > 1 else 0.0
            ax.scatter(np.full(r.shape, v + off), r, s=4 if d == "up" else 5, marker=marker, linewidths=0,
                       color=CLASS_COLOURS[key], alpha=0.8, label=lab)
    ax.axhline(1.0, color="k", lw=1.0, ls="--")
    ax.annotate("air gap r/c0 = 1 (stator)", xy=(0.005, 1.0), xycoords=("axes fraction", "data"), fontsize=8,
                va="bottom")
    lyapunov_panel(lam_ax, result, names)
    lam_ax.set_xlabel(GROUP_LABELS.get(result.param, result.param))
    ax.set_ylabel(r"Poincaré radius $r/c_0$ (one point per revolution)")
    ax.set_ylim(*_rho_limits(result.rho, rho_clip))
    ax.set_title(title or f"bifurcation diagram: {result.param} ({result.mode})", fontsize=9)
    handles, labels = ax.get_legend_handles_labels()
    order = sorted(range(len(labels)), key=lambda i: labels[i])
    ax.legend([handles[i] for i in order], [labels[i] for i in order], fontsize=7, markerscale=3,
              loc="upper left", bbox_to_anchor=(1.01, 1.0), framealpha=0.9, title="class (sweep)",
              title_fontsize=7)
    ax.grid(alpha=0.3)
    return _save(fig, path)


def lyapunov_panel(ax, result, names) -> None:
    """The largest Lyapunov exponent of each point (per τ, the reference label's; the CSV's
    ``lyapunov_per_tau``) against the swept group, coloured by class, with the zero line: λ > 0 is
    chaos, λ ≈ 0 a torus (quasi-periodic), λ < 0 a periodic orbit.  Unbounded points have none."""
    for b, d in enumerate(result.directions):
        marker, size = MARKERS.get(d, ("o", 6))
        lam = np.array([lab.lyapunov for lab in result.labels[b]], dtype=float)
        ok = np.isfinite(lam)
        colours = [CLASS_COLOURS[class_key(str(n))] for n in names[b]]
        off = (0.18 if d == "down" else -0.18) * _step(result.values) if len(result.directions) > 1 else 0.0
        ax.scatter(np.asarray(result.values)[ok] + off, lam[ok], s=size * 2, marker=marker, linewidths=0,
                   c=[c for c, o in zip(colours, ok) if o])
    ax.axhline(0.0, color="k", lw=1.0)
    ax.set_ylabel("largest Lyapunov\nexponent λ (per τ)")
    ax.grid(alpha=0.3)


def _rho_limits(rho: np.ndarray, clip: float) -> tuple[float, float]:
    """y-limits: from 0 for wide ranges, magnified onto the data (and the air gap) when every
    radius lies in a narrow band, as in a magnified regime window."""
    r = np.where(np.isfinite(rho), np.minimum(rho, clip), clip)
    lo, hi = float(np.min(r)), float(np.max(r))
    if lo > 0.5 * hi:
        lo, hi = min(lo, 1.0), max(hi, 1.0)
        pad = 0.08 * (hi - lo) + 1e-3
        return lo - pad, hi + pad
    return 0.0, max(1.1, hi) * 1.03


def _step(values) -> float:
    v = np.asarray(values, dtype=float)
    return float(np.min(np.diff(v))) if v.size > 1 else 0.0


def orbit_figure(orbit, path, title: str = ""):
    """Draw an :class:`~rotor_monitor.sweeps.orbit_data.OrbitData` to ``path`` (PNG): time series,
    orbit with the stator circle, Poincaré map and spectrum."""
    fig, axs = plt.subplots(2, 2, figsize=(11, 8.5), dpi=110)
    ts, ax_orb, ax_pm, ax_sp = axs[0, 0], axs[0, 1], axs[1, 0], axs[1, 1]
    n_show = min(orbit.u.size, orbit.samples_per_rev * orbit.revs_shown)
    rev = orbit.rev[-n_show:]
    tu = ts.twinx()
    tu.plot(rev, orbit.u[-n_show:], lw=0.6, color="0.6", label="u = x/c0 (right axis)")
    tu.set_ylabel("u = x/c0", color="0.45")
    ts.plot(rev, np.hypot(orbit.u, orbit.v)[-n_show:], lw=1.0, color="#1f77b4", label="r/c0")
    ts.axhline(1.0, color="k", lw=0.8, ls="--", label="stator r = c0")
    ts.set_zorder(tu.get_zorder() + 1)
    ts.patch.set_visible(False)
    ts.set_xlabel("shaft revolutions")
    ts.set_ylabel("r/c0")
    ts.set_title(f"time series (last {orbit.revs_shown} revolutions)", fontsize=9)
    ts.legend(fontsize=7, loc="lower left")
    th = np.linspace(0, 2 * np.pi, 400)
    ax_orb.plot(np.cos(th), np.sin(th), color="k", lw=1.2, label="stator r = c0")
    ax_orb.plot(orbit.u, orbit.v, lw=0.4, color="#1f77b4", alpha=0.8, label="orbit")
    ax_orb.set_aspect("equal")
    lim = max(1.1, float(np.nanmax(np.abs(np.r_[orbit.u, orbit.v]))) * 1.05)
    ax_orb.set_xlim(-lim, lim)
    ax_orb.set_ylim(-lim, lim)
    ax_orb.set_xlabel("u = x/c0")
    ax_orb.set_ylabel("v = y/c0")
    ax_orb.set_title("orbit (disk centre) and stator", fontsize=9)
    ax_orb.legend(fontsize=7, loc="upper right")
    ax_pm.scatter(orbit.section[:, 0], orbit.section[:, 1], s=3, color="#d62728")
    ax_pm.set_xlabel("u = x/c0 (air gaps)")
    ax_pm.set_ylabel("v = y/c0 (air gaps)")
    ax_pm.set_title(f"Poincaré map ({orbit.section.shape[0]} revolutions, phase {orbit.phase0:.2f} rad)"
                    + _section_axes(ax_pm, orbit.section), fontsize=9)
    ax_pm.grid(alpha=0.3)
    ax_sp.semilogy(orbit.freq_over_spin, np.maximum(orbit.amplitude, 1e-12), lw=0.7)
    ax_sp.set_xlim(-3, 3)
    top = float(np.nanmax(orbit.amplitude)) if orbit.amplitude.size else 1.0
    ax_sp.set_ylim(max(top * 1e-7, 1e-12), top * 3)
    ax_sp.set_xlabel(r"frequency / spin frequency $\omega/\Omega$  (> 0 forward whirl, < 0 backward)")
    ax_sp.set_ylabel("amplitude of u + i v (c0)")
    ax_sp.set_title("whirl spectrum (Hann window)", fontsize=9)
    ax_sp.grid(alpha=0.3, which="both")
    fig.suptitle(title, fontsize=10)
    return _save(fig, path)


def _section_axes(ax, section: np.ndarray) -> str:
    """Square, equal-scale limits around the section points, at least :data:`SECTION_MIN_SPAN`
    wide (a period-1 orbit's points coincide: matplotlib would zoom onto their round-off), and
    plain tick labels (no offset, no scientific notation).  Returns a line for the title when
    the points are too close to tell apart at that scale ("" otherwise)."""
    pts = section[np.all(np.isfinite(section), axis=1)]
    ax.set_aspect("equal", adjustable="box")
    for axis in (ax.xaxis, ax.yaxis):
        fmt = ScalarFormatter(useOffset=False)
        fmt.set_scientific(False)
        axis.set_major_formatter(fmt)
        axis.set_major_locator(MaxNLocator(nbins=6, steps=[1, 2, 2.5, 5, 10]))
    if not pts.size:
        return "\nno finite point"
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    spread = float(np.max(hi - lo))
    half = max(0.55 * spread, SECTION_MIN_SPAN / 2)
    cu, cv = (lo + hi) / 2
    ax.set_xlim(cu - half, cu + half)
    ax.set_ylim(cv - half, cv + half)
    if spread >= SECTION_MIN_SPAN / 100:
        return ""
    where = f"(u, v) = ({cu:.4f}, {cv:.4f})"
    return f"\nall points at {where}" + (f", within {spread:.0e} c0" if spread > 0 else "")


def _edges(values) -> np.ndarray:
    """Cell edges around grid values (midpoints; a single value gets a unit-wide cell)."""
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.r_[2 * v[0] - mid[0], mid, 2 * v[-1] - mid[-1]]


def map_figure(result, path, title: str = ""):
    """Draw a :class:`~rotor_monitor.sweeps.regime_map.MapResult` to ``path`` (PNG): left the
    class of each point (periodic-1, -2, -n, quasi-periodic, chaotic, transient, unbounded, a
    ``r`` on the points that rub), right λ per τ on a diverging scale centred on 0 (grey where
    there is none: unbounded points)."""
    from matplotlib.colors import ListedColormap, TwoSlopeNorm
    from matplotlib.patches import Patch

    s, a = result.spec, result.arrays
    keys = list(CLASS_COLOURS)
    code = np.vectorize(lambda n: keys.index(class_key(str(n))))(a["label"])
    xe, ye = _edges(s.x_values), _edges(s.y_values)
    fig, (ax, lam_ax) = plt.subplots(1, 2, figsize=(13, 5.2), dpi=110)
    ax.pcolormesh(
        xe,
        ye,
        code,
        cmap=ListedColormap([CLASS_COLOURS[k] for k in keys]),
        vmin=-0.5,
        vmax=len(keys) - 0.5,
        shading="flat",
    )
    if a["label"].size <= 400:
        for iy, yv in enumerate(s.y_values):
            for ix, xv in enumerate(s.x_values):
                if a["rub"][iy, ix]:
                    ax.text(xv, yv, "r", ha="center", va="center", fontsize=7, color="w")
    present = [k for i, k in enumerate(keys) if np.any(code == i)]
    ax.legend(
        [Patch(color=CLASS_COLOURS[k]) for k in present],
        ["periodic-n, n ≥ 3" if k == "periodic-n" else k for k in present],
        fontsize=7,
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        title="class (r: rub)",
        title_fontsize=7,
    )
    ax.set_title("motion class", fontsize=9)
    lam = np.ma.masked_invalid(a["lyapunov"])
    span = float(np.max(np.abs(lam))) if lam.count() else 1.0
    span = span if span > 0 else 1.0
    cmap = plt.get_cmap("coolwarm").with_extremes(bad="0.75")
    mesh = lam_ax.pcolormesh(xe, ye, lam, cmap=cmap, norm=TwoSlopeNorm(0.0, -span, span), shading="flat")
    fig.colorbar(mesh, ax=lam_ax, label="largest Lyapunov exponent λ (per τ)")
    lam_ax.set_title("λ > 0 chaos, ≈ 0 torus, < 0 periodic (grey: none, unbounded)", fontsize=9)
    for axis in (ax, lam_ax):
        axis.set_xlabel(GROUP_LABELS.get(s.x, s.x))
        axis.set_ylabel(GROUP_LABELS.get(s.y, s.y))
        axis.ticklabel_format(style="sci", scilimits=(-3, 4))  # SI axes (a clearance in m): ticks that fit
    fig.suptitle(title or f"regime map: {s.x} × {s.y}", fontsize=10)
    return _save(fig, path)


def _save(fig, path):
    """Lay out, write ``path`` (its folder created) and close the figure; returns ``path``."""
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path

"""Bifurcation sweeps of one dimensionless group with continuation (MODEL.md §2, §3).

A sweep steps a named group (``sigma``, ``Omega``, ``f``, ``lambda1``, ``lambda3``, ``p``/
``kp``, ``d``/``kd``, ``mu``, ``mu_r``, ``alpha``, ``beta``, ``Gamma``, ``delta``) through a
list of values, each point realised on a preset's rig with
:func:`rotor_sim.model.groups.params_from_groups`, or an SI parameter ``section.field`` (e.g. a
motor's field current ``motor.field_current_a``, MODEL.md §5.1) set on the rig as it is; each
point is integrated under the continuous PD law (the paper's loop).  Every point starts from
the previous point's final state (continuation), so a
branch is followed until it loses stability and the sweep up and the sweep down can end on
different orbits (the jump phenomenon, coexisting orbits).

Design (measured on the 2-core machine, docs/PHENOMENA.md §5): continuation makes the points
of one branch sequential, so the parallel batch members are the *branches and the Lyapunov
copies*: at each step of a ``both`` sweep the kernel advances four members at once (up and
down, each a fiducial and its perturbed copy, :mod:`.reference_labels`).  States are carried
from point to point in the dimensionless units of :mod:`.scaling`, so a group that changes
ω_s (δ, α) still continues the same orbit.

At every point the section radius ρ = r/c0 of the recorded revolutions is kept (the diagram
plots the last ``n_keep`` of them) with the point's reference label.

A rig with a passive absorber (``absorber.kind`` tmd or nes, MODEL.md §5.3) is swept on its eight
states (:mod:`.absorber_labels`): the absorber's state is continued with the disk's, its parameters
``absorber.*`` may be swept, and the labels (period, λ, peak r/c0) are those of the eight-state loop.
Without an absorber the sweep runs the 4-state kernels exactly as before.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from rotor_sim.model.groups import GROUP_NAMES, params_from_groups
from rotor_sim.model.params import ParameterError, TwinParams, field_specs, from_flat

from rotor_monitor.sweeps.absorber_labels import dense_check, label_points, start_states, state_width, transient
from rotor_monitor.sweeps.reference_labels import RHO_UNBOUNDED, ReferenceLabel
from rotor_monitor.sweeps.scaling import scale_of

#: command-line spellings of the gains: k_p, k_d in groups are p, d (MODEL.md §2)
ALIASES = {"kp": "p", "kd": "d", "Omega_bar": "Omega"}
SWEEPABLE = tuple(n for n in GROUP_NAMES) + ("sigma",)


def si_names() -> tuple[str, ...]:
    """The SI parameters a sweep may step (``section.field`` of every real-valued parameter, the
    absorber's too)."""
    return tuple(f"{s}.{f.name}" for s, f in field_specs() if f.type in ("float", float))


def group_name(name: str) -> str:
    """The group a sweep parameter name refers to (``kp`` → ``p``, ``kd`` → ``d``), or an SI
    parameter ``section.field`` as it is (e.g. ``motor.field_current_a``)."""
    if "." in name:
        if name not in si_names():
            raise ParameterError(f"--param: unknown {name!r}; accepted: a group ({', '.join(SWEEPABLE)}, kp, kd) "
                                 "or a real-valued parameter section.field of docs/PARAMETERS.md")
        return name
    g = ALIASES.get(name, name)
    if g not in SWEEPABLE:
        raise ParameterError(f"--param: unknown {name!r}; accepted: {', '.join(SWEEPABLE)}, kp, kd, "
                             "or a real-valued parameter section.field (e.g. motor.field_current_a)")
    return g


def apply_values(base: TwinParams, values: dict) -> TwinParams:
    """``base`` with the groups of ``values`` realised on its rig (:func:`params_from_groups`), then
    its SI ``section.field`` values set; ``base`` itself when there are none."""
    si = {k: float(v) for k, v in values.items() if "." in k}
    grp = {k: float(v) for k, v in values.items() if "." not in k}
    p = params_from_groups(grp, base) if grp else base
    return from_flat(si, p) if si else p


def point_at(base: TwinParams, param: str, value: float, fixed: dict | None = None) -> TwinParams:
    """The parameter point with ``param`` = ``value`` and ``fixed`` groups (or SI values) on
    ``base``'s rig.

    The preset's own groups are kept unless overridden; its controller mode is kept.
    """
    g = group_name(param)
    values = dict(fixed or {})
    values[g] = float(value)
    if g == "Omega":
        values.pop("sigma", None)
    if g == "sigma":
        values.pop("Omega", None)
    return apply_values(base, values)


@dataclass
class SweepResult:
    """One sweep: values (N,), per branch b (``directions[b]``) and value index k (in the
    order of ``values``, whatever the direction): section radii ``rho[b, k, :]`` (the last
    n_keep recorded revolutions, r/c0) and ``labels[b][k]``."""

    param: str
    values: np.ndarray
    directions: tuple[str, ...]
    rho: np.ndarray  # (n_branch, N, n_keep)
    section: np.ndarray  # (n_branch, N, n_keep, 4) dimensionless (u, v, u', v') of the disk
    labels: list[list[ReferenceLabel]]
    restarted: np.ndarray  # (n_branch, N) bool: started from rest after an unbounded point
    final: np.ndarray  # (n_branch, N, 4 or 8) dimensionless state at the end of each point (8: with the absorber)
    fixed: dict = field(default_factory=dict)
    preset: str = ""
    mode: str = ""
    n_transient: int = 0
    n_record: int = 0
    steps_per_rev: int = 400

    def names(self) -> np.ndarray:
        return np.array([[lab.name for lab in row] for row in self.labels])

    def branch(self, direction: str) -> int:
        return self.directions.index(direction)

    def to_npz(self, path) -> None:
        """Save everything (labels as columns) to a ``.npz`` file."""
        cols = {}
        for key in ("kind", "period", "lyapunov", "lyapunov_per_s", "period_error", "best_period",
                    "rho_section_max", "rho_max", "contact_fraction", "n_record"):
            cols["label_" + key] = np.array([[getattr(lab, key) for lab in row] for row in self.labels])
        cols["label_name"] = self.names()
        cols["label_rub"] = np.array([[lab.rub for lab in row] for row in self.labels])
        np.savez_compressed(
            path, param=self.param, values=self.values, directions=np.array(self.directions),
            rho=self.rho, section=self.section, restarted=self.restarted, final=self.final, preset=self.preset,
            mode=self.mode,
            fixed_names=np.array(list(self.fixed), dtype=str), fixed_values=np.array(list(self.fixed.values())),
            n_transient=self.n_transient, n_record=self.n_record, steps_per_rev=self.steps_per_rev, **cols)

    def to_csv(self, path) -> None:
        """One row per (branch, value): the label and the section radius range."""
        with open(path, "w") as fh:
            fh.write(f"direction,{self.param},label,period,lyapunov_per_tau,period_error,rho_section_min,"
                     "rho_section_max,rho_max_dense,contact_fraction,rub,restarted\n")
            for b, d in enumerate(self.directions):
                for k, v in enumerate(self.values):
                    lab = self.labels[b][k]
                    r = self.rho[b, k]
                    fh.write(f"{d},{v:.10g},{lab.name},{lab.period},{lab.lyapunov:.6g},{lab.period_error:.3g},"
                             f"{np.nanmin(r) if np.isfinite(r).any() else math.nan:.6g},"
                             f"{np.nanmax(r) if np.isfinite(r).any() else math.nan:.6g},"
                             f"{lab.rho_max:.6g},{lab.contact_fraction:.6g},{int(lab.rub)},"
                             f"{int(self.restarted[b, k])}\n")


def _orders(n: int, sweep: str) -> list[tuple[str, np.ndarray]]:
    up = np.arange(n)
    if sweep == "up":
        return [("up", up)]
    if sweep == "down":
        return [("down", up[::-1])]
    if sweep == "both":
        return [("up", up), ("down", up[::-1])]
    raise ParameterError(f"--sweep: expected up, down or both, got {sweep!r}")


def sweep(param: str, values: Sequence[float], base: TwinParams, direction: str = "both",
          fixed: dict | None = None, n_transient: int = 200, n_record: int = 1000, n_dense: int = 50,
          n_keep: int = 200, steps_per_rev: int = 400, state0=None, n_transient_first: int = 500,
          max_record: int | None = None, preset_name: str = "",
          progress: bool | object = False, threads: str | int = "auto") -> SweepResult:
    """Sweep ``param`` through ``values`` (sorted ascending) with continuation.

    Parameters
    ----------
    param : group name (or ``kp``/``kd``), see :data:`SWEEPABLE`.
    values : the parameter values; an ``up`` branch visits them in ascending order, ``down``
        in descending order.
    base : the rig (a preset) supplying the physical realisation and the controller mode.
    direction : ``up``, ``down`` or ``both`` (two branches integrated as parallel batch members).
    fixed : groups held fixed over the sweep (on top of the preset's).
    n_transient : revolutions discarded at each point after the parameter step.
    n_transient_first : revolutions discarded at the first point of a branch (from ``state0``).
    n_record : revolutions recorded at each point (Poincaré section and Lyapunov exponent).
    n_dense : revolutions checked at every RK4 step for contact, after the record.
    max_record : revolutions recorded at most at one point while its label is transient
        (:func:`.reference_labels.label_points`; default 4 × n_record).
    n_keep : recorded section points kept per point for the diagram.
    state0 : SI start state of the first point of every branch (default rest at the centre); with an
        absorber 8 values, or 4 (the absorber then starts at the disk's place and velocity).
    progress : True for a tqdm bar, or a tqdm-like object with ``update``.
    threads : numba threads of the Lyapunov pairs' one-revolution calls, or "auto" to choose by
        timing (:func:`.reference_labels.benettin`); the results do not depend on it.
    """
    g = group_name(param)
    vals = np.sort(np.asarray(values, dtype=np.float64))
    if vals.size < 1:
        raise ParameterError("--points: expected at least one value")
    fixed = dict(fixed or {})
    orders = _orders(vals.size, direction)
    nb = len(orders)
    pts = [point_at(base, g, v, fixed) for v in vals]  # validated once, before any integration
    n_keep = min(n_keep, n_record)
    rho = np.full((nb, vals.size, n_keep), np.nan)
    section = np.full((nb, vals.size, n_keep, 4), np.nan)
    labels: list[list[ReferenceLabel | None]] = [[None] * vals.size for _ in range(nb)]
    restarted = np.zeros((nb, vals.size), dtype=bool)
    w = state_width(pts)  # 4, or 8 with an absorber
    finals = np.full((nb, vals.size, w), np.nan)
    z = np.zeros((nb, w)) if state0 is None else np.tile(start_states(pts[:1], [state0])[0] / scale_of(pts[0], w),
                                                            (nb, 1))

    total = planned_revolutions(vals.size, nb, n_transient, n_record, n_dense, n_transient_first)
    bar = _progress(progress, total, f"sweep {g}")
    try:
        for step in range(vals.size):
            idx = [order[step] for _, order in orders]
            here = [pts[i] for i in idx]
            s = np.stack([z[b] * scale_of(here[b], w) for b in range(nb)])
            nt = n_transient if step > 0 else max(n_transient, n_transient_first)
            if nt > 0:
                s = transient(here, nt, steps_per_rev, s)
                _tick(bar, nb * nt)
            tick = (lambda k: _tick(bar, nb * k)) if bar is not None else None
            labs, sec, fin = label_points(here, s, n_record, steps_per_rev, max_record, progress=tick, threads=threads)
            labs = dense_check(here, labs, fin, n_dense, steps_per_rev)
            _tick(bar, nb * n_dense)
            for b in range(nb):
                k = idx[b]
                lab = labs[b]
                labels[b][k] = lab
                zs = sec[b, -n_keep:, :4] / scale_of(here[b])
                section[b, k] = zs
                rho[b, k] = np.hypot(zs[:, 0], zs[:, 1])
                zf = fin[b] / scale_of(here[b], w)
                finals[b, k] = zf
                if lab.kind == "unbounded" or not np.all(np.isfinite(zf)) or np.hypot(zf[0], zf[1]) > RHO_UNBOUNDED:
                    zf = np.zeros(w)  # the next point starts at rest at the centre
                    if step + 1 < vals.size:
                        restarted[b, orders[b][1][step + 1]] = True
                z[b] = zf
    finally:
        if bar is not None and progress is True:
            bar.close()
    return SweepResult(param=g, values=vals, directions=tuple(d for d, _ in orders), rho=rho, section=section,
                       labels=labels, restarted=restarted, final=finals, fixed=fixed, preset=preset_name,
                       mode=base.controller.mode, n_transient=n_transient, n_record=n_record,
                       steps_per_rev=steps_per_rev)


def planned_revolutions(n_values: int, n_branch: int, n_transient: int = 200, n_record: int = 1000,
                        n_dense: int = 50, n_transient_first: int = 500) -> int:
    """Revolutions a :func:`sweep` integrates, summed over its branches: the total of its progress
    (transient points that are run on add more)."""
    return n_branch * (n_values * (n_transient + n_record + n_dense) + max(0, n_transient_first - n_transient))


def _progress(progress, total, desc):
    if progress is True:
        from tqdm import tqdm

        return tqdm(total=total, desc=desc, unit="rev", unit_scale=True, leave=False)
    return progress or None


def _tick(bar, n):
    if bar is not None:
        bar.update(n)

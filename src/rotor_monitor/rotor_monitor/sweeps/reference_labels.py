"""Independent reference labels of a parameter point: periodic-n, quasi-periodic, chaotic or
unbounded (or transient: not settled to one of them), from long runs of the continuous PD law
(MODEL.md §2, the paper's loop), in the one spelling of the classes
(:func:`rotor_monitor.motion.window_vote.class_name`).

These labels are the ground truth against which faster, online classifiers are judged, so they
rest on two separate measurements of the attractor, both on long records:

1. **Strict Poincaré period.**  After ``n_transient`` revolutions the stroboscopic points
   z_j = (u, v, u′, v′) (MODEL.md §4; dimensionless, :mod:`.scaling`) of ``n_record``
   (1,000 by default) revolutions are recorded.  The point has *period n* when
   e_n = max_j ‖z_{j+n} − z_j‖_∞ < :data:`PERIOD_TOL` over every point of the second half of
   the record, for the smallest such n <= :data:`MAX_PERIOD`, **and the orbit has settled**:
   e_n over the last quarter is below :data:`PERIOD_FLOOR` or not smaller than half its value
   over the third quarter.  The settling test is needed: a period-1 orbit whose transient
   decays slowly through complex Floquet multipliers near e^(±2πi/3) (close to a torus
   bifurcation) passes e_3 < 1e-6 long before e_1 does, and was seen to fake a "period-3"
   (off, μ = 0.2, f = 0.5, μ_r = 0.05, Ω̄ = 2.6: e_3 = 2e-7 after 700 revolutions, period-1
   after 3,000).  A fake shrinks from quarter to quarter with the transient; a real orbit
   repeats at the integrator's reproducibility (≈ 1e-14, contact steps split at r = c0).
2. **Largest Lyapunov exponent** (Benettin et al. 1980): a fiducial and a perturbed copy,
   ‖δz‖ = :data:`D0` apart, are integrated as two members of the batch kernel
   (``rotor_controller.offline.closed_loop``); after every revolution the separation is measured, its
   logarithmic growth accumulated and the copy put back at distance D0 along the separation.
   λ = Σ ln(‖δz_j‖/D0) / T over the record of T = n_record · 2π/Ω̄ in units of τ = ω_s t
   (λ is in 1/τ; ``lyapunov_per_s`` = λ ω_s).

Label (first rule that applies):

* ``unbounded``: a state is not finite or a section point has ρ > :data:`RHO_UNBOUNDED`;
* ``periodic`` (name ``periodic-n``): a strict, settled period n;
* ``chaotic``: no period and λ > Λc(T);
* ``quasi-periodic``: no period, |λ| <= Λ0(T) (the largest exponent of a torus is 0), and the
  section is not contracting (the closest return min_n e_n does not halve from the 3rd to the
  4th quarter of the record, as it does while a stable orbit is still being approached);
* ``transient``: anything else, i.e. the motion has not settled to one of the classes above
  within the record: a period that has not settled, λ < −Λ0 without a period (a stable orbit
  still converging, or of period > MAX_PERIOD), or Λ0 < λ <= Λc (an exponent that a longer
  record has still to tell from 0 or from chaos).  It is the window classifier's class of a
  window that has not settled (docs/CLASSIFIER.md §3), decided here over the whole record.  A
  transient point is run on for another record (up to ``max_record`` revolutions in all) and
  labelled again; only what is still transient then keeps the label.

Thresholds, and why:

* :data:`PERIOD_TOL` = 1e-6 (in c0 and c0 ω_s): settled orbits repeat to ≈ 1e-14 (measured on
  every periodic point of the presets' sweeps); a torus or a chaotic set never returns to
  within 1e-6 at each of 500 consecutive points.  :data:`PERIOD_FLOOR` = 1e-10 is the level
  below which an orbit counts as repeating exactly (4 decades above the ≈ 1e-14 seen).
* :data:`MAX_PERIOD` = 100: the paper's longest orbit is period-10; 100 leaves every candidate
  period at least 5 repetitions in the 500 points tested.
* :data:`D0` = 1e-8: 8 decades above the round-off of an O(1) state and small enough to stay
  linear over one revolution at the largest exponents measured (≈ 0.8 per revolution).
* Λ0(T) = max(:data:`LAMBDA_ZERO_MIN`, 1.5 ln(T)/T).  On a torus the separation of two
  trajectories grows at most linearly in time, so the finite-time estimate is
  ≲ ln(T)/T: 1.6e-3/τ for 1,000 revolutions at Ω̄ = 1.2 (T = 5,200 τ).  Measured on tori:
  |λ| <= 1.5e-3/τ over 1,000 revolutions and <= 4e-3/τ over 500–600.
* Λc(T) = max(:data:`LAMBDA_CHAOS_MIN`, 2 Λ0(T)) with LAMBDA_CHAOS_MIN = 0.01/τ: the chaotic
  presets measure 0.02–0.2/τ; periodic orbits lie at −(μ + Γd)/2 or below.
* :data:`RHO_UNBOUNDED` = 10 air gaps: the bounded motions seen stay below ρ ≈ 5.5 (deep
  annular rub at f = 1.5); the friction-driven backward whirl of MODEL.md §3 grows through
  ρ = 40–100 within a few hundred revolutions (the rotor has left the model).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from rotor_controller.offline.closed_loop import batch_inputs, batch_pd, batch_poincare, poincare_phases
from rotor_sim.model.groups import natural_frequency
from rotor_sim.model.params import TwinParams

from rotor_monitor.motion.window_vote import class_name
from rotor_monitor.sweeps.benettin import benettin_run
from rotor_monitor.sweeps.dense_orbit import contact_stats
from rotor_monitor.sweeps.scaling import revolution_tau, state_scale, to_scaled

PERIOD_TOL = 1e-6
PERIOD_FLOOR = 1e-10
MAX_PERIOD = 100
D0 = 1e-8
LAMBDA_ZERO_MIN = 2e-3
LAMBDA_CHAOS_MIN = 1e-2
RHO_UNBOUNDED = 10.0
#: ρ above which a dense sample counts as contact for :attr:`ReferenceLabel.rub` (a grazing
#: orbit at 1 + 1e-9 is numerically "no rub")
RUB_TOL = 1e-6

#: the batch kernel of ``closed_loop`` (continuous PD), called directly so that one revolution
#: per call does not re-pack the parameter points (the public ``batch_poincare`` re-packs them)
_batch_kernel = batch_pd

#: a fixed unit direction for the initial perturbation (deterministic labels)
_DIR0 = np.array([1.0, -0.7, 0.4, 0.9]) / np.linalg.norm([1.0, -0.7, 0.4, 0.9])


def lambda_zero(record_tau: float) -> float:
    """Λ0(T): |λ| up to this is "zero" for a record of T (τ units)."""
    return max(LAMBDA_ZERO_MIN, 1.5 * math.log(record_tau) / record_tau)


def lambda_chaos(record_tau: float) -> float:
    """Λc(T): λ above this is chaos for a record of T (τ units)."""
    return max(LAMBDA_CHAOS_MIN, 2.0 * lambda_zero(record_tau))


@dataclass(frozen=True)
class ReferenceLabel:
    """The reference label of one parameter point (see the module docstring)."""

    kind: str
    period: int  # n of periodic-n, else 0
    lyapunov: float  # largest exponent, 1/τ (nan when unbounded)
    lyapunov_per_s: float
    period_error: float  # e_n of the detected (or best) n over the second half of the record
    best_period: int  # n minimising e_n (= period when periodic)
    settled: bool  # the period test passed and did not shrink from the 3rd to the 4th quarter
    rho_section_max: float  # largest r/c0 over the recorded section points
    rho_max: float  # largest r/c0 over the dense check (nan if not run)
    contact_fraction: float  # fraction of the dense check in contact
    n_record: int  # revolutions of the record the label is drawn from
    n_total: int  # revolutions recorded in all (> n_record when transient points were run on)
    record_tau: float  # T of the record in units of τ

    @property
    def name(self) -> str:
        return class_name(self.kind, self.period)

    @property
    def rub(self) -> bool:
        """Contact during the dense check (ρ > 1 + RUB_TOL)."""
        return bool(self.rho_max > 1.0 + RUB_TOL)

    def to_dict(self) -> dict:
        return {**asdict(self), "name": self.name, "rub": self.rub}


def period_errors(z: np.ndarray, max_period: int = MAX_PERIOD) -> np.ndarray:
    """e[n-1] = max_j ‖z_{j+n} − z_j‖_∞ for n = 1..max_period over a record z (n_rec, 4)."""
    n_rec = z.shape[0]
    e = np.full(max_period, np.inf)
    for n in range(1, min(max_period, n_rec - 1) + 1):
        e[n - 1] = np.max(np.abs(z[n:] - z[:-n]))
    return e


def strict_period(z: np.ndarray, tol: float = PERIOD_TOL, max_period: int = MAX_PERIOD) -> tuple[int, int, float]:
    """(period or 0, best n, its error) of section points z (n, 4): the smallest n whose e_n < tol."""
    e = period_errors(z, max_period)
    ok = np.nonzero(e < tol)[0]
    if ok.size:
        n = int(ok[0]) + 1
        return n, n, float(e[n - 1])
    best = int(np.argmin(e)) + 1
    return 0, best, float(e[best - 1])


def has_settled(z_half: np.ndarray, n: int) -> bool:
    """Whether e_n over the last half of ``z_half`` is at the floor or no longer shrinking."""
    q = z_half.shape[0] // 2
    e3 = float(np.max(np.abs(z_half[n:q] - z_half[:q - n])))
    e4 = float(np.max(np.abs(z_half[q + n:] - z_half[q:-n])))
    return e4 <= PERIOD_FLOOR or e4 >= 0.5 * e3


def is_contracting(z_half: np.ndarray, max_period: int = MAX_PERIOD) -> bool:
    """Whether the closest return of the section points (min over n of e_n) shrinks by more
    than half from the 3rd to the 4th quarter: a stable orbit still being approached."""
    q = z_half.shape[0] // 2
    top = min(max_period, q // 2)
    e3 = min(float(np.max(np.abs(z_half[n:q] - z_half[:q - n]))) for n in range(1, top + 1))
    e4 = min(float(np.max(np.abs(z_half[q + n:] - z_half[q:-n]))) for n in range(1, top + 1))
    return e4 < 0.5 * e3


def decide(period: int, settled: bool, lam: float, finite: bool, rho_section_max: float,
           record_tau: float, contracting: bool = False) -> str:
    """The label rule of the module docstring."""
    if not finite or not (rho_section_max <= RHO_UNBOUNDED):
        return "unbounded"
    if period > 0:
        return "periodic" if settled else "transient"
    if lam > lambda_chaos(record_tau):
        return "chaotic"
    if abs(lam) <= lambda_zero(record_tau) and not contracting:
        return "quasi-periodic"
    return "transient"


def label_from_record(section_si: np.ndarray, lam: float, p: TwinParams, rho_max=math.nan,
                      contact_fraction=math.nan, n_total: int | None = None) -> ReferenceLabel:
    """Label one point from its recorded section (n_rec, 4 or 8) SI and its exponent (1/τ)."""
    z = to_scaled(section_si, p)  # (n_rec, 4), or 8 with an absorber: the period test sees all
    finite = bool(np.all(np.isfinite(z)))
    rho_sec = float(np.max(np.hypot(z[:, 0], z[:, 1]))) if finite else math.inf
    period, best, err, settled, contracting = 0, 0, math.nan, False, False
    if finite and rho_sec <= RHO_UNBOUNDED:
        half = z[z.shape[0] // 2:]
        period, best, err = strict_period(half)
        settled = period > 0 and has_settled(half, period)
        contracting = period == 0 and is_contracting(half)
    T = z.shape[0] * revolution_tau(p)
    kind = decide(period, settled, lam, finite, rho_sec, T, contracting)
    return ReferenceLabel(kind=kind, period=period if kind == "periodic" else 0,
                          lyapunov=float(lam), lyapunov_per_s=float(lam) * natural_frequency(p),
                          period_error=err, best_period=best, settled=settled, rho_section_max=rho_sec,
                          rho_max=float(rho_max), contact_fraction=float(contact_fraction),
                          n_record=int(z.shape[0]), n_total=int(n_total or z.shape[0]), record_tau=T)


class _Packed:
    """Kernel inputs of N points, each duplicated (fiducial i, perturbed N + i)."""

    def __init__(self, points: list[TwinParams]):
        if any(q.absorber.kind != "none" for q in points):  # 8 states: sweeps.absorber_labels labels them
            raise ValueError("points: a point with an absorber has 8 states; label it with sweeps.absorber_labels")
        P, G, om = batch_inputs(points)
        phi = poincare_phases(points)
        self.P, self.G = np.concatenate([P, P]), np.concatenate([G, G])
        self.omega, self.phi = np.concatenate([om, om]), np.concatenate([phi, phi])
        self.scale = np.stack([state_scale(q) for q in points])
        self.rev_tau = np.array([revolution_tau(q) for q in points])


def benettin(points: list[TwinParams], states0, n_rev: int, steps_per_rev: int = 400, d0: float = D0,
             progress=None, threads: str | int = "auto"):
    """Largest Lyapunov exponent of each point: fiducial and perturbed copy integrated as two
    batch members, renormalised after every revolution.

    Returns ``(lam, section, final)``: lam (N,) in 1/τ (nan if a copy stopped being finite),
    section (N, n_rev, 4) the fiducial's SI section points, final (N, 4) its last state.
    ``progress`` is called with 1 after each revolution.  ``threads``: the numba thread count
    of the one-revolution calls, or "auto" to choose it by timing (:data:`rotor_monitor.sweeps.benettin.PROBE_EVERY`).
    """
    n = len(points)
    pk = _Packed(points)
    fid = np.array(states0, dtype=np.float64).reshape(n, 4)
    spr = int(steps_per_rev)

    def one_revolution(states, out):
        _batch_kernel(states, pk.G, pk.phi, pk.omega, spr, 1, pk.P, out)

    return benettin_run(fid, _DIR0, pk.scale, pk.rev_tau, n_rev, one_revolution, d0, progress, threads)


def label_points(points: list[TwinParams], states, n_record: int = 1000, steps_per_rev: int = 400,
                 max_record: int | None = None, progress=None, threads: str | int = "auto"):
    """Record, label, and run transient points on (up to ``max_record`` revolutions in all,
    default 4 × n_record) with a fresh record each time; ``threads`` as :func:`benettin`.

    Returns ``(labels, section, final)``: section (N, n_record, 4) SI is each point's last
    record, final (N, 4) its last state.
    """
    return label_with(benettin, points, states, n_record, steps_per_rev, max_record, progress, threads)


def label_with(measure, points: list[TwinParams], states, n_record: int, steps_per_rev: int,
               max_record: int | None, progress, threads):
    """:func:`label_points` with the record taken by ``measure`` (:func:`benettin`, or the 8-state
    ``absorber_labels.benettin8``): the transient points run on with fresh records."""
    n = len(points)
    max_record = 4 * n_record if max_record is None else max_record
    lam, section, final = measure(points, states, n_record, steps_per_rev, progress=progress, threads=threads)
    labels = [label_from_record(section[i], lam[i], points[i]) for i in range(n)]
    total = n_record
    while total + n_record <= max_record:
        todo = [i for i in range(n) if labels[i].kind == "transient"]
        if not todo:
            break
        lam2, sec2, fin2 = measure([points[i] for i in todo], final[todo], n_record, steps_per_rev,
                                   progress=progress, threads=threads)
        total += n_record
        for k, i in enumerate(todo):
            section[i], final[i] = sec2[k], fin2[k]
            labels[i] = label_from_record(sec2[k], lam2[k], points[i], n_total=total)
    return labels, section, final


def _with_contact(labels, rho_max, frac):
    from dataclasses import replace

    return [replace(lab, rho_max=float(r), contact_fraction=float(f)) for lab, r, f in zip(labels, rho_max, frac)]


def dense_check(points: list[TwinParams], labels, final, n_dense: int, steps_per_rev: int = 400):
    """Add the contact statistics of ``n_dense`` revolutions checked at every RK4 step (from
    ``final``, which is advanced) to the labels."""
    n = len(points)
    rho_max = np.full(n, math.nan)
    frac = np.full(n, math.nan)
    ok = np.isfinite(final).all(axis=1)
    if n_dense > 0 and ok.any():
        idx = np.nonzero(ok)[0]
        rm, fr, fin = contact_stats([points[i] for i in idx], final[idx], n_dense, steps_per_rev)
        rho_max[idx], frac[idx], final[idx] = rm, fr, fin
    return _with_contact(labels, rho_max, frac)


def reference_labels(points: list[TwinParams], states0=None, n_transient: int = 500, n_record: int = 1000,
                     n_dense: int = 100, steps_per_rev: int = 400, max_record: int | None = None,
                     progress=None, threads: str | int = "auto"):
    """Reference labels of many points at once (each an independent batch pair).

    ``n_transient`` revolutions from ``states0`` (SI (N, 4), default rest at the bearing
    centre) are discarded, then ``n_record`` are recorded with the Lyapunov copy (transient
    points run on, :func:`label_points`), then ``n_dense`` revolutions are checked at every
    RK4 step for contact (:attr:`ReferenceLabel.rub`).  ``threads`` as :func:`benettin`.

    Returns ``(labels, section, final)``: the labels, the last recorded SI section points
    (N, n_record, 4) and the final SI states, to continue from.
    """
    n = len(points)
    s0 = np.zeros((n, 4)) if states0 is None else np.array(states0, dtype=np.float64).reshape(n, 4)
    if n_transient > 0:
        _, s0 = batch_poincare(points, n_transient, steps_per_rev, s0, poincare_phases(points))
        if progress is not None:
            progress(n_transient)
    labels, section, final = label_points(points, s0, n_record, steps_per_rev, max_record, progress, threads)
    labels = dense_check(points, labels, final, n_dense, steps_per_rev)
    if progress is not None:
        progress(n_dense)
    return labels, section, final

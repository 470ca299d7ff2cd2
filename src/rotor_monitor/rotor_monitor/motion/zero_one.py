"""The 0-1 test for chaos (Gottwald & Melbourne), correlation method.

Which test and why
------------------
The classifier uses the 0-1 test, not a largest-Lyapunov estimate from the data:

* It works on the Poincaré series itself, one value per revolution, with no phase-space
  reconstruction: no embedding dimension, delay, Theiler window or choice of a linear
  scaling region, each of which a Rosenstein / Kantz estimate needs and each of which is
  fragile on windows of ~100 revolutions.
* Its output is bounded (K in [0, 1]), so it maps onto a threshold and a confidence.
* Measurement noise makes a Lyapunov estimate positive on any motion; the 0-1 test is also
  pushed towards 1 by noise on a *periodic* series, which is why the classifier decides
  periodicity first, on the section's return distances, and consults K only for motion that
  is not periodic (quasi-periodic versus chaotic), where noise of 1 % is small against the
  bounded oscillation of a quasi-periodic series.

The method (Gottwald & Melbourne, SIAM J. Appl. Dyn. Syst. 8 (2009) 129, "On the
implementation of the 0-1 test for chaos"), for a series φ(j), j = 1..N, with its mean removed:

    θ_c(n) = Σ_{j<=n} φ(j) e^{i j c}                      (the translation variables p + i q)
    M_c(n) = mean_j |θ_c(j + n) − θ_c(j)|²,  n = 1..n_cut, n_cut = N / 10
    K_c    = corr(n, M_c(n))                              (correlation method)
    K      = median of K_c over c drawn in (π/5, 4π/5)

Bounded θ_c (regular motion) gives a bounded M_c and K ≈ 0; diffusive θ_c (chaos) gives
M_c ∝ n and K ≈ 1.  Removing the mean replaces the paper's V_osc correction (that term is
proportional to the squared mean).  A complex φ (the x + i y section points) is used as it is:
the sum then runs in the plane, with the same bounded / diffusive dichotomy.  The values of c
come from a fixed seed, so the statistic is reproducible.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Number of random c values (GM 2009 use 100).
N_C = 100
#: Fewest points for which the test is run (n_cut = 3 correlation points below that).
MIN_POINTS = 32
_SEED = 20090101


@dataclass(frozen=True)
class ZeroOneResult:
    """K (median over c), its interquartile range over c, and the series length used."""

    K: float
    K_iqr: float
    n_points: int

    def to_dict(self) -> dict:
        return {"K": self.K, "K_iqr": self.K_iqr, "n_points": self.n_points}


def _c_values(n_c: int) -> np.ndarray:
    return np.random.default_rng(_SEED).uniform(np.pi / 5, 4 * np.pi / 5, n_c)


def zero_one_test(phi, n_c: int = N_C, ncut_fraction: float = 0.1) -> ZeroOneResult:
    """0-1 test for chaos of a real or complex series (one value per revolution).

    Returns K = NaN when the series has fewer than :data:`MIN_POINTS` points or no variance.
    """
    phi = np.asarray(phi)
    n = len(phi)
    if n < MIN_POINTS:
        return ZeroOneResult(float("nan"), float("nan"), n)
    phi = phi - phi.mean()
    spread = np.sqrt(np.mean(np.abs(phi) ** 2))
    if spread == 0:
        return ZeroOneResult(float("nan"), float("nan"), n)
    phi = phi / spread
    c = _c_values(n_c)
    j = np.arange(1, n + 1)
    theta = np.cumsum(phi[None, :] * np.exp(1j * c[:, None] * j[None, :]), axis=1)  # (n_c, N)
    ncut = max(3, int(n * ncut_fraction))
    m = n - ncut
    lags = np.arange(1, ncut + 1)
    M = np.empty((n_c, ncut))
    for k, lag in enumerate(lags):
        d = theta[:, lag:lag + m] - theta[:, :m]
        M[:, k] = np.mean(d.real**2 + d.imag**2, axis=1)
    xs = lags - lags.mean()
    Ms = M - M.mean(axis=1, keepdims=True)
    den = np.sqrt((xs**2).sum() * (Ms**2).sum(axis=1))
    Kc = np.where(den > 0, (Ms @ xs) / np.where(den > 0, den, 1.0), 0.0)
    q1, med, q3 = np.percentile(Kc, [25, 50, 75])
    return ZeroOneResult(float(med), float(q3 - q1), n)

"""Removal of white measurement noise before sectioning (docs/CLASSIFIER.md §2, "Denoising").

A short-time spectral subtraction of z = x + i y: blocks of :func:`block_length` samples,
periodic Hann window at 50 % overlap (the windows add up to exactly 1, so an unmodified
signal is rebuilt bit for bit up to round-off), each bin scaled by the Wiener-type gain
G = max(0, 1 − β N0 / |Z|²), N0 = σ² Σ w² the expected power of white noise of σ per sample
in a bin, β = :data:`OVER_SUBTRACTION`.  Lines and a chaotic continuum that stand above the
white floor keep G ≈ 1; the empty rest of the band, where only noise has power, goes to 0.
The series is extended at both ends by odd reflection (2 z0 − z(−k), value and slope
continuous) so that every sample lies where the windows add up to 1.

The gains depend on the data, but for the class they act like a filter: every bin of a line
or of the continuum that can be seen above the noise passes, so a period-n orbit whose
sub-harmonic lines stand above the floor stays period-n, a torus keeps its incommensurate
lines and chaos its continuum.  Structure below the floor was not resolvable anyway.

The noise left after the filter (in the kept bins) is measured, not modelled: the same gains
are applied to a seeded white-noise realisation of σ, and its rms is the residual noise
``sigma_left``.  The classifier's return tolerance uses it (:mod:`.tolerance`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: β of the gain: a noise-only bin (|Z|² exponential about N0) keeps a gain above 0 with
#: probability e^−3 = 5 %, and then a small one; a bin at 10 N0 keeps 0.7.
OVER_SUBTRACTION = 3.0
#: Longest block, samples (2^12: 200 revolutions at 20 samples per revolution).
MAX_BLOCK = 4096
#: Shortest block, samples.
MIN_BLOCK = 64
#: Share of the Nyquist frequency above which the white floor is measured (:func:`noise_rms`).
NOISE_BAND = 0.6
#: Seed of the white-noise realisation that measures the residual noise (deterministic results).
NOISE_SEED = 20260417


@dataclass(frozen=True)
class Denoised:
    """A denoised series ``z`` and the white noise per sample before (``sigma``) and after
    (``sigma_left``) the filter, in the unit of z."""

    z: np.ndarray
    sigma: float
    sigma_left: float

    @property
    def gain(self) -> float:
        """sigma_left / sigma (1 when there was no noise)."""
        return self.sigma_left / self.sigma if self.sigma > 0 else 1.0


def block_length(n: int) -> int:
    """Largest power of two <= n / 2, within [MIN_BLOCK, MAX_BLOCK] (0: series too short)."""
    if n < 2 * MIN_BLOCK:
        return 0
    return int(min(MAX_BLOCK, 2 ** int(np.floor(np.log2(n / 2)))))


def hann(n: int) -> np.ndarray:
    """Periodic Hann window: at 50 % overlap the windows sum to 1."""
    return 0.5 - 0.5 * np.cos(2 * np.pi * np.arange(n) / n)


def _frames(n: int, block: int) -> tuple[int, int, np.ndarray]:
    """(left pad, right pad, block start indices) of the padded series."""
    hop = block // 2
    pad_l = hop
    m = n + 2 * hop
    pad_r = hop + (-(m - block)) % hop
    starts = np.arange(0, n + pad_l + pad_r - block + 1, hop)
    return pad_l, pad_r, starts


def _apply(v: np.ndarray, gains: np.ndarray, starts: np.ndarray, block: int, w: np.ndarray) -> np.ndarray:
    idx = starts[:, None] + np.arange(block)
    out = np.fft.ifft(gains * np.fft.fft(v[idx] * w, axis=1), axis=1)
    y = np.zeros(len(v), complex)
    np.add.at(y, idx, out)
    return y


def denoise(z: np.ndarray, sigma: float) -> Denoised:
    """Spectral subtraction of white noise of ``sigma`` per sample (E|n|² = σ²) from the uniformly
    sampled complex ``z`` (see the module notes).  Returns z unchanged when σ = 0 or the series
    is shorter than two blocks of :data:`MIN_BLOCK`."""
    z = np.asarray(z, complex)
    n = len(z)
    block = block_length(n)
    if not sigma > 0 or block == 0:
        return Denoised(z, float(sigma), float(sigma))
    pad_l, pad_r, starts = _frames(n, block)
    zp = np.concatenate([2 * z[0] - z[pad_l:0:-1], z, 2 * z[-1] - z[-2 : -pad_r - 2 : -1]])
    w = hann(block)
    idx = starts[:, None] + np.arange(block)
    spec = np.fft.fft(zp[idx] * w, axis=1)
    n0 = sigma * sigma * float(np.sum(w * w))
    power = spec.real**2 + spec.imag**2
    gains = np.clip(1.0 - OVER_SUBTRACTION * n0 / np.maximum(power, 1e-300), 0.0, 1.0)
    y = np.zeros(len(zp), complex)
    np.add.at(y, idx, np.fft.ifft(gains * spec, axis=1))
    rng = np.random.default_rng(NOISE_SEED)
    noise = (rng.normal(size=len(zp)) + 1j * rng.normal(size=len(zp))) * (sigma / np.sqrt(2))
    left = _apply(noise, gains, starts, block, w)[pad_l : pad_l + n]
    return Denoised(y[pad_l : pad_l + n], float(sigma), float(np.sqrt(np.mean(np.abs(left) ** 2))))


def noise_rms(z: np.ndarray) -> float:
    """White noise per sample of uniformly sampled ``z``, from the median bin of its
    Blackman–Harris periodogram above :data:`NOISE_BAND` of the Nyquist frequency: white noise
    is flat up to Nyquist, a chaotic continuum (and an orbit's lines) falls off long before, so
    the twin's clean chaos does not read as noise there (the whole band's median did)."""
    from rotor_monitor.motion.spectrum import blackman_harris, power_spectrum

    freqs, power = power_spectrum(np.asarray(z, complex), 1.0)
    high = np.abs(freqs) >= 0.5 * NOISE_BAND
    band = power[high] if np.count_nonzero(high) >= 16 else power
    return float(np.sqrt(np.median(band) / np.log(2) / np.sum(blackman_harris(len(z)) ** 2)))

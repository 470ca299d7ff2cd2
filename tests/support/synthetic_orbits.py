"""Synthetic orbits with a known class, sampled like the twin (1 kHz, shaft at 410 rad/s).

Every generator returns ``(data, truth)``: ``data`` a dict of arrays for
:func:`rotor_monitor.motion.series.make_series` (t, x, y, optional vx, vy, phase), ``truth`` a
``(class, period)`` pair.  Units are metres with an orbit of ~0.2 mm, like the twin's.

* periodic-n: sums of harmonics k Ω/n, one term with k coprime to n so that the least
  period is exactly n revolutions, the 1X (k = n) term the largest;
* quasi-periodic: a 1X whirl plus lines at irrational multiples of Ω (2 or 3 incommensurate
  frequencies and some of their combination tones);
* chaotic: the Ikeda and Hénon maps driving the whirl from revolution to revolution, the
  forced Duffing oscillator (Ueda's chaotic regime) and, without a forcing phase, the Lorenz
  system.

Noise: Gaussian, independent per sample and coordinate, with a standard deviation of
``noise`` times the rms of that coordinate (and of the velocity, when velocities are given).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.interpolate import CubicSpline

FS = 1000.0          # Hz, the twin's sample rate
OMEGA = 410.0        # rad/s, the default rig's spin speed (15.3 samples per revolution)
SCALE = 1e-4         # m, amplitude unit


def _time(n_rev: float, omega: float = OMEGA):
    t = np.arange(int(n_rev * 2 * np.pi / omega * FS)) / FS
    return t


def _pack(t, z, v, phase, truth, noise, rng, velocity=True, forced=True):
    x, y = z.real * SCALE, z.imag * SCALE
    vx, vy = v.real * SCALE, v.imag * SCALE
    if noise:
        x = x + rng.normal(0, noise * x.std(), len(t))
        y = y + rng.normal(0, noise * y.std(), len(t))
        vx = vx + rng.normal(0, noise * vx.std(), len(t))
        vy = vy + rng.normal(0, noise * vy.std(), len(t))
    data = dict(t=t, x=x, y=y)
    if velocity:
        data.update(vx=vx, vy=vy)
    if forced:
        data["phase"] = phase
    return data, truth


def _lines(t, omega, terms):
    """z and dz/dt of Σ a e^{i(r Ω t + ψ)} for terms (r, a, ψ)."""
    z = np.zeros(len(t), complex)
    v = np.zeros(len(t), complex)
    for r, a, psi in terms:
        e = a * np.exp(1j * (r * omega * t + psi))
        z += e
        v += 1j * r * omega * e
    return z, v


def periodic(n: int, rng, noise=0.0, velocity=True, forced=True, n_rev=256, omega=OMEGA):
    """Period-n orbit: harmonics of Ω/n with the 1X (k = n) line the largest."""
    t = _time(n_rev, omega)
    phase0 = rng.uniform(0, 2 * np.pi)
    terms = [(1.0, 1.0, rng.uniform(0, 2 * np.pi)), (-1.0, rng.uniform(0.1, 0.4), rng.uniform(0, 2 * np.pi)),
             (2.0, rng.uniform(0.05, 0.2), rng.uniform(0, 2 * np.pi))]
    if n > 1:
        ks = [k for k in range(1, 2 * n) if math.gcd(k, n) == 1 and k != n]
        k1 = int(rng.choice(ks))
        terms.append((k1 / n * rng.choice([1, -1]), rng.uniform(0.25, 0.6), rng.uniform(0, 2 * np.pi)))
        k2 = int(rng.integers(1, 2 * n))
        if k2 % n:
            terms.append((k2 / n, rng.uniform(0.1, 0.3), rng.uniform(0, 2 * np.pi)))
    z, v = _lines(t + phase0 / omega, omega, terms)
    return _pack(t, z, v, omega * t + phase0, ("periodic", n), noise, rng, velocity, forced)


#: Irrational frequency ratios (to Ω) of the quasi-periodic orbits.
IRRATIONAL = [(math.sqrt(5) - 1) / 2, math.sqrt(2) - 1, math.pi / 7, math.e / 5, math.sqrt(3) / 4,
              1 / math.sqrt(7), math.log(2), (math.sqrt(13) - 3) / 2]


def quasi_periodic(ratios, rng, noise=0.0, velocity=True, forced=True, n_rev=256, omega=OMEGA):
    """1X whirl plus lines at r Ω for each irrational r (forward or backward) and a few
    combination tones: a 2-torus for one ratio, a 3-torus for two."""
    t = _time(n_rev, omega)
    phase0 = rng.uniform(0, 2 * np.pi)
    terms = [(1.0, 1.0, rng.uniform(0, 2 * np.pi)), (-1.0, rng.uniform(0.1, 0.3), rng.uniform(0, 2 * np.pi))]
    for r in ratios:
        sign = rng.choice([1, -1])
        terms.append((sign * r, rng.uniform(0.3, 0.7), rng.uniform(0, 2 * np.pi)))
        terms.append((1 - sign * r, rng.uniform(0.05, 0.2), rng.uniform(0, 2 * np.pi)))
    if len(ratios) > 1:
        terms.append((ratios[0] + ratios[1], rng.uniform(0.05, 0.15), rng.uniform(0, 2 * np.pi)))
    z, v = _lines(t + phase0 / omega, omega, terms)
    return _pack(t, z, v, omega * t + phase0, ("quasi-periodic", None), noise, rng, velocity, forced)


def _map_driven(points, rng, noise, velocity, forced, omega, n_rev, depth):
    """Whirl e^{iΩt} (1 + depth · c(t)) where c interpolates one map point per revolution."""
    t = _time(n_rev, omega)
    phase0 = 0.0
    tr = np.arange(len(points)) * 2 * np.pi / omega
    c = CubicSpline(tr, np.column_stack((points.real, points.imag)), axis=0)
    cv, cd = c(t), c(t, 1)
    cc, cdc = cv[:, 0] + 1j * cv[:, 1], cd[:, 0] + 1j * cd[:, 1]
    rot = np.exp(1j * omega * t)
    z = rot * (1 + depth * cc)
    v = 1j * omega * z + rot * depth * cdc
    return _pack(t, z, v, omega * t + phase0, ("chaotic", None), noise, rng, velocity, forced)


def ikeda(rng, noise=0.0, velocity=True, forced=True, n_rev=256, omega=OMEGA, u=0.9):
    """Ikeda map z ← 1 + u z exp(i(0.4 − 6/(1 + |z|²))) (chaotic at u = 0.9), one step per rev."""
    z = complex(rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5))
    pts = []
    for k in range(n_rev + 300):
        z = 1 + u * z * np.exp(1j * (0.4 - 6 / (1 + abs(z) ** 2)))
        if k >= 300:
            pts.append(z)
    pts = np.array(pts + [pts[-1]] * 3)
    return _map_driven(pts - pts.mean(), rng, noise, velocity, forced, omega, n_rev, 0.3)


def henon(rng, noise=0.0, velocity=True, forced=True, n_rev=256, omega=OMEGA):
    """Hénon map (a = 1.4, b = 0.3) driving amplitude (x) and phase (y) of the whirl."""
    x, y = rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05)  # inside the basin of the attractor
    pts = []
    for k in range(n_rev + 300):
        x, y = 1 - 1.4 * x * x + y, 0.3 * x
        if k >= 300:
            pts.append(complex(x, y))
    pts = np.array(pts + [pts[-1]] * 3)
    return _map_driven(pts, rng, noise, velocity, forced, omega, n_rev, 0.3)


def _rk4_samples(rhs, s0, h_sample, n_samples, n_skip, sub=4):
    """Fixed-step RK4 (``sub`` steps per sample) in plain floats; states at the samples after
    ``n_skip`` samples of transient."""
    h = h_sample / sub
    s = list(s0)
    out = np.empty((n_samples, len(s)))
    tau = 0.0
    for k in range(n_skip + n_samples):
        if k >= n_skip:
            out[k - n_skip] = s
        for _ in range(sub):
            k1 = rhs(tau, s)
            k2 = rhs(tau + h / 2, [a + h / 2 * b for a, b in zip(s, k1)])
            k3 = rhs(tau + h / 2, [a + h / 2 * b for a, b in zip(s, k2)])
            k4 = rhs(tau + h, [a + h * b for a, b in zip(s, k3)])
            s = [a + h / 6 * (b + 2 * c + 2 * d + e) for a, b, c, d, e in zip(s, k1, k2, k3, k4)]
            tau += h
    return out


def duffing(rng, noise=0.0, velocity=True, forced=True, n_rev=256, omega=OMEGA):
    """Ueda's chaotic Duffing oscillator x'' + 0.05 x' + x³ = 7.5 cos τ, τ = Ω t (the shaft
    phase is the forcing phase); the orbit is z = x + i x'.  Fixed-step RK4, 4 steps per
    sample (h = 0.10 in τ; the fastest local frequency, √(3 x²) <= 6, gives ω h <= 0.6)."""
    def rhs(tau, s):
        return [s[1], -0.05 * s[1] - s[0] ** 3 + 7.5 * math.cos(tau)]
    t = _time(n_rev, omega)
    h = omega / FS
    n_skip = int(30 * 2 * np.pi / h)  # onto the attractor
    out = _rk4_samples(rhs, [rng.uniform(-1, 1), rng.uniform(-1, 1)], h, len(t), n_skip)
    tau = omega * t + n_skip * h
    x, xd = out[:, 0], out[:, 1]
    acc = -0.05 * xd - x**3 + 7.5 * np.cos(tau)
    z = x + 1j * xd
    v = (xd + 1j * acc) * omega
    return _pack(t, z, v, tau, ("chaotic", None), noise, rng, velocity, forced)


def lorenz(rng, noise=0.0, velocity=True, n_rev=256, omega=OMEGA):
    """Lorenz system (σ = 10, ρ = 28, β = 8/3), time scaled so that its ~1.3 oscillations per
    time unit fall near the shaft frequency; z = x + i y.  No forcing phase.  Fixed-step RK4,
    4 steps per sample (h = 0.0126 time units)."""
    def rhs(_, s):
        x, y, w = s
        return [10 * (y - x), x * (28 - w) - y, x * y - 8 / 3 * w]
    t = _time(n_rev, omega)
    speed = omega / (2 * np.pi) / 1.3  # Lorenz time units per second
    h = speed / FS
    s0 = [rng.uniform(-5, 5), rng.uniform(-5, 5), rng.uniform(15, 30)]
    out = _rk4_samples(rhs, s0, h, len(t), int(30.0 / h))
    x, y, w = out.T
    dx, dy = 10 * (y - x), x * (28 - w) - y
    z = (x + 1j * y) / 20
    v = (dx + 1j * dy) / 20 * speed
    return _pack(t, z, v, None, ("chaotic", None), noise, rng, velocity, forced=False)

"""The waterfall (``rotor-twin waterfall``): lines named as orders of the spin, a continuous
spectrum told from lines, amplitudes against an exact Fourier coefficient of the twin's orbit, a
run-up's 1X against the steady state at full speed, and the outputs (CSV, NPZ, table, .rrd)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rotor_monitor.cli.main import main
from rotor_monitor.cli.simulate import trajectory
from rotor_monitor.sweeps.dense_orbit import dense_orbit
from rotor_monitor.sweeps.orbit_data import settle, whirl_spectrum
from rotor_monitor.sweeps.waterfall import (
    CONTINUOUS,
    NON_SYNCHRONOUS,
    Waterfall,
    component_table,
    components,
    order_amplitude,
    order_of,
)
from rotor_sim.model.presets import preset
from support import rrd_tools

FS = 50.0  # Hz, spin frequency of the synthetic spectra


def synthetic(n_rev: int = 120, spr: int = 40, noise: float = 0.0, seed: int = 1):
    """1X (1.0), 1/2X (0.05), -1X (0.02), 2X (0.01) and a free whirl at 0.83·√2 X (0.03), in m."""
    t = np.arange(n_rev * spr) / (spr * FS)
    w = 2 * math.pi * FS
    z = (np.exp(1j * w * t) + 0.05 * np.exp(0.5j * w * t) + 0.02 * np.exp(-1j * w * t) + 0.01 * np.exp(2j * w * t)
         + 0.03 * np.exp(1j * 0.83 * math.sqrt(2) * w * t))
    rng = np.random.default_rng(seed)
    z = z + noise * (rng.standard_normal(t.size) + 1j * rng.standard_normal(t.size))
    f, a = whirl_spectrum(z.real, z.imag, spr)
    return f * FS, a


def test_orders_are_named_as_fractions_of_the_spin_within_the_tolerance():
    assert order_of(0.5, 1e-3) == (1, 2)
    assert order_of(-1.0, 1e-3) == (-1, 1)
    assert order_of(2 / 3 + 5e-4, 1e-3) == (2, 3)
    assert order_of(0.83 * math.sqrt(2), 1e-3) is None  # 1.1738: no p/q, q <= 6, within 1e-3 (7/6 is 7e-3 off)


def test_the_lines_of_a_whirl_are_its_orders_and_one_non_synchronous_line():
    f, a = synthetic()
    c = components(f, a, FS)
    assert set(c.names) == {"1/2X", "1X", "2X", "-1X", NON_SYNCHRONOUS}
    assert not c.continuous
    ns = [ln for ln in c.lines if ln.name == NON_SYNCHRONOUS]
    assert len(ns) == 1 and ns[0].ratio == pytest.approx(0.83 * math.sqrt(2), abs=1 / 120)
    # whole revolutions put every order on a bin: the Hann amplitude is the whirl's amplitude
    assert order_amplitude(f, a, FS, 1, 2) == pytest.approx(0.05, rel=1e-3)
    assert order_amplitude(f, a, FS, -1, 1) == pytest.approx(0.02, rel=1e-3)


def test_a_broadband_floor_is_continuous_and_lines_alone_are_not():
    f, a = synthetic(noise=1e-2)  # white noise: a bin reads σ√2·√(1.5/N) ≈ 2.5e-4 of the 1X line
    assert components(f, a, FS).continuous
    assert CONTINUOUS in components(f, a, FS).names
    f, a = synthetic(noise=1e-7)  # far below the line floor: lines only
    assert not components(f, a, FS).continuous


def test_the_component_table_merges_neighbours_with_the_same_components():
    f, a = synthetic()
    f2, a2 = synthetic(noise=1e-2)
    rows = np.array([a, a, a2, a])
    wf = Waterfall("sigma", "", np.array([0.0, 0.1, 0.2, 0.3]), np.full(4, FS), f / FS, "X", rows,
                   ["quasi-periodic"] * 2 + ["chaotic", "quasi-periodic"], air_gap_m=1.0)
    table = component_table(wf)
    assert [(r.start, r.end, r.n) for r in table] == [(0.0, 0.1, 2), (0.2, 0.2, 1), (0.3, 0.3, 1)]
    assert CONTINUOUS in table[1].names and table[1].classes == ("chaotic",)


def test_the_steady_state_1x_amplitude_is_the_orbit_s_fourier_coefficient():
    """A periodic-1 orbit of the twin sampled over whole revolutions: the waterfall's 1X and 2X
    amplitudes equal |(1/N) Σ z e^{-ikφ}| of the same samples (the Hann neighbours of an order
    bin are empty for a periodic orbit)."""
    p = preset("pd_tuned")
    s0 = settle(p, None, 300)
    _, st = dense_orbit(p, s0, 120, 400, 40)
    z = st[:, 0] + 1j * st[:, 1]
    f, a = whirl_spectrum(st[:, 0], st[:, 1], 40)
    fs = p.rotor.spin_speed_rad_s / (2 * math.pi)
    phi = 2 * math.pi * np.arange(1, z.size + 1) / 40
    for k in (1, 2):
        exact = abs(np.mean((z - z.mean()) * np.exp(-1j * k * phi)))
        assert order_amplitude(f * fs, a, fs, k, 1) == pytest.approx(exact, rel=1e-6)
    assert "1X" in components(f * fs, a, fs).names


def test_a_run_up_ends_on_the_steady_1x_response(tmp_path, capsys):
    """The simulator's speed ramp through the sampled loop: the last windows' 1X amplitude is the
    steady-state 1X amplitude at full speed (3 % for the window's Hann estimate on an
    unsettled residue), and the table finds 1X over the whole top range."""
    p = preset("pd")
    n = int(3.0 * p.controller.rate_hz)
    tr = trajectory(p, n, "sampled", run_up_s=1.5)
    np.savez(tmp_path / "runup.npz", **tr.to_dict())
    assert main(["waterfall", "--bag", str(tmp_path / "runup.npz"), "--out", str(tmp_path / "wf"),
                 "--window", "0.4", "--hop", "0.1", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "| spin_speed_rad_s [rad/s] |" in out
    d = np.load(tmp_path / "wf" / "waterfall-runup.npz")
    orders = list(d["orders"])
    top = d["axis"] >= 0.999 * p.rotor.spin_speed_rad_s
    assert top.sum() >= 3
    steady = trajectory(p, n, "sampled")  # at speed from the start: the last second is settled
    tail = slice(-400, None)
    zs = steady.state[tail, 0] + 1j * steady.state[tail, 1]
    exact = abs(np.mean((zs - zs.mean()) * np.exp(-1j * steady.phase[tail])))
    amp_1x = d["order_amplitude_m"][top, orders.index("1X")]
    assert amp_1x[-1] == pytest.approx(exact, rel=0.03)
    text = (tmp_path / "wf" / "waterfall-runup-components.md").read_text()
    assert "1X" in text.splitlines()[-1]
    assert rrd_tools.verify(tmp_path / "wf" / "waterfall-runup.rrd").returncode == 0
    assert {"/waterfall/spectrum", "/waterfall/orders/1X", "/waterfall/spin_speed"} <= rrd_tools.stats_entities(
        tmp_path / "wf" / "waterfall-runup.rrd")


def test_a_sweep_waterfall_labels_each_row_and_writes_its_files(tmp_path, capsys):
    assert main(["waterfall", "--preset", "off_quasi", "--param", "sigma", "--range", "-0.15", "0.0", "--points", "2",
                 "--transient", "100", "--record", "60", "--revs", "60", "--out", str(tmp_path), "--no-progress"]) == 0
    stem = tmp_path / "waterfall-off_quasi-sigma"
    lines = stem.with_suffix(".csv").read_text().splitlines()
    assert lines[0].startswith("sigma,f_spin_hz,class,1/6X_c0")
    first, second = (ln.split(",") for ln in lines[1:])
    assert first[2] == "periodic-1" and first[-1] == "1X 2X"  # no rub: the unbalance and the asymmetry's 2X
    assert second[2] == "quasi-periodic" and NON_SYNCHRONOUS in second[-1].split()
    assert stem.with_suffix(".png").stat().st_size > 10_000
    assert not stem.with_suffix(".rrd").exists()  # a sweep has no run time line


@pytest.mark.parametrize("argv, msg", [
    (["--param", "sigma", "--range", "0", "1"], "--param: needs --range A B and --points N"),
    (["--param", "nope", "--range", "0", "1", "--points", "3"], "--param: unknown 'nope'"),
    (["--bag", "/nonexistent/bag"], "--bag: /nonexistent/bag: no such file"),
    (["--bag", "x.npz", "--window", "0"], "--window: expected a positive number"),
])
def test_bad_input_is_one_line_naming_the_flag(argv, msg, capsys):
    assert main(["waterfall", *argv, "--out", "/tmp/never-written-waterfall"]) == 2
    err = capsys.readouterr().err.strip()
    assert msg in err and len(err.splitlines()) == 1

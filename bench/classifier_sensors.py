"""The motion classifier on what sensors give (issue 17, item 3; docs/CLASSIFIER.md §6, "Real sensors").

    NUMBA_NUM_THREADS=1 nice -n 10 .venv/bin/python bench/classifier_sensors.py [--out DIR] [--quick]

1. **Ground truth** (cached in DIR, ``truth-<key>.npz``; the key hashes the point list and the
   settings): the rub rig's presets ``off_quasi`` and ``pd_weak_quasi`` at the spin speeds of
   :data:`SPEEDS` (every regime of docs/PHENOMENA.md §2: no-rub periodic-1, the period-n
   windows, the chaotic bands, the tori), each run from rest for ``--transient`` revolutions,
   then labelled by :func:`rotor_monitor.sweeps.reference_labels.reference_labels` (strict
   settled Poincaré period < 1e-6 and Benettin exponent on ``--reference-record`` revolutions,
   not run on).  Points the reference calls transient are left out (counted).  The records
   classified start from each point's state at the end of the labelled record.
2. **Sensor records**: ``twin_series`` (continuous law, 20 samples per revolution, shaft phase)
   from that state for the longest length of ``--lengths``; the shorter records are its first
   revolutions.  The probes' readings under each :class:`SensorModel` of :data:`MODELS`
   (:mod:`rotor_monitor.motion.sensor_model`: runout, white noise of each coordinate's std, 12-bit
   ADC over ±c0), positions only (no velocities), ``--seeds`` noise draws per point.
3. **Agreement**: a record counts as right when ``classify_series`` (default window, so a
   record up to 128 revolutions is one window) gives the reference label's class and period.
   Per model and length: the share of right records over all points, per reference class, and
   the agreement on the points whose reference is periodic-1, periodic-n, quasi-periodic or
   chaotic, each class weighted by its points.  ``--json`` writes every record's class.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
from rotor_controller.offline.closed_loop import batch_poincare
from rotor_monitor.motion import poincare
from rotor_monitor.motion.classifier import classify_series
from rotor_monitor.motion.sensor_model import SensorModel, saturated_share, sense
from rotor_monitor.motion.series import make_series
from rotor_monitor.motion.window_vote import class_name
from rotor_monitor.sweeps.bifurcation import point_at
from rotor_monitor.sweeps.reference_labels import reference_labels
from rotor_monitor.sweeps.window_classes import twin_series
from rotor_sim.model.presets import preset

#: Ω̄ of the points, by preset: the 33 of tests/unit/test_classifier_agreement.py and a denser
#: scan of the rub windows of both presets (docs/PHENOMENA.md §2)
SPEEDS = {
    "off_quasi": tuple(
        sorted(
            {
                0.6,
                0.8,
                0.9,
                0.936,
                0.9372,
                0.9375,
                0.9378,
                0.947,
                0.948,
                0.949,
                0.9505,
                0.951,
                0.96,
                0.98,
                1.0,
                1.05,
                1.1,
                1.2,
                1.4,
                1.6,
                2.0,
                *np.round(np.linspace(0.93, 0.96, 16), 4),
            }
        )
    ),
    "pd_weak_quasi": tuple(
        sorted(
            {
                0.8,
                0.95,
                0.963,
                0.965,
                0.97,
                0.973,
                0.98,
                0.988,
                0.99,
                0.992,
                1.02,
                1.05,
                1.1,
                1.2,
                1.4,
                2.0,
                *np.round(np.linspace(0.955, 0.995, 17), 4),
            }
        )
    ),
}
#: the sensor models of the table (runout a few % of c0, 12-bit ADC over ±c0)
RUNOUT = dict(runout_1x=0.03, runout_2x=0.015)
MODELS = {
    "clean": SensorModel(),
    "noise 1 %": SensorModel(noise=0.01),
    "noise 2 %": SensorModel(noise=0.02),
    "noise 5 %": SensorModel(noise=0.05),
    "12-bit ADC": SensorModel(bits=12),
    "runout 3+1.5 % c0": SensorModel(**RUNOUT),
    "5 % + ADC + runout": SensorModel(noise=0.05, bits=12, **RUNOUT),
}
GROUPS = ("periodic-1", "periodic-n", "quasi-periodic", "chaotic")


def group(name: str) -> str:
    return "periodic-1" if name == "periodic-1" else "periodic-n" if name.startswith("periodic") else name


def truth(out: Path, n_transient: int, n_record: int, log=print) -> list[dict]:
    """The labelled points (cached): preset, Ω̄, label, start state (SI) of the records."""
    pts_spec = [(name, float(om)) for name, oms in SPEEDS.items() for om in oms]
    key = hashlib.sha1(json.dumps([pts_spec, n_transient, n_record, "final-state"]).encode()).hexdigest()[:10]
    path = out / f"truth-{key}.npz"
    if not path.exists():
        t0 = time.perf_counter()
        pts = [point_at(preset(name), "Omega", om) for name, om in pts_spec]
        phase = np.array([q.numerics.poincare_phase_rad for q in pts])
        _, s0 = batch_poincare(pts, n_transient, 400, np.zeros((len(pts), 4)), phase)
        labels, _, final = reference_labels(pts, s0, n_transient=0, n_record=n_record, n_dense=0, max_record=n_record)
        np.savez_compressed(
            path,
            preset=np.array([n for n, _ in pts_spec]),
            omega=np.array([o for _, o in pts_spec]),
            name=np.array([lab.name for lab in labels]),
            lyapunov=np.array([lab.lyapunov for lab in labels]),
            state=final,
        )
        log(f"reference labels of {len(pts)} points in {time.perf_counter() - t0:.0f} s -> {path}")
    d = np.load(path, allow_pickle=False)
    return [
        dict(
            preset=str(d["preset"][i]),
            omega=float(d["omega"][i]),
            reference=str(d["name"][i]),
            lyapunov=float(d["lyapunov"][i]),
            state=d["state"][i],
        )
        for i in range(len(d["name"]))
    ]


def classify_records(pt: dict, lengths, models: dict, seeds: int) -> dict:
    """{model: {length: [class name per seed]}} of one point's sensor records."""
    p = point_at(preset(pt["preset"]), "Omega", pt["omega"])
    full = twin_series(p, pt["state"], max(lengths))
    phase0 = p.numerics.poincare_phase_rad % (2 * math.pi)
    c0 = p.amb.air_gap_m
    pt["structure"] = structure(full, phase0, pt["reference"])
    out, sat = {}, 0.0
    for m_i, (mname, model) in enumerate(models.items()):
        out[mname] = {}
        for n_rev in lengths:
            k = int(round(n_rev * len(full.t) / max(lengths)))
            s = full.slice(0, k)
            names = []
            for seed in range(seeds if (model.noise or model.runout_phase is None) else 1):
                rng = np.random.default_rng([len(pt["preset"]), int(1e4 * pt["omega"]), m_i, n_rev, seed])
                x, y = sense(s.x, s.y, s.phase, c0, model, rng)
                sat = max(sat, saturated_share(x, y, c0, model))
                v = classify_series(make_series(s.t, x, y, phase=s.phase, air_gap_m=c0), phase0=phase0)
                names.append(class_name(v.cls, v.period))
            out[mname][n_rev] = names
    return out, sat


def structure(series, phase0: float, reference: str) -> float:
    """How far the noise-free section is from every other class a noise could make of it, in
    orbit rms radii: for periodic-n the smallest return distance at a lag that is not a
    multiple of n (inf for periodic-1, which noise cannot hide), else the smallest over the
    lags 1..12 (how close a torus or a chaotic set comes to a period)."""
    P = poincare.section(series, phase0).z
    scale = float(np.sqrt(np.mean(np.abs(series.z - series.z.mean()) ** 2)))
    n = int(reference.split("-")[1]) if reference.startswith("periodic") else 0
    lags = [m for m in range(1, 13) if not (n and m % n == 0)]
    if n == 1 or not lags:
        return math.inf
    return min(poincare.return_distance(P, m) for m in lags) / scale


def resolvable(row: dict, model: SensorModel) -> bool:
    """The restricted set: the structure is at least the noise per coordinate (§6, "Real sensors")."""
    return row["structure"] >= model.noise


def table(rows, models, lengths, print_=print) -> dict:
    mix = Counter(group(r["reference"]) for r in rows)
    print_(f"{len(rows)} points: " + ", ".join(f"{g} {mix[g]}" for g in GROUPS))
    res = {}
    head = " | ".join(f"{n} rev" for n in lengths)
    print_(f"| sensor | {head} | per class at {lengths[0]} rev ({', '.join(GROUPS)}) | resolvable: {head} (points) |")
    for mname in models:
        cells, per_cls, sub = [], "", []
        for n_rev in lengths:
            share = [np.mean([c == r["reference"] for c in r["classes"][mname][n_rev]]) for r in rows]
            res[(mname, n_rev)] = float(np.mean(share))
            per = {
                g: float(np.mean([s for s, r in zip(share, rows) if group(r["reference"]) == g] or [np.nan]))
                for g in GROUPS
            }
            cells.append(f"{100 * res[(mname, n_rev)]:.1f} %")
            keep = [s for s, r in zip(share, rows) if resolvable(r, models[mname])]
            res[(mname, n_rev, "resolvable")] = float(np.mean(keep))
            sub.append(f"{100 * np.mean(keep):.1f} %")
            if n_rev == lengths[0]:
                per_cls = " / ".join(f"{100 * per[g]:.0f}" for g in GROUPS)
        print_(f"| {mname} | " + " | ".join(cells) + f" | {per_cls} | " + " | ".join(sub) + f" ({len(keep)}) |")
    return res


def confusions(rows, mname, n_rev, print_=print) -> None:
    wrong = Counter()
    for r in rows:
        for c in r["classes"][mname][n_rev]:
            if c != r["reference"]:
                wrong[(r["reference"], c)] += 1 / len(r["classes"][mname][n_rev])
    print_(f"disagreements, {mname}, {n_rev} rev (reference -> classifier, points' worth):")
    for (a, b), c in wrong.most_common(12):
        print_(f"  {a:>16} -> {b:<16} {c:5.2f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__.split("\n\n")[0],
        epilog=__doc__.split("\n\n", 2)[2],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument(
        "--out",
        type=Path,
        default=Path("/tmp/classifier_sensors"),
        help="cache directory of the ground truth (default %(default)s)",
    )
    ap.add_argument(
        "--lengths",
        type=int,
        nargs="+",
        default=[60, 128],
        metavar="REV",
        help="record lengths, revolutions (default %(default)s)",
    )
    ap.add_argument("--seeds", type=int, default=3, help="noise draws per point and model (default %(default)s)")
    ap.add_argument(
        "--models",
        nargs="+",
        choices=list(MODELS),
        default=list(MODELS),
        metavar="MODEL",
        help=f"sensor models (default all: {', '.join(MODELS)})",
    )
    ap.add_argument("--quick", action="store_true", help="every 3rd point, one seed")
    ap.add_argument("--transient", type=int, default=500, metavar="REV", help="default %(default)s")
    ap.add_argument("--reference-record", type=int, default=1000, metavar="REV", help="default %(default)s")
    ap.add_argument("--json", type=Path, help="write every record's class to this file")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    pts = truth(args.out, args.transient, args.reference_record)
    judged = [p for p in pts if p["reference"] not in ("transient", "unbounded")]
    print(
        f"ground truth: {len(pts)} points, {len(pts) - len(judged)} transient or unbounded (left out); "
        + ", ".join(f"{k} {v}" for k, v in Counter(p["reference"] for p in judged).most_common())
    )
    if args.quick:
        judged, args.seeds = judged[::3], 1
    models = {k: MODELS[k] for k in args.models}
    sat = 0.0
    for i, p in enumerate(judged):
        p["classes"], s = classify_records(p, args.lengths, models, args.seeds)
        sat = max(sat, s)
        print(f"\r{i + 1}/{len(judged)} points classified", end="", file=sys.stderr, flush=True)
    print(file=sys.stderr)
    print(
        f"classifier_sensors: {len(judged)} points x {len(models)} models x {args.lengths} rev, "
        f"{args.seeds} seed(s), {time.perf_counter() - t0:.0f} s; ADC saturated on at most "
        f"{100 * sat:.2f} % of a record's readings"
    )
    table(judged, models, args.lengths)
    for mname in models:
        if mname != "clean":
            confusions(judged, mname, args.lengths[0])
    if args.json:
        args.json.write_text(json.dumps([{k: v for k, v in p.items() if k != "state"} for p in judged]))
    return 0


if __name__ == "__main__":
    sys.exit(main())

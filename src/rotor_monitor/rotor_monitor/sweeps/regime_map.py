"""2-D regime maps: the motion class, period, largest Lyapunov exponent λ and peak r/c0 over a
grid of two dimensionless groups (MODEL.md §2), each point labelled from rest.

A map point is a :func:`~rotor_monitor.sweeps.absorber_labels.reference_labels` label (4 states, or 8
with an absorber) of the point where the x group and the y group take their grid values on a preset's rig
(other groups the preset's, or ``fixed``).  Every point starts at rest at the bearing centre (no continuation),
so the points are independent and the map is embarrassingly parallel: they are computed in
*batches* of neighbouring points, one task each, by an executor of :mod:`.map_cluster` (a local
process pool, or a Dask distributed cluster).

* **Batching.**  A task should be about :data:`TASK_SECONDS` of work so that scheduling costs
  little beside it.  The first round of tasks is one point each (one per worker slot: they also
  compile the kernels, timed apart); from then on each task is cut, when it is queued, as
  ``ceil(TASK_SECONDS / cost)`` consecutive points, the cost being the compute seconds per point
  of the last tasks finished (:data:`COST_WINDOW` per slot: it follows the load and the gain of
  larger batches).
* **Bit for bit.**  A point's result does not depend on the batch it lands in: the batch kernel
  integrates its members independently (one member per thread of a ``prange``), a transient
  point is run on by itself, and numba's thread count does not change a member's arithmetic
  (``tests/unit/test_regime_map.py`` checks a batch against its points one by one).  So the local
  and the cluster runs, whatever their batches, give identical arrays.
* **Checkpoint.**  Every finished batch is appended to ``<stem>.checkpoint.jsonl`` in the output
  directory (one JSON line; floats written exactly, as ``repr``), under a header holding the
  SHA-256 of the settings (:meth:`MapSpec.key`).  A rerun with the same settings reads it and
  computes only the points it lacks; other settings start it afresh.  An interrupted write
  (a cut-off last line) loses that batch only.

Arrays are (ny, nx): row iy is ``y_values[iy]``, column ix ``x_values[ix]``; the flat point
index is k = iy · nx + ix.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rotor_sim.model.params import ParameterError, TwinParams

from rotor_monitor.motion.window_vote import class_name
from rotor_monitor.sweeps.absorber_labels import reference_labels  # 4 states, or 8 with an absorber
from rotor_monitor.sweeps.bifurcation import apply_values, group_name

#: compute seconds a task aims at (the batch size is chosen from the measured per-point cost): above
#: 1 s, so that a task is at least a second of work in spite of the spread of the points' costs
TASK_SECONDS = 1.5
#: tasks queued per slot beyond the running ones (each cut from the cost measured when it is queued)
LOOKAHEAD = 2
#: the cost per point is measured over the last COST_WINDOW tasks per slot
COST_WINDOW = 2
#: the per-point values a task returns and the checkpoint stores
FLOAT_FIELDS = ("lyapunov", "lyapunov_per_s", "rho_section_max", "rho_max", "contact_fraction", "period_error")
INT_FIELDS = ("period", "best_period", "n_total")
CHECKPOINT_VERSION = 1


@dataclass(frozen=True)
class MapSpec:
    """Everything that decides a map's numbers (and so its checkpoint key)."""

    base: TwinParams
    x: str
    x_values: tuple[float, ...]
    y: str
    y_values: tuple[float, ...]
    fixed: dict = field(default_factory=dict)
    n_transient: int = 500
    n_record: int = 1000
    n_dense: int = 50
    steps_per_rev: int = 400
    max_record: int | None = None
    preset: str = ""

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.y_values), len(self.x_values)

    @property
    def n_points(self) -> int:
        return len(self.y_values) * len(self.x_values)

    def point(self, k: int) -> TwinParams:
        """The parameter point of flat index k (x and y set on top of ``fixed``)."""
        iy, ix = divmod(int(k), len(self.x_values))
        values = dict(self.fixed)
        for g, v in ((self.x, self.x_values[ix]), (self.y, self.y_values[iy])):
            values[g] = float(v)
            values.pop({"Omega": "sigma", "sigma": "Omega"}.get(g, ""), None)
        return apply_values(self.base, values)  # groups on the rig, then SI section.field values

    def settings(self) -> dict:
        """The settings as plain JSON data (floats exact)."""
        plain = ("x", "y", "n_transient", "n_record", "n_dense", "steps_per_rev", "max_record")
        return {
            **{f: getattr(self, f) for f in plain},
            "version": CHECKPOINT_VERSION,
            "base": self.base.to_dict(),
            "x_values": [float(v) for v in self.x_values],
            "y_values": [float(v) for v in self.y_values],
            "fixed": {k: float(v) for k, v in self.fixed.items()},
        }

    def key(self) -> str:
        """SHA-256 of :meth:`settings` (the checkpoint's key)."""
        return hashlib.sha256(json.dumps(self.settings(), sort_keys=True).encode()).hexdigest()


def axis_values(flag: str, name: str, a: float, b: float, n: int) -> tuple[str, tuple[float, ...]]:
    """(group, N values from A to B ascending) of an axis flag ``--x NAME A B N``."""
    try:
        g = group_name(name)
    except ParameterError as exc:  # it speaks of --param: say the axis flag
        raise ParameterError(str(exc).replace("--param:", f"{flag}:", 1)) from None
    if int(n) != n or n < 1:
        raise ParameterError(f"{flag} {name}: N: expected a whole number >= 1, got {n}")
    if not (math.isfinite(a) and math.isfinite(b)):
        raise ParameterError(f"{flag} {name}: expected two finite numbers A B, got {a} {b}")
    return g, tuple(float(v) for v in np.linspace(min(a, b), max(a, b), int(n)))


def make_spec(base: TwinParams, x: tuple[str, tuple], y: tuple[str, tuple], fixed: dict | None = None, **kw) -> MapSpec:
    """A validated spec: distinct axes, and every grid point a valid parameter set (checked now,
    before any integration)."""
    (gx, xv), (gy, yv) = x, y
    speed = {"sigma", "Omega"}
    if gx == gy or {gx, gy} == speed:
        raise ParameterError(f"--y {gy}: sets the same group as --x {gx}; choose two different groups")
    drop = {gx, gy} | (speed if {gx, gy} & speed else set())  # an axis overrides a --set of its group
    fixed = {k: float(v) for k, v in (fixed or {}).items() if k not in drop}
    spec = MapSpec(base=base, x=gx, x_values=tuple(xv), y=gy, y_values=tuple(yv), fixed=fixed, **kw)
    for k in range(spec.n_points):
        spec.point(k)  # raises ParameterError on a bad point
    return spec


# -- the task -------------------------------------------------------------------------------------
_WARM = False


def warm_up(spec: MapSpec) -> float:
    """Compile the kernels in this process (once): seconds it took, 0 when already done."""
    global _WARM
    if _WARM:
        return 0.0
    t0 = time.perf_counter()
    reference_labels([spec.point(0)], n_transient=1, n_record=20, n_dense=1, steps_per_rev=16)
    _WARM = True
    return time.perf_counter() - t0


def compute_batch(spec: MapSpec, indices: list[int], threads: str | int = "auto") -> dict:
    """Label the points ``indices`` of the map (one task): their records and the seconds spent.

    Returns ``{"points": {k: record}, "seconds": compute s, "warm_seconds": compile s, "worker": ...}``;
    a record holds the label's kind and :data:`FLOAT_FIELDS` / :data:`INT_FIELDS` as plain numbers.
    """
    warm = warm_up(spec)
    t0 = time.perf_counter()
    pts = [spec.point(k) for k in indices]
    labels, _, _ = reference_labels(
        pts,
        n_transient=spec.n_transient,
        n_record=spec.n_record,
        n_dense=spec.n_dense,
        steps_per_rev=spec.steps_per_rev,
        max_record=spec.max_record,
        threads=threads,
    )
    points = {}
    for k, lab in zip(indices, labels):
        rec = {"kind": lab.kind}
        rec.update({f: float(getattr(lab, f)) for f in FLOAT_FIELDS})
        rec.update({f: int(getattr(lab, f)) for f in INT_FIELDS})
        points[int(k)] = rec
    return {
        "points": points,
        "seconds": time.perf_counter() - t0,
        "warm_seconds": warm,
        "worker": f"{os.uname().nodename}:{os.getpid()}",
    }


def batch_size(seconds_per_point: float, target: float = TASK_SECONDS) -> int:
    """Points per task so that a task is about ``target`` s of work."""
    if not (seconds_per_point > 0 and math.isfinite(seconds_per_point)):
        return 1
    return max(1, math.ceil(target / seconds_per_point))


# -- the checkpoint -------------------------------------------------------------------------------
class Checkpoint:
    """The finished points of one map in a JSON-lines file (see the module docstring)."""

    def __init__(self, path: str | Path, spec: MapSpec):
        self.path = Path(path)
        self.key = spec.key()
        self.settings = spec.settings()

    def load(self) -> dict[int, dict]:
        """The finished points with this key (none if the file is absent or of other settings);
        the file is rewritten cleanly (a cut-off line dropped) so that appends stay whole lines."""
        done: dict[int, dict] = {}
        if self.path.is_file():
            lines = self.path.read_text().splitlines()
            try:
                head = json.loads(lines[0]) if lines else {}
            except json.JSONDecodeError:
                head = {}
            if head.get("key") == self.key:
                for line in lines[1:]:
                    try:
                        done.update({int(k): v for k, v in json.loads(line)["points"].items()})
                    except (json.JSONDecodeError, KeyError, TypeError, AttributeError):
                        continue  # a cut-off write: that batch is computed again
        self._rewrite(done)
        return done

    def _rewrite(self, done: dict[int, dict]) -> None:
        tmp = self.path.with_suffix(".tmp")
        with open(tmp, "w") as fh:
            fh.write(json.dumps({"key": self.key, "settings": self.settings}) + "\n")
            if done:
                fh.write(json.dumps({"points": {str(k): v for k, v in sorted(done.items())}}) + "\n")
        os.replace(tmp, self.path)

    def append(self, points: dict[int, dict]) -> None:
        """Add one finished batch (one line, flushed to disk)."""
        with open(self.path, "a") as fh:
            fh.write(json.dumps({"points": {str(k): v for k, v in points.items()}}) + "\n")
            fh.flush()
            os.fsync(fh.fileno())


# -- the map --------------------------------------------------------------------------------------
@dataclass
class MapResult:
    """A finished map: the spec and per point (ny, nx) arrays of the labels."""

    spec: MapSpec
    arrays: dict[str, np.ndarray]

    @classmethod
    def from_points(cls, spec: MapSpec, done: dict[int, dict]) -> MapResult:
        ny, nx = spec.shape
        recs = [done[k] for k in range(spec.n_points)]
        a: dict[str, np.ndarray] = {"kind": np.array([r["kind"] for r in recs]).reshape(ny, nx)}
        a["label"] = np.array([class_name(r["kind"], r["period"]) for r in recs]).reshape(ny, nx)
        for f in FLOAT_FIELDS:
            a[f] = np.array([r[f] for r in recs], dtype=np.float64).reshape(ny, nx)
        for f in INT_FIELDS:
            a[f] = np.array([r[f] for r in recs], dtype=np.int64).reshape(ny, nx)
        with np.errstate(invalid="ignore"):
            a["rho_peak"] = np.fmax(a["rho_section_max"], a["rho_max"])  # NaN only when both are
        a["rub"] = a["rho_max"] > 1.0 + 1e-6
        return cls(spec, a)

    def to_npz(self, path) -> None:
        s = self.spec
        np.savez_compressed(
            path,
            x_name=s.x,
            x_values=np.array(s.x_values),
            y_name=s.y,
            y_values=np.array(s.y_values),
            preset=s.preset,
            mode=s.base.controller.mode,
            fixed_names=np.array(list(s.fixed), dtype=str),
            fixed_values=np.array(list(s.fixed.values()), dtype=np.float64),
            n_transient=s.n_transient,
            n_record=s.n_record,
            n_dense=s.n_dense,
            steps_per_rev=s.steps_per_rev,
            settings_key=s.key(),
            **self.arrays,
        )

    def to_csv(self, path) -> None:
        """One row per point."""
        s, a = self.spec, self.arrays
        with open(path, "w") as fh:
            fh.write(
                f"ix,iy,{s.x},{s.y},label,period,lyapunov_per_tau,lyapunov_per_s,rho_peak,rho_section_max,"
                "rho_max_dense,contact_fraction,rub,revolutions_recorded\n"
            )
            for iy, yv in enumerate(s.y_values):
                for ix, xv in enumerate(s.x_values):
                    fh.write(
                        f"{ix},{iy},{xv:.10g},{yv:.10g},{a['label'][iy, ix]},{a['period'][iy, ix]},"
                        f"{a['lyapunov'][iy, ix]:.6g},{a['lyapunov_per_s'][iy, ix]:.6g},"
                        f"{a['rho_peak'][iy, ix]:.6g},{a['rho_section_max'][iy, ix]:.6g},"
                        f"{a['rho_max'][iy, ix]:.6g},{a['contact_fraction'][iy, ix]:.6g},"
                        f"{int(a['rub'][iy, ix])},{a['n_total'][iy, ix]}\n"
                    )

    def counts(self) -> dict[str, int]:
        names, n = np.unique(self.arrays["label"], return_counts=True)
        return {str(k): int(v) for k, v in zip(names, n)}


@dataclass
class MapStats:
    """How a map was computed (timing is not part of the result)."""

    points: int = 0  # in the map
    resumed: int = 0  # read from the checkpoint
    computed: int = 0  # computed now
    slots: int = 0  # tasks that can run at once
    batch_sizes: list = field(default_factory=list)  # points of each task, in submission order
    task_seconds: list = field(default_factory=list)  # compute s of each task, in submission order
    first_round: int = 0  # tasks of the timed first round (one point each)
    wall_seconds: float = 0.0  # from the first task submitted to the last result
    compute_seconds: float = 0.0  # summed over tasks: time spent labelling points
    warm_seconds: float = 0.0  # summed over tasks: kernel compilation

    @property
    def tasks(self) -> int:
        """Tasks finished."""
        return sum(1 for t in self.task_seconds if not math.isnan(t))

    @property
    def batch_text(self) -> str:
        """The points per task, ``"1–4"`` (or ``"4"``)."""
        lo, hi = min(self.batch_sizes, default=0), max(self.batch_sizes, default=0)
        return f"{lo}" if lo == hi else f"{lo}–{hi}"

    @property
    def points_per_second(self) -> float:
        return self.computed / self.wall_seconds if self.wall_seconds > 0 else math.nan

    @property
    def overhead_share(self) -> float:
        """Share of the slots' wall time not spent labelling points (compilation, scheduling,
        transfer, idle slots)."""
        cap = self.wall_seconds * self.slots
        return 1.0 - self.compute_seconds / cap if cap > 0 else math.nan


def compute_map(
    spec: MapSpec, executor, checkpoint: Checkpoint | None = None, batch: int | None = None, progress=None
) -> tuple[MapResult, MapStats]:
    """Compute the map's missing points on ``executor`` (:mod:`.map_cluster`), resuming from and
    appending to ``checkpoint``; ``batch`` fixes the points per task (default: from the measured
    cost, see the module docstring); ``progress(n)`` is called with the points finished (resumed
    ones first).  At most :data:`LOOKAHEAD` tasks per slot are queued at a time, each cut when it
    is submitted from the cost measured so far."""
    done = checkpoint.load() if checkpoint is not None else {}
    done = {k: v for k, v in done.items() if 0 <= k < spec.n_points}
    st = MapStats(points=spec.n_points, resumed=len(done), slots=executor.slots)
    if progress is not None and done:
        progress(len(done))
    queue = [k for k in range(spec.n_points) if k not in done]
    in_flight: list = []
    recent: list[tuple[float, int]] = []  # (compute s, points) of the last finished tasks
    order: dict[int, int] = {}  # id of a task's handle -> its submission index

    def top_up() -> None:
        measured = bool(recent)
        limit = LOOKAHEAD * executor.slots if (batch or measured) else executor.slots
        cost = sum(t for t, _ in recent) / max(1, sum(n for _, n in recent))
        while queue and len(in_flight) < limit:
            n = batch or (batch_size(cost) if measured else 1)
            part = queue[:n]
            del queue[:n]
            in_flight.append(executor.submit(spec, part))
            order[id(in_flight[-1])] = len(st.batch_sizes)
            st.batch_sizes.append(len(part))
            st.task_seconds.append(math.nan)
        if not measured and not batch:
            st.first_round = len(st.batch_sizes)

    t0 = time.perf_counter()
    try:
        top_up()
        while in_flight:
            for handle, res in executor.wait_first(in_flight):
                in_flight.remove(handle)
                done.update(res["points"])
                if checkpoint is not None:
                    checkpoint.append(res["points"])
                st.computed += len(res["points"])
                st.compute_seconds += res["seconds"]
                st.warm_seconds += res["warm_seconds"]
                st.task_seconds[order.pop(id(handle))] = res["seconds"]
                recent[:] = [*recent, (res["seconds"], len(res["points"]))][-COST_WINDOW * executor.slots :]
                if progress is not None:
                    progress(len(res["points"]))
            top_up()
    finally:
        if in_flight:
            executor.cancel(in_flight)
    st.wall_seconds = time.perf_counter() - t0
    return MapResult.from_points(spec, done), st

"""Latency of the live check (rotor_sim.analysis.operating_point) in one fresh process: the first
call (imports and first-call costs included, what the parameter callback paid before the nodes
warmed it) and later calls, for the retunes and speed changes the nodes check.

    .venv/bin/python bench/bench_retune.py
"""

from __future__ import annotations

import statistics
import time

t0 = time.perf_counter()
from rotor_sim.analysis.operating_point import live_refusal, warm  # noqa: E402
from rotor_sim.model.presets import preset  # noqa: E402

t_import = time.perf_counter() - t0


def timed(fn) -> float:
    t = time.perf_counter()
    fn()
    return time.perf_counter() - t


def main() -> None:
    p = preset("default")
    t_warm = timed(warm)  # what the nodes run at start-up
    after_warm = timed(lambda: live_refusal(p.replace(controller={"kd_as_per_m": 4.5}), []))
    first = timed(lambda: live_refusal(p.replace(controller={"kd_as_per_m": 4.0}), ["controller.kd_as_per_m"]))
    cases = {
        "kd retune": lambda kd: live_refusal(p.replace(controller={"kd_as_per_m": kd}), []),
        "kd retune, filtered derivative 200 Hz": lambda kd: live_refusal(
            p.replace(controller={"kd_as_per_m": kd}), [], 200.0),
        "kd = 0 (refused)": lambda kd: live_refusal(p.replace(controller={"kd_as_per_m": 0.0 * kd}), []),
        "speed 410 -> 150 rad/s": lambda kd: live_refusal(p.replace(rotor={"spin_speed_rad_s": 150.0 + kd}), []),
        "speed ramp 410 -> 800 rad/s (4 speeds on the way)": lambda kd: live_refusal(
            p.replace(rotor={"spin_speed_rad_s": 800.0 + kd}), [],
            speeds=(488.0 + kd, 566.0 + kd, 644.0 + kd, 722.0 + kd)),
    }
    print(f"import of the check: {t_import * 1e3:.0f} ms")
    print(f"warm-up (node start-up): {t_warm * 1e3:.1f} ms; first retune after it: {after_warm * 1e3:.1f} ms; "
          f"second: {first * 1e3:.1f} ms")
    for name, fn in cases.items():
        t = [timed(lambda k=k, fn=fn: fn(4.0 + 0.01 * k)) for k in range(1, 21)]
        print(f"{name}: median {statistics.median(t) * 1e3:.1f} ms, max {max(t) * 1e3:.1f} ms (20 calls)")


if __name__ == "__main__":
    main()

"""Attacks on the running twin from a process of its own (tests/support/attacker.py), through
``rotor-twin run``, on a domain of its own, in lockstep and in real time.

What an attack that the gates refuse (malformed, or stamped out of the window) must leave:
every node up, the run ok, each refusal counted by reason by the node it aims at, the attacker
named as a foreign publisher in the summary, the bag complete, and, in lockstep, the physics
of the clean run sample for sample: every displacement the simulator published equals the
offline ``simulate_sampled`` (the exact reference of tests/ros/test_twin_lockstep.py).

What a well-formed attack inside the window (an answer that races the controller's, a velocity
forged for the next sample) must leave: with ``--input-policy strict`` the attacker's topic is
refused while it is there, so the run stops (lockstep) or fails safe (real time), says why and
names it, and exits non-zero; with ``permissive`` it is reported, and the summary is never "ok"
about a rotor that ran away.  docs/RELIABILITY.md has the threat model and the figures.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap_ros2.reader import read_ros2_messages
from rotor_controller.offline.closed_loop import simulate_sampled
from rotor_monitor.launch.params_file import write_params_file
from rotor_sim.model.presets import preset
from rotor_sim.ros.messages import ns_from_stamp
from rotor_sim.ros.topics import COIL_CURRENTS, DISPLACEMENT, PER_SAMPLE_TOPICS, VELOCITY, period_ns
from support.ros_harness import fresh_domain_id, ros_env

pytestmark = [pytest.mark.ros, pytest.mark.timeout(300)]

ROTOR_TWIN = Path(sys.executable).with_name("rotor-twin")
TESTS = Path(__file__).resolve().parents[1]
PRESET = "default"
DURATION = 1.5  # simulated seconds
P = preset(PRESET)
T_NS = period_ns(P.controller.rate_hz)
N = round(DURATION * P.controller.rate_hz)

#: attack: what it is refused for, by the simulator (its stats) and by the controller (its log); the
#: attacks the physics must survive exactly
GATE_ATTACKS = {
    "negative_stamp": ({"negative_stamp"}, set()),
    "max_stamp": ({"ahead"}, set()),  # the stamp 2^31-1 s that made the recorder raise MemoryError
    "far_future": ({"ahead"}, set()),  # the answer that made the real-time answer book jump
    "absurd_current": ({"current_range"}, set()),  # 1e30 A
    "off_grid": ({"off_grid"}, {"off_grid"}),
    "non_finite": ({"non_finite"}, {"non_finite"}),
    "wrong_shape": ({"length", "names"}, set()),
    "velocity_ahead": (set(), {"ahead"}),  # a velocity stamped 10^6 samples ahead
    "displacement_far": (set(), {"displacement_range"}),  # 1,000 m
    "duplicate_samples": (set(), set()),  # the sample in flight again, 5 c0 off: a duplicate, ignored
}


def run(tmp: Path, attacks: list[str], policy: str, lockstep: bool, rate: float = 200.0,
        duration: float = DURATION, node_options: dict | None = None, after: int = -1) -> tuple[int, dict, str, dict]:
    """``rotor-twin run`` with the attacker beside it: (exit code, summary, output, attacker's counts)."""
    domain = fresh_domain_id()
    env = dict(ros_env(domain), RERUN_ANALYTICS="0", PYTHONPATH=str(TESTS))
    out = tmp / "run"
    config = write_params_file(tmp / "config.yaml", P, node_options) if node_options else None
    attacker = subprocess.Popen([sys.executable, "-m", "support.attacker", *attacks, "--rate", str(rate),
                                 "--duration", "240", "--after-samples", str(after)], env=env,
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        argv = [str(ROTOR_TWIN), "run", "--duration", str(duration), "--run-up", "0", "--rerun", "off",
                "--input-policy", policy, "--out", str(out), "--domain-id", str(domain)]
        argv += ["--lockstep"] if lockstep else []
        argv += ["--config", str(config)] if config else ["--preset", PRESET]
        res = subprocess.run(argv, env=env, capture_output=True, text=True, timeout=240)
    finally:
        attacker.send_signal(signal.SIGINT)
        try:
            a_out, a_err = attacker.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(attacker.pid, signal.SIGKILL)
            a_out, a_err = attacker.communicate()
    assert a_out.strip(), f"the attacker did not run: {a_err[-2000:]}"
    sent = json.loads(a_out.strip().splitlines()[-1])
    summary = json.loads((out / "summary.json").read_text())
    return res.returncode, summary, res.stdout + res.stderr, sent


def log(summary: dict, node: str) -> str:
    return (Path(summary["out_dir"]) / "logs" / f"{node}.log").read_text()


@pytest.fixture(scope="module")
def reference():
    """The clean run's displacement, samples 0..N (lockstep is this, bit for bit)."""
    s = simulate_sampled(P, n_periods=N).state
    return s[:, :2]


def bag_displacements(summary: dict) -> dict[int, list[tuple[float, float]]]:
    """Every /rotor/displacement in the bag, by stamp: the simulator's and the attacker's."""
    out: dict[int, list] = {}
    for path in sorted(Path(summary["out_dir"], "bag").glob("*.mcap")):
        for m in read_ros2_messages(str(path), topics=[DISPLACEMENT]):
            out.setdefault(ns_from_stamp(m.ros_msg.header.stamp), []).append((m.ros_msg.point.x, m.ros_msg.point.y))
    return out


def assert_attacker_named(summary: dict, output: str) -> None:
    assert any(f["node"] == "/attacker" for f in summary["foreign_publishers"]), summary["foreign_publishers"]
    assert "FOREIGN PUBLISHER: /attacker" in output


def assert_refused(summary: dict, sim_reasons: set, ctrl_reasons: set) -> None:
    refused = summary["simulator"]["refused"]
    assert all(refused.get(r, 0) > 0 for r in sim_reasons), (sim_reasons, refused)
    assert set(refused) <= sim_reasons | {"too_old"}, refused  # nothing else: no real answer was refused
    ctrl = log(summary, "rotor_controller")
    assert all(f"dropped sample ({r})" in ctrl for r in ctrl_reasons), ctrl[-3000:]


def assert_clean_recording(summary: dict) -> None:
    rec = summary["monitor"]["recording"]
    for topic in PER_SAMPLE_TOPICS:  # every sample of the run, indexed; what the attacker sent kept aside
        t = rec["topics"][topic]
        last = summary["simulator"]["ticks"] - (topic == COIL_CURRENTS)  # the last answer may come after the stop
        assert (t["first_k"], t["missing"], t["runs"]) == (0, 0, 1) and t["last_k"] >= last, (topic, t)
    assert summary["monitor"]["simulator_runs"] == 1


@pytest.mark.parametrize("attack", sorted(GATE_ATTACKS))
def test_an_attack_the_gates_refuse_leaves_the_lockstep_physics_exact(attack, tmp_path, reference):
    code, s, output, sent = run(tmp_path, [attack], "permissive", lockstep=True)
    assert code == 0 and s["ok"], output[-3000:]
    assert sum(sent["published"].values()) > 100, sent
    assert not s["failed_nodes"] and s["simulator"]["ticks"] == N
    assert_refused(s, *GATE_ATTACKS[attack])
    assert_attacker_named(s, output)
    assert_clean_recording(s)
    bag = bag_displacements(s)
    scale = np.abs(reference).max()
    for k, ref in enumerate(reference):  # the simulator's sample k is in the bag, and is the reference's
        got = bag.get(k * T_NS, [])
        assert any(np.abs(np.subtract(g, ref)).max() <= 1e-12 * scale for g in got), (k, ref, got)
    rho_ref = np.hypot(*reference.T).max() / P.amb.air_gap_m
    assert s["simulator"]["rho_max"] == pytest.approx(rho_ref, rel=1e-12)
    if attack == "duplicate_samples":  # which of two samples of one stamp is the simulator's, the monitor
        # cannot tell (it took the first into its figures): it counts the conflicts, the summary warns
        assert s["monitor"]["conflicting_samples"] > 0 and "second publisher" in " ".join(s["warnings"])
    else:
        assert s["monitor"]["peak_rho"] == pytest.approx(rho_ref, rel=1e-12)  # not the spoofed 1e3 m
        assert s["monitor"]["conflicting_samples"] == 0 and not s["warnings"]


def test_every_attack_the_gates_refuse_at_once_leaves_the_real_time_loop_running(tmp_path, reference):
    """The attacks of GATE_ATTACKS together, 20 rounds per second (600 messages/s), against the real-time
    loop (200 rounds, 6,000 messages/s, is a flood that takes the 2-core machine's CPU from the loop)."""
    code, s, output, sent = run(tmp_path, sorted(GATE_ATTACKS), "permissive", lockstep=False, duration=3.0,
                                rate=20.0)
    assert code == 0 and s["ok"], output[-3000:]
    assert not s["failed_nodes"] and not s["simulator"]["unbounded"]
    assert s["simulator"]["ticks"] >= 3 * P.controller.rate_hz - 1
    assert_refused(s, set().union(*(a for a, _ in GATE_ATTACKS.values())),
                   set().union(*(b for _, b in GATE_ATTACKS.values())))
    assert_attacker_named(s, output)
    # real time is not deterministic: the orbit stays the clean one's (peak 0.63 c0 from the centred
    # start), well inside the stator, where a broken loop (a jumped book, the watchdog) hits it
    rho_ref = np.hypot(*reference.T).max() / P.amb.air_gap_m
    sim = s["simulator"]
    print(f"real time under attack: peak r/c0 {sim['rho_max']:.4f}, late ticks {len(sim['late_ticks'])}, "
          f"watchdog {sim['failsafe_engaged']}")
    if sim["failsafe_engaged"] == 0:  # the machine itself may stall the loop once (test_twin_realtime.py): then
        # the fail-safe holds while the attacker is on the graph, which is the release rule, not the attack
        assert sim["rho_max"] < 1.3 * rho_ref and sim["rub_periods"] == 0, sim["rho_max"]


STALL = {"rotor_sim": {"stall_s": 3.0}}  # stop a stalled loop after 3 s, not 10


@pytest.mark.parametrize("attack, topic", [("answer_first", COIL_CURRENTS), ("velocity_next", VELOCITY)])
def test_a_well_formed_attacker_stops_a_strict_lockstep_run_and_is_named(attack, topic, tmp_path):
    code, s, output, _ = run(tmp_path, [attack], "strict", lockstep=True, duration=10.0, node_options=STALL)
    assert code != 0 and not s["ok"], output[-3000:]
    assert not s["failed_nodes"] and not s["simulator"]["unbounded"]
    why = "; ".join(s["not_ok_because"])
    assert "stalled: no answer" in s["simulator"]["stopped_because"], s["simulator"]
    assert "/attacker" in why and topic in why, why
    assert s["simulator"]["ticks"] < 10_000  # stopped, not run to its end on forged input
    assert_attacker_named(s, output)
    refused_by = s["simulator"]["refused"] if topic == COIL_CURRENTS else None
    if refused_by is not None:
        assert refused_by.get("foreign_publisher", 0) > 0, refused_by
    else:
        assert "dropped sample (foreign_publisher)" in log(s, "rotor_controller")


@pytest.mark.parametrize("after", [-1, 500], ids=["from-the-start", "joins-the-running-loop"])
def test_a_racing_answer_stops_or_fails_safe_in_strict_real_time(tmp_path, after):
    """There from the start, the loop never starts its clock and stops (stall_s); joining the running
    loop, its answers are refused, the watchdog applies the fail-safe; either way not ok, and named."""
    code, s, output, _ = run(tmp_path, ["answer_first"], "strict", lockstep=False, duration=3.0, node_options=STALL,
                             after=after)
    assert code != 0 and not s["ok"], output[-3000:]
    assert not s["failed_nodes"]
    assert s["simulator"]["refused"].get("foreign_publisher", 0) > 0
    assert any("/attacker" in w for w in s["not_ok_because"]), s["not_ok_because"]
    if after < 0:
        assert "stalled: no answer to sample 0" in s["simulator"]["stopped_because"], s["simulator"]
    else:
        assert s["simulator"]["ticks"] >= after and s["simulator"]["failsafe_engaged"] >= 1, s["simulator"]


def test_a_racing_answer_in_permissive_is_reported_and_never_ok_if_the_rotor_ran_away(tmp_path):
    code, s, output, _ = run(tmp_path, ["answer_first"], "permissive", lockstep=True, duration=3.0)
    assert not s["failed_nodes"]
    assert_attacker_named(s, output)
    assert any(f["topic"] == COIL_CURRENTS and "rotor_sim" in f["seen_by"] for f in s["foreign_publishers"])
    # whether the attacker's answers (all poles at 5 A: no centring force) win the race is timing; when
    # they do, the rotor runs away: up to the unbounded stop, or until the controller's law asks beyond
    # current_limit_a (the simulator refuses it and the lockstep loop stalls)
    stopped = str(s["simulator"].get("stopped_because") or "")
    if s["simulator"]["unbounded"]:
        assert code != 0 and not s["ok"] and "the motion went unbounded" in s["not_ok_because"]
    elif "current_range" in stopped:
        assert code != 0 and not s["ok"] and stopped.startswith("stalled"), s["not_ok_because"]
    else:
        assert code == 0 and s["ok"], s["not_ok_because"]


FLOOD_S = 10.0  # wall seconds of flood, at the attacker's top rate


def test_a_flood_leaves_a_permissive_lockstep_run_exact_and_its_bag_complete(tmp_path):
    """Every malformed or out-of-window message of the attacks above, as fast as one process can send
    them, for at least FLOOD_S: the run is the clean one and the bag holds all of its samples.  Under the
    flood the lockstep loop runs at about 100 periods/s on the 2-core machine (120 in a quiet one), so
    4,000 periods keep it flooded for well over FLOOD_S."""
    n = 4_000
    code, s, output, sent = run(tmp_path, ["flood"], "permissive", lockstep=True, rate=0.0, duration=n / 1000)
    assert code == 0 and s["ok"], output[-3000:]
    assert sent["seconds"] >= FLOOD_S and s["wall_s"] >= FLOOD_S, (sent, s["wall_s"])
    rate = sum(sent["published"].values()) / sent["seconds"]
    print(f"flood: {rate:.0f} messages/s for {sent['seconds']:.1f} s; run wall {s['wall_s']:.1f} s; "
          f"refused by the simulator {s['simulator']['refused']}; recorded {s['monitor']['recording']['received']}")
    assert rate > 1000, sent
    assert s["simulator"]["ticks"] == n and not s["failed_nodes"]
    assert_clean_recording(s)
    ref = simulate_sampled(P, n_periods=n).state[:, :2]
    bag = bag_displacements(s)
    scale = np.abs(ref).max()
    assert all(any(np.abs(np.subtract(g, r)).max() <= 1e-12 * scale for g in bag.get(k * T_NS, []))
               for k, r in enumerate(ref))
    assert s["simulator"]["rho_max"] == pytest.approx(np.hypot(*ref.T).max() / P.amb.air_gap_m, rel=1e-12)


def test_a_flood_stops_a_strict_lockstep_run_naming_the_flooder(tmp_path):
    code, s, output, sent = run(tmp_path, ["flood"], "strict", lockstep=True, rate=0.0, duration=10.0,
                                node_options=STALL)
    assert code != 0 and not s["ok"], output[-3000:]
    assert not s["failed_nodes"] and not s["simulator"]["unbounded"]
    assert "stalled: no answer" in s["simulator"]["stopped_because"]
    assert "/attacker" in s["simulator"]["stopped_because"]
    assert "NOT OK" in output and "/attacker" in output

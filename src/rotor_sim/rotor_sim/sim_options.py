"""The simulator node's options (ROS parameters besides the twin set): name, default, unit,
description and accepted range, one table (docs/PARAMETERS.md is generated from it); the
options marked ``live`` may be changed while the node runs, the others are refused."""

from __future__ import annotations

from rotor_sim.analysis.excitation import AXES, INJECTION_KINDS
from rotor_sim.engine.sim_engine import FAILSAFES
from rotor_sim.ros.parameters import Option, exit_flush_option, input_history_option
from rotor_sim.ros.topics import COIL_CURRENTS, DIAGNOSTICS, DISPLACEMENT, INJECTION, VELOCITY

OPTIONS = (
    Option("lockstep", False, "", "wait for the controller's answer to each sample (deterministic)"),
    Option("real_time_factor", 1.0, "1", "simulated seconds per wall second (real-time mode)", 0.01, 100.0),
    Option("duration_s", 0.0, "s", "stop after this much simulated time (0 = run until stopped)", 0.0, 1e9, live=True),
    Option("max_answer_age_periods", 3, "1", "real time: currents answering a sample older than this many "
           "periods are stale and ignored (they count as missing for the watchdog)", 0, 1000000, live=True),
    Option("current_limit_a", 100.0, "A", f"refuse a {COIL_CURRENTS} answer with a pole current beyond ±this: "
           "20 × amb.max_current_a's default 5 A.  The controller sends the unclamped law, whose pole currents "
           "in a clean run go below 0 A and, in the runaway of pd_weak_quasi before the unbounded stop, reach "
           "19 A, so the limit must sit well above that (a refused answer stalls lockstep); it still refuses "
           "the absurd (1e30 A).  Raise it with the bias current", 0.001, 1e4),
    Option("watchdog_periods", 5, "1", "periods without currents before the fail-safe engages (at most 1000: "
           "1 s at 1 kHz, three times the longest controller stall seen on the loaded machine; without currents "
           "the held or bias currents lose the rotor within tenths of a second)", 1, 1000, live=True),
    Option("allow_unstable", False, "", "accept a live change of rotor.spin_speed_rad_s, rotor.eccentricity_m or "
           "motor.field_current_a that fails the operating-point check (analysis/operating_point.py; measured "
           "velocity assumed), with a warning", live=True),
    Option("failsafe", "coils_off", "", "currents applied when the watchdog fires (coils_off: the shaft carries "
           "the rotor and the negative bearing stiffness is gone)", choices=FAILSAFES, live=True),
    Option("speed_ramp_rad_s2", 0.0, "rad/s^2", "rate at which spin-speed changes are approached (0 = at once)",
           0.0, 1e7, live=True),
    Option("answer_wait_periods", 20.0, "1", "real time: how long a due tick waits for the answer it applies, "
           "in periods after the later of its due time and the publication of the sample answered; then it "
           "holds the newest answer (counted as a late answer). 0 = never wait", 0.0, 100.0),
    Option("max_backlog_periods", 200, "1", "real time: a backlog longer than this is dropped (counted as "
           "missed and skipped) instead of caught up at the pace of the loop", 1, 1000000, live=True),
    Option("run_up_s", 0.0, "s", "start at rest and run up to rotor.spin_speed_rad_s in this simulated time "
           "(0 = start at speed)", 0.0, 1e6),
    Option("initial_state", [0.0, 0.0, 0.0, 0.0], "m, m, m/s, m/s", "state at t = 0: disk displacement x, y "
           "from the bearing centre and its velocity (start on a chosen orbit: coexisting orbits, jumps)",
           -1.0, 1.0),
    Option("unbounded_rho", 10.0, "1", "r/c0 beyond which the motion is declared unbounded and stopped", 1.0, 1e6),
    Option("qos_depth", 1000, "1", "history depth of every topic (reliable QoS)", 1, 100000),
    input_history_option(),
    exit_flush_option(),
    Option("lockstep_resend_s", 0.5, "s", "republish a sample not answered within this wall time (lockstep, "
           "and sample 0 in real time)", 0.01, 3600.0),
    Option("stall_s", 10.0, "s", "stop the run when no answer was accepted for this long (wall) while the loop "
           "waits for one: in lockstep, and in real time before the first answer has started the clock (e.g. every "
           "answer refused for a foreign publisher under input_policy strict); the stats file's stopped_because "
           "says why and rotor-twin run is not ok; 0 = wait forever (a real-time loop that has started has the "
           "watchdog instead)", 0.0, 1e6, live=True),
    Option("wait_subscribers", 1, "1", f"start once this many nodes subscribe to {DISPLACEMENT} and "
           f"{VELOCITY} (the controller, and the monitor) and a controller publishes currents", 0, 100),
    Option("wait_velocity_subscribers", -1, "1", f"of those, how many must also subscribe to {VELOCITY}: -1 = "
           f"all (wait_subscribers); rotor-twin run --controller external: 1, the monitor (a controller may read "
           f"{DISPLACEMENT} alone)", -1, 100),
    Option("wait_peers_s", 0.0, "s", "stop the run when what wait_subscribers and wait_answer_readers wait for has "
           "not come within this wall time of the start (stopped_because names what is missing; rotor-twin run "
           "--controller external: --wait-controller); 0 = wait forever", 0.0, 1e6),
    Option("wait_answer_readers", 0, "1", f"also wait until this many nodes subscribe to {COIL_CURRENTS} (this "
           "simulator counts: 2 with a recording monitor, so that the bag holds the first answers too) and all but "
           "this one have matched every per-sample topic of the simulator", 0, 100),
    Option("input_policy", "permissive", "", f"strict: refuse every {COIL_CURRENTS} answer (refused "
           "foreign_publisher; the watchdog then applies the fail-safe, lockstep stalls) while a publisher whose "
           "node is not one of expected_controllers is on that topic; permissive: report it only (ERROR on "
           f"{DIAGNOSTICS} either way; rotor-twin run: strict)", choices=("strict", "permissive")),
    Option("expected_controllers", "rotor_controller", "", f"the node names (comma-separated; a name with / is "
           f"matched with its namespace) accepted as publishers of {COIL_CURRENTS}: another one is a foreign "
           "publisher.  Releasing the fail-safe needs one of these on the graph and no other"),
    Option("injection", "none", "", "commissioning: add a test current to the control current of one axis, "
           "after the controller, before the amplifier (docs/COMMISSIONING.md), and publish it with the control "
           f"current after it on {INJECTION}; none = off (nothing changes)", choices=INJECTION_KINDS),
    Option("injection_axis", "x", "", "the axis the test current is added to", choices=AXES),
    Option("injection_amplitude_a", 0.05, "A", "amplitude of each sine of the test current", 1e-6, 10.0),
    Option("injection_f_min_hz", 5.0, "Hz", "lowest test frequency", 0.01, 1e5),
    Option("injection_f_max_hz", 200.0, "Hz", "highest test frequency (below 0.4 × controller.rate_hz)", 0.01, 1e5),
    Option("injection_points", 20, "1", "frequencies (log-spaced; multisine: lines of the block's grid)", 1, 10000),
    Option("injection_settle_s", 0.2, "s", "settling time before each frequency is measured (multisine: before "
           "the first block, in whole blocks)", 0.0, 1e4),
    Option("injection_block_s", 0.1, "s", "averaging block length (stepped sine: whole cycles, at least 2)",
           0.001, 1e4),
    Option("injection_blocks", 4, "1", "averaging blocks per frequency", 1, 10000),
    Option("injection_start_s", 0.5, "s", "simulated time at which the test current starts", 0.0, 1e9),
    Option("progress_file", "", "", "write the simulated time reached (JSON: sim_time_s, duration_s) here once a "
           "second, for a progress bar (rotor-twin run on a terminal); empty = do not"),
    Option("stats_file", "", "", "write run statistics (JSON) here on exit; empty = do not"),
)
#: what a user may change while the simulator runs: the shaft's speed, the unbalance and a motor's field current
#: (MODEL.md §5.1: the pull's negative stiffness; checked by the live operating-point check like the others)
LIVE = frozenset({"rotor.spin_speed_rad_s", "rotor.eccentricity_m", "motor.field_current_a"})

"""Run the twin: simulator, controller and monitor nodes over DDS.

Start the three nodes as separate processes over Fast DDS (what ros2 launch does), headless,
for a bounded simulated time; stop them all on exit or on SIGINT/SIGTERM; exit non-zero when a
node failed.  A --config file may also hold node sections (rotor_sim: / rotor_controller: /
rotor_monitor: with ros__parameters:), as --params-file would; the command's own flags win.

Writes into the output directory: params.yaml (the ROS 2 parameters file every node was
given), logs/<node>.log, sim_stats.json, monitor_summary.json and summary.json (what is
printed at the end); unless recording is off, the monitor's rosbag2 bag bag/ and its Rerun
recording twin.rrd (docs/RECORDING.md).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import shutil
import signal
import sys
import time
from pathlib import Path

import yaml
from rotor_sim.analysis.linear import stability
from rotor_sim.model.params import ROS_WILDCARD, ParameterError, TwinParams
from rotor_sim.ros.topics import COIL_CURRENTS, DISPLACEMENT, VELOCITY

from rotor_monitor.cli.common import (
    add_param_args,
    json_safe,
    params_from_args,
    require_positive,
    require_range,
    run_label,
)
from rotor_monitor.cli.progress import TerminalProgress
from rotor_monitor.cli.run_summary import (
    BAG_DIR,
    _read_json,
    collect,
    print_summary,
    repair_recording,
)
from rotor_monitor.launch.params_file import NODES, write_params_file
from rotor_monitor.launch.rt_policy import apply as apply_rt
from rotor_monitor.launch.rt_policy import rt_plans
from rotor_monitor.viz.modes import MODES as RERUN_MODES

RRD_FILE, PROGRESS_FILE = "twin.rrd", ".progress.json"
DRAIN_S = 30.0  # a recording monitor may take this long after the run to record the samples still queued
SIM_FLUSH_S = 60.0  # the simulator, at the run's end, waits this long for the recording monitor to have every sample
INPUT_POLICIES = ("strict", "permissive")  # the simulator's input_policy
CONTROLLERS = ("builtin", "external")


def add_args(parser: argparse.ArgumentParser) -> None:
    add_param_args(parser)
    parser.add_argument("--duration", type=float, default=10.0, metavar="S", help="simulated seconds (default 10)")
    parser.add_argument("--lockstep", action="store_true",
                        help="deterministic: the simulator waits for the controller each control period")
    parser.add_argument("--out", metavar="DIR", default=None,
                        help="output directory (created; default runs/<date-time>-<preset>)")
    parser.add_argument("--real-time-factor", type=float, default=1.0, metavar="R",
                        help="simulated seconds per wall second in real-time mode (default 1)")
    parser.add_argument("--run-up", type=float, default=1.0, metavar="S",
                        help="start at rest and run up to speed in S simulated seconds (default 1; 0 = start at "
                             "speed)")
    parser.add_argument("--domain-id", type=int, default=None, metavar="N",
                        help="ROS_DOMAIN_ID for the nodes (default: the environment's)")
    parser.add_argument("--allow-unstable", action="store_true",
                        help="run even when the linearised loop is unstable")
    parser.add_argument("--no-record", action="store_true",
                        help="do not record the topics to OUT/bag (rosbag2 MCAP, docs/RECORDING.md)")
    parser.add_argument("--rerun", choices=RERUN_MODES, default="save",
                        help="stream to Rerun: save OUT/twin.rrd (default), serve on 127.0.0.1:9876, connect to a "
                             "viewer, spawn one, or off")
    parser.add_argument("--input-policy", choices=INPUT_POLICIES, default="strict",
                        help="strict (default): the simulator refuses the answers while a publisher other than the "
                             "expected controller is on the answers' topic, the controller the samples while one other "
                             "than the simulator is on theirs (the run is then not ok); permissive: report it only "
                             "(docs/DEPLOYMENT.md)")
    parser.add_argument("--controller", choices=CONTROLLERS, default="builtin",
                        help="builtin (default): start the twin's PD controller node; external: start the simulator "
                             "and the monitor only, and close the loop with your controller (docs/CONTROLLER_API.md)")
    parser.add_argument("--wait-controller", type=float, default=30.0, metavar="S",
                        help="--controller external: fail when no controller has joined within S wall seconds "
                             "(default 30)")
    parser.add_argument("--rt", action="store_true",
                        help="pin the simulator and the controller to one core in SCHED_FIFO where permitted, the "
                             "monitor to the others (falls back with the reason in the summary; docs/BENCHMARKS.md)")
    parser.add_argument("--controller-node", default="rotor_controller", metavar="NAME",
                        help="--controller external: the node name of your controller, the one publisher of the "
                             "currents the simulator accepts (default rotor_controller, the node it replaces)")


def run(args: argparse.Namespace) -> int:
    p, source = params_from_args(args)
    require_positive("--duration", args.duration, "a positive number of seconds")
    require_range("--real-time-factor", args.real_time_factor, 0.01, 100)
    if not (0 <= args.run_up < math.inf):
        raise ParameterError(f"--run-up: expected >= 0 s, got {args.run_up}")
    require_range("--domain-id", args.domain_id, 0, 232)
    require_range("--wait-controller", args.wait_controller, 1.0, 86400.0)
    if not args.controller_node.strip() or "," in args.controller_node:
        raise ParameterError(f"--controller-node: {args.controller_node!r}; expected one node name")
    out = Path(args.out) if args.out else Path("runs") / f"{time.strftime('%Y%m%d-%H%M%S')}-{run_label(args)}"
    return run_twin(p, source, args.duration, args.lockstep, out, args.real_time_factor, args.run_up,
                    args.allow_unstable, args.domain_id, record=not args.no_record, rerun=args.rerun,
                    config=args.config, input_policy=args.input_policy, controller=args.controller,
                    wait_controller_s=args.wait_controller, controller_node=args.controller_node.strip(), rt=args.rt)


def prepare_out_dir(out: Path) -> Path:
    """Create the output directory, or fail before anything starts if it cannot be written."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        probe = out / ".write_test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ParameterError(f"--out {out}: cannot write there ({exc.strerror})") from None
    return out


def node_options(out: Path, duration_s: float, lockstep: bool, rtf: float, run_up_s: float,
                 record: bool = True, rerun: str = "save", input_policy: str = "strict",
                 controller_kind: str = "builtin", wait_controller_s: float = 30.0,
                 controller_node: str = "rotor_controller") -> dict:
    monitor = {"summary_file": str(out / "monitor_summary.json"), "rerun": rerun, "drain_s": DRAIN_S if record else 0.0,
               "run_end_s": float(duration_s),
               "rerun_file": str(out / RRD_FILE) if rerun == "save" else "", "nice": 0 if lockstep else 10,
               # the zone grades steady operation: after the run-up and a second (half the run at most)
               "grade_settle_s": min(float(run_up_s) + 1.0, 0.5 * float(duration_s))}
    sim = {"lockstep": lockstep, "duration_s": float(duration_s), "real_time_factor": float(rtf),
           "wait_subscribers": 2, "run_up_s": float(run_up_s), "stats_file": str(out / "sim_stats.json"),
           "progress_file": str(out / PROGRESS_FILE),
           "input_policy": input_policy}
    controller = {"input_policy": input_policy, "run_end_s": float(duration_s)}
    nodes = {"rotor_sim": sim, "rotor_controller": controller, "rotor_monitor": monitor}
    if record:
        monitor["record_dir"] = str(out / BAG_DIR)
        monitor["input_history"] = "keep_all"  # a flood on a topic cannot push the simulator's samples out
        # stopping, the producers wait until the monitor behind the loop (lockstep, a flood) took what they
        # sent: a writer that is gone sends no more.  The simulator ends the run itself and waits while the
        # monitor still runs, before anyone is asked to stop; the controller, asked with the monitor, as
        # long as the monitor's drain
        sim["exit_flush_s"], controller["exit_flush_s"] = SIM_FLUSH_S, DRAIN_S
        # the simulator and the recording monitor read the answers: the loop starts once both have matched
        # (the controller holds its answers back until then), so no sample or answer goes unrecorded
        sim["wait_answer_readers"] = controller["wait_answer_readers"] = 2
        # the loop does not wait for the monitor: give it 10 s of history (at 1 kHz) to catch up from
        sim["qos_depth"] = monitor["qos_depth"] = 10000
        controller["output_qos_depth"] = 10000
    if lockstep:  # one sample is in flight: a flood of foreign messages must not push it out of the queue
        sim["input_history"] = controller["input_history"] = "keep_all"
    if controller_kind == "external":  # docs/CONTROLLER_API.md: the simulator waits for it, then gives up
        del nodes["rotor_controller"]
        sim["wait_peers_s"] = float(wait_controller_s)
        sim["wait_velocity_subscribers"] = 1  # the monitor: an external controller may read the displacement alone
        sim["expected_controllers"] = monitor["expected_controllers"] = controller_node
    return nodes


def _niced(name: str, lockstep: bool, record: bool) -> list[str]:
    """Who yields the CPU: in real time the monitor (nice option), in a recorded lockstep run, whose
    results do not depend on timing, the loop, so that the monitor it does not wait for keeps up."""
    if lockstep and record and name != "rotor_monitor" and shutil.which("nice"):
        return ["nice", "-n", "10"]
    return []


def check_outputs_free(out: Path, record: bool, rerun: str) -> None:
    """Refuse, before anything starts, to write over the bag or the .rrd of an earlier run."""
    bag = out / BAG_DIR
    if record and bag.exists() and (not bag.is_dir() or any(bag.iterdir())):
        raise ParameterError(f"--out {out}: {bag} already holds a bag; choose another --out (bags are never "
                             "overwritten)")
    if rerun == "save" and (out / RRD_FILE).exists():
        raise ParameterError(f"--out {out}: {out / RRD_FILE} exists; choose another --out")


def config_node_options(config: str | Path | None) -> dict:
    """The node sections of a ``--config`` parameters file (``rotor_sim: ros__parameters: ...``),
    which set node options the way ``ros2 run ... --params-file`` would."""
    if not config:
        return {}
    doc = yaml.safe_load(Path(config).read_text()) or {}
    names = list(NODES)
    out = {}
    for key, section in doc.items():
        if key == ROS_WILDCARD:
            continue
        if key not in names:
            raise ParameterError(f"{config}: section {key!r}: expected /** (twin parameters) or a node name "
                                 f"({', '.join(names)})")
        params = (section or {}).get("ros__parameters") if isinstance(section, dict) else None
        if not isinstance(params, dict):
            raise ParameterError(f"{config}: section {key!r}: expected a 'ros__parameters' mapping")
        from rotor_sim.ros.parameters import unknown_parameters  # rclpy: only for a config with node sections

        why = unknown_parameters(params, importlib.import_module(NODES[key]).OPTIONS)
        if why:  # checked before any process starts (the node would refuse it at its start)
            raise ParameterError(f"{config}: section {key!r}: {why}")
        out[key] = params
    return out


#: the node options ``rotor-twin run`` owns: set from its flags (``--duration``, ``--lockstep``, ...) or
#: naming the files it reads back; a config file's node section cannot change them
OWNED_OPTIONS = frozenset({"duration_s", "lockstep", "real_time_factor", "run_up_s", "input_policy", "run_end_s",
                           "rerun", "rerun_file", "record_dir", "summary_file", "stats_file", "progress_file",
                           "wait_peers_s", "expected_controllers"})


def merged_node_options(from_file: dict, from_run: dict) -> dict:
    """Each node's options: what ``rotor-twin run`` chose (:func:`node_options`), overridden by the config
    file's node sections, overridden in turn by the options the command owns (:data:`OWNED_OPTIONS`)."""
    out = {}
    for name in {**from_run, **from_file}:
        run, file = from_run.get(name, {}), from_file.get(name, {})
        out[name] = {**run, **file, **{k: v for k, v in run.items() if k in OWNED_OPTIONS}}
    return out


def run_twin(p: TwinParams, source: str, duration_s: float, lockstep: bool, out: Path, rtf: float = 1.0,
             run_up_s: float = 0.0, allow_unstable: bool = False, domain_id: int | None = None,
             timeout_s: float | None = None, record: bool = True, rerun: str = "save",
             config: str | Path | None = None, input_policy: str = "strict", controller: str = "builtin",
             wait_controller_s: float = 30.0, controller_node: str = "rotor_controller", rt: bool = False) -> int:
    report = stability(p)
    if not report.stable and not allow_unstable:
        raise ParameterError("the linearised loop is unstable: " + "; ".join(report.reasons)
                             + " (use --allow-unstable to run anyway)")
    out = prepare_out_dir(out)
    check_outputs_free(out, record, rerun)
    options = merged_node_options(config_node_options(config),
                                  node_options(out, duration_s, lockstep, rtf, run_up_s, record, rerun,
                                               input_policy, controller, wait_controller_s, controller_node))
    params_file = write_params_file(out / "params.yaml", p, options, source)
    from rotor_monitor.launch.supervisor import NodeProcess, Supervisor, isolated_env, node_argv

    sup = Supervisor(isolated_env(domain_id))
    nodes = {name: NodeProcess(name, _niced(name, lockstep, record) + node_argv(module, [params_file]),
                               out / "logs" / f"{name}.log") for name, module in NODES.items()
             if controller == "builtin" or name != "rotor_controller"}
    for name, node in nodes.items():  # a recording monitor's drain; its producers' wait for it
        node.extra_grace_s = max(float(options.get(name, {}).get(k, 0.0)) for k in ("drain_s", "exit_flush_s"))
    interrupted = []

    def on_signal(signum, _frame):
        interrupted.append(signum)

    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    t0 = time.monotonic()
    rt_done: dict[str, list[str]] = {}
    bar = Progress(out / PROGRESS_FILE, duration_s)
    try:
        plans = rt_plans(nodes) if rt else {}
        for name in nodes:
            sup.start(nodes[name])
            if name in plans:
                rt_done[name] = apply_rt(nodes[name].pid, plans[name])
        if rt_done:
            print("rt: " + "; ".join(f"{n}: {', '.join(d)}" for n, d in rt_done.items()), file=sys.stderr)
        limit = timeout_s or (duration_s / rtf * 3 + 120 if not lockstep else duration_s * 100 + 120)
        sim = nodes["rotor_sim"]
        while not interrupted and sim.returncode is None and not sup.failed() and time.monotonic() - t0 < limit:
            sup.wait_for(sim, 0.2)
            bar.update()
    finally:
        sup.stop_all()
        bar.close()
        for s, h in old.items():
            signal.signal(s, h)
    wall = time.monotonic() - t0
    repaired = repair_recording(out, nodes["rotor_monitor"], record)
    summary = collect(out, nodes, wall, interrupted, lockstep, duration_s, record, repaired)
    if rt:
        summary["rt"] = rt_done
    (out / "summary.json").write_text(json.dumps(json_safe(summary), indent=2))
    print_summary(summary, out)
    no_peers = str(summary["simulator"].get("stopped_because") or "")
    if controller == "external" and no_peers.startswith("no peers"):
        print(f"rotor-twin: error: no controller joined within --wait-controller {wait_controller_s:g} s: a node "
              f"{controller_node!r} publishing {COIL_CURRENTS} (sensor_msgs/JointState, A) and subscribing to "
              f"{DISPLACEMENT} (and {VELOCITY} if it uses it); the contract: docs/CONTROLLER_API.md", file=sys.stderr)
    return 0 if summary["ok"] else 1


class Progress:
    """On a terminal, the simulated seconds done of the run's total, with an ETA, read from the
    simulator's ``progress_file`` (:class:`~rotor_monitor.cli.progress.TerminalProgress`); nothing otherwise."""

    def __init__(self, path: Path, total_s: float, stream=None):
        self.path = path
        self.bar = TerminalProgress(round(total_s, 3), "rotor-twin run", "simulated s", decimals=1, stream=stream)

    def update(self) -> None:
        if self.bar.active:
            done = _read_json(self.path).get("sim_time_s")
            if done is not None:
                self.bar.set(done)

    def close(self) -> None:
        self.bar.close()
        self.path.unlink(missing_ok=True)

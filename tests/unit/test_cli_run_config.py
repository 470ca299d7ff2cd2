"""``rotor-twin run --config FILE``: the file's node sections set node options as
``--params-file`` would, the command's own flags win, and a bad section is refused by name."""

from __future__ import annotations

import pytest
import yaml
from rotor_monitor.cli import run as cli_run
from rotor_monitor.cli import run_summary
from rotor_monitor.launch.params_file import write_params_file
from rotor_sim.model.params import ParameterError, TwinParams, to_ros_yaml
from rotor_sim.ros.topics import DISPLACEMENT


def config(tmp_path, nodes: dict) -> str:
    path = tmp_path / "cfg.yaml"
    path.write_text(to_ros_yaml(TwinParams()) + yaml.safe_dump(nodes))
    return str(path)


def test_node_sections_reach_the_params_file_and_flags_win(tmp_path):
    cfg = config(tmp_path, {"rotor_sim": {"ros__parameters": {"answer_wait_periods": 2.0, "duration_s": 99.0}},
                            "rotor_controller": {"ros__parameters": {"qos_depth": 3}}})
    opts = cli_run.config_node_options(cfg)
    assert opts == {"rotor_sim": {"answer_wait_periods": 2.0, "duration_s": 99.0},
                    "rotor_controller": {"qos_depth": 3}}
    merged = cli_run.merged_node_options(opts, cli_run.node_options(tmp_path, 5.0, False, 1.0, 0.0))
    path = write_params_file(tmp_path / "params.yaml", TwinParams(), merged, "test")
    doc = yaml.safe_load(path.read_text())
    assert doc["rotor_sim"]["ros__parameters"]["answer_wait_periods"] == 2.0
    assert doc["rotor_sim"]["ros__parameters"]["duration_s"] == 5.0  # --duration, not the file's 99
    assert doc["rotor_controller"]["ros__parameters"]["qos_depth"] == 3


def test_a_config_section_overrides_what_the_command_chose_but_not_what_it_owns(tmp_path):
    """rotor-twin run's own choices (the monitor's 30 s drain, the simulator's 60 s flush) give way to
    the file's; its flags and the files it reads back do not."""
    cfg = config(tmp_path, {"rotor_monitor": {"ros__parameters": {"drain_s": 8.0, "summary_file": "/elsewhere.json"}},
                            "rotor_sim": {"ros__parameters": {"exit_flush_s": 5.0, "lockstep": False}}})
    merged = cli_run.merged_node_options(cli_run.config_node_options(cfg),
                                         cli_run.node_options(tmp_path, 5.0, True, 1.0, 0.0))
    assert merged["rotor_monitor"]["drain_s"] == 8.0 and merged["rotor_sim"]["exit_flush_s"] == 5.0
    assert merged["rotor_monitor"]["summary_file"] == str(tmp_path / "monitor_summary.json")
    assert merged["rotor_sim"]["lockstep"] is True  # --lockstep
    assert merged["rotor_controller"]["exit_flush_s"] == cli_run.DRAIN_S  # no section: the command's choice


@pytest.mark.parametrize("nodes,needle", [
    ({"rotor_simulator": {"ros__parameters": {}}},
     "section 'rotor_simulator': expected /** (twin parameters) or a node name (rotor_controller, rotor_monitor, "
     "rotor_sim)"),
    ({"rotor_sim": {"answer_wait_periods": 2.0}}, "section 'rotor_sim': expected a 'ros__parameters' mapping"),
    ({"rotor_sim": 3}, "section 'rotor_sim': expected a 'ros__parameters' mapping"),
])
def test_a_bad_section_is_refused_by_name(tmp_path, nodes, needle):
    with pytest.raises(ParameterError) as err:
        cli_run.config_node_options(config(tmp_path, nodes))
    assert needle in str(err.value)


@pytest.mark.parametrize("unbounded", [False, True])
def test_a_run_whose_motion_went_unbounded_is_not_ok(tmp_path, unbounded):
    """Every node exited 0, yet a rotor that ran away is never summarised as ok (exit code 1)."""
    import json
    import subprocess
    import sys

    from rotor_monitor.launch.supervisor import NodeProcess

    (tmp_path / "sim_stats.json").write_text(json.dumps({"ticks": 10, "unbounded": unbounded}))
    nodes = {}
    for name in ("rotor_controller", "rotor_monitor", "rotor_sim"):
        proc = subprocess.Popen([sys.executable, "-c", "pass"])
        proc.wait()
        nodes[name] = NodeProcess(name, [], tmp_path / f"{name}.log", proc)
    s = run_summary.collect(tmp_path, nodes, 1.0, [], True, 1.0, record=False)
    assert s["ok"] is (not unbounded)
    assert s["not_ok_because"] == (["the motion went unbounded"] if unbounded else [])


@pytest.mark.parametrize(("monitor", "needle"), [
    (None, "the monitor did not finish"),  # killed: no summary, the bag unfinished
    ({"recording": {"topics": {**{t: {"last_k": 10} for t in run_summary.SIMULATOR_TOPICS},
                               DISPLACEMENT: {"last_k": 7}}}},
     f"{DISPLACEMENT} ends at sample 7, the simulator published up to 10"),
    ({"recording": {"topics": {t: {"last_k": 10} for t in run_summary.SIMULATOR_TOPICS}}}, None),
])
def test_a_recorded_run_is_ok_only_with_the_whole_run_in_its_bag(tmp_path, monitor, needle):
    import json
    import subprocess
    import sys

    from rotor_monitor.launch.supervisor import NodeProcess

    (tmp_path / "sim_stats.json").write_text(json.dumps({"ticks": 10, "unbounded": False}))
    if monitor is not None:
        (tmp_path / "monitor_summary.json").write_text(json.dumps(monitor))
    nodes = {}
    for name in ("rotor_controller", "rotor_monitor", "rotor_sim"):
        proc = subprocess.Popen([sys.executable, "-c", "pass"])
        proc.wait()
        nodes[name] = NodeProcess(name, [], tmp_path / f"{name}.log", proc)
    s = run_summary.collect(tmp_path, nodes, 1.0, [], True, 1.0)
    assert s["ok"] is (needle is None)
    assert needle is None or needle in "; ".join(s["not_ok_because"])


def test_a_config_node_section_with_an_unknown_option_is_refused_before_any_process_starts(tmp_path):
    from rotor_monitor.launch.params_file import write_params_file
    from rotor_sim.model.params import ParameterError, TwinParams

    cfg = write_params_file(tmp_path / "c.yaml", TwinParams(), {"rotor_sim": {"lockstep": True, "stall": 3.0}})
    with pytest.raises(ParameterError) as err:
        cli_run.config_node_options(cfg)
    assert "section 'rotor_sim'" in str(err.value) and "stall (did you mean stall_s?)" in str(err.value)

"""Bad input over ROS: NaN currents, a wrong number of currents and out-of-range or
destabilising parameter sets are each refused with a logged reason; every node stays up."""

from __future__ import annotations

import math

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rotor_sim.model.presets import preset
from rotor_sim.ros.messages import POLE_NAMES, currents_msg
from rotor_sim.ros.topics import COIL_CURRENTS, DIAGNOSTICS
from sensor_msgs.msg import JointState
from support.ros_harness import CONTROLLER, SIM

pytestmark = pytest.mark.ros


def set_param(rec, node: str, name: str, value):
    """Call ``/<node>/set_parameters`` from the recorder; returns the SetParametersResult."""
    cli = rec.node.create_client(SetParameters, f"/{node}/set_parameters")
    assert cli.wait_for_service(timeout_sec=20), f"/{node}/set_parameters not available"
    if isinstance(value, float):
        pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    elif isinstance(value, str):
        pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    else:
        pv = ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=value)
    fut = cli.call_async(SetParameters.Request(parameters=[Parameter(name=name, value=pv)]))
    assert rec.wait_for(lambda r: fut.done(), 20), f"no answer from /{node}/set_parameters"
    rec.node.destroy_client(cli)
    return fut.result().results[0]


def diag_value(rec, hw: str, key: str):
    vals = [kv.value for a in rec.get(DIAGNOSTICS) for s in a.status if s.hardware_id == hw
            for kv in s.values if kv.key == key]
    return vals[-1] if vals else None


def test_bad_messages_and_parameters_are_refused_and_nodes_stay_up(ros):
    p = preset("pd").replace(rotor={"spin_speed_rad_s": 150.0})
    params = ros.nodes.params(p, {})
    rec = ros.recorder({DIAGNOSTICS: DiagnosticArray, COIL_CURRENTS: JointState})
    ros.nodes.start(CONTROLLER, params)
    ros.nodes.start(SIM, params)
    assert rec.wait_for(lambda r: len(r.get(COIL_CURRENTS)) > 500, 30), ros.nodes.log(SIM)

    # bad messages on /amb/coil_currents, from a third publisher
    pub = rec.node.create_publisher(JointState, COIL_CURRENTS, 10)
    stamp = rec.node.get_clock().now().to_msg()
    nan = currents_msg(stamp, [math.nan, 1.0, 1.0, 1.0])
    short = JointState(name=list(POLE_NAMES[:3]), effort=[1.0, 1.0, 1.0])
    short.header.stamp = stamp
    for _ in range(5):
        pub.publish(nan)
        pub.publish(short)
    assert rec.wait_for(lambda r: int(diag_value(r, "rotor_sim", "dropped_messages") or 0) >= 10, 10)
    assert rec.wait_for(lambda r: "must be finite" in ros.nodes.log(SIM), 5), ros.nodes.log(SIM)
    assert rec.wait_for(lambda r: "expected 4 currents" in ros.nodes.log(SIM), 5), ros.nodes.log(SIM)

    # parameters: out of range, wrong type, destabilising, read-only, unknown choice
    r = set_param(rec, "rotor_sim", "rotor.spin_speed_rad_s", -5.0)
    assert not r.successful and "spin_speed_rad_s" in r.reason
    r = set_param(rec, "rotor_sim", "rotor.eccentricity_m", "a lot")
    assert not r.successful
    r = set_param(rec, "rotor_sim", "failsafe", "explode")
    assert not r.successful and "coils_off" in r.reason  # the reason lists what is accepted
    r = set_param(rec, "rotor_sim", "rotor.mass_kg", 5.0)
    assert not r.successful and "cannot change while running" in r.reason
    r = set_param(rec, "rotor_controller", "controller.kd_as_per_m", -50.0)
    assert not r.successful and "unstable" in r.reason
    r = set_param(rec, "rotor_controller", "controller.kp_a_per_m", -1e5)
    assert not r.successful and "unstable" in r.reason and "kp_a_per_m" in r.reason
    # a good change is accepted and live
    r = set_param(rec, "rotor_sim", "rotor.spin_speed_rad_s", 160.0)
    assert r.successful, r.reason
    r = set_param(rec, "rotor_controller", "controller.kd_as_per_m", 4.0)
    assert r.successful, r.reason
    # a motor's field current, live: a pull the bearing holds is taken, one that overcomes it is refused
    r = set_param(rec, "rotor_sim", "motor.field_current_a", 2.0)
    assert r.successful, r.reason
    r = set_param(rec, "rotor_sim", "motor.field_current_a", 60.0)
    assert not r.successful and "field_current_a" in r.reason, r.reason
    r = set_param(rec, "rotor_sim", "motor.field_current_a", -1.0)
    assert not r.successful and "field_current_a" in r.reason, r.reason

    n = len(rec.get(COIL_CURRENTS))
    assert rec.wait_for(lambda r: len(r.get(COIL_CURRENTS)) > n + 500, 20), "loop stopped"
    assert all(n.returncode is None for n in ros.nodes), "a node died:" + ros.nodes.logs()

"""Property-based, on the real nodes: every parameter a user can set at run time (``ros2 param
set``), given random and hostile values, is either applied or refused with a reason naming it,
and the node keeps working.  The nodes are built in this process (no spinning is needed: rclpy
runs the set-parameters callback inside ``set_parameters``) on an isolated domain."""

from __future__ import annotations

import math

import pytest
import rclpy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.exceptions import InvalidParameterTypeException, ParameterException
from rclpy.parameter import Parameter
from support.ros_harness import fresh_domain_id

pytestmark = pytest.mark.ros

values = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(min_value=-2**63, max_value=2**63 - 1),
    st.booleans(), st.text(max_size=10), st.lists(st.floats(allow_nan=True), max_size=3),
    st.sampled_from(["pd", "off", "bias_only", "hold", "coils_off", "measured", "filtered_derivative", ""]),
)


@pytest.fixture(scope="module")
def nodes():
    rclpy.init(domain_id=fresh_domain_id())
    from rotor_controller.controller_node import ControllerNode
    from rotor_monitor.monitor_node import MonitorNode
    from rotor_sim.sim_node import SimNode

    made = {"sim": SimNode(), "controller": ControllerNode(), "monitor": MonitorNode()}
    try:
        yield made
    finally:
        for n in made.values():
            n.destroy_node()
        rclpy.try_shutdown()


def names(node) -> list[str]:
    """Every parameter the node declares itself: the twin set and its options (rclpy's own
    ``use_sim_time`` keeps rclpy's check)."""
    return sorted(n for n in node._parameters if n != "use_sim_time")


def set_one(node, name: str, value):
    """``ros2 param set`` in-process: (successful, reason); rclpy's own type check counts as a refusal."""
    try:
        prm = Parameter(name, value=value)
    except (TypeError, ValueError):
        return False, f"{name}: not a parameter value"  # the client cannot even send it
    try:
        res = node.set_parameters([prm])[0]
    except (InvalidParameterTypeException, ParameterException) as exc:
        return False, f"{name}: {exc}"
    return res.successful, res.reason


@pytest.mark.parametrize("kind", ["sim", "controller", "monitor"])
def test_any_value_is_applied_or_refused_by_name_and_the_node_keeps_working(nodes, kind):
    node = nodes[kind]
    params = names(node)

    @settings(max_examples=300, deadline=None, suppress_health_check=list(HealthCheck))
    @given(name=st.sampled_from(params), value=values)
    def check(name, value):
        before = node.get_parameter(name).value
        ok, reason = set_one(node, name, value)
        if ok:
            now = node.get_parameter(name).value
            assert not (isinstance(now, float) and not math.isfinite(now)), (name, now)
            back = node.set_parameters([Parameter(name, value=before)])[0]  # so the next example starts clean
            assert back.successful, (name, value, "could not be set back:", back.reason)
        else:
            assert name in reason, (name, value, reason)
            assert node.get_parameter(name).value == before  # a refused change leaves the value alone

    check()
    if kind == "sim":  # still integrates and publishes after the barrage
        node.engine.tick(node.engine.bias_currents)
        node.publish_sample()
        assert all(math.isfinite(v) for v in node.engine.state)
    if kind == "controller":
        assert node.params.controller.mode in ("off", "bias_only", "pd")


def test_an_integer_for_a_double_is_taken_and_a_string_is_refused_by_name(nodes):
    sim = nodes["sim"]
    ok, _ = set_one(sim, "rotor.spin_speed_rad_s", 400)  # what `ros2 param set ... 400` sends
    assert ok, _
    assert sim.params.rotor.spin_speed_rad_s == 400.0 and isinstance(sim.params.rotor.spin_speed_rad_s, float)
    ok, reason = set_one(sim, "rotor.spin_speed_rad_s", "fast")
    assert not ok and reason.startswith("rotor.spin_speed_rad_s: expected a number")
    ok, reason = set_one(sim, "rotor.mass_kg", 3.0)
    assert not ok and "rotor.mass_kg: cannot change while running" in reason

"""Property-based: the parameter loader and the node-option checks take any hostile value
(NaN, ±inf, huge, wrong types, wrong shapes) without crashing, and every refusal names the
field it refuses."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st
from rotor_sim.model.params import SECTIONS, ParameterError, TwinParams, field_specs, from_dict

FIELDS = [(s, f.name) for s, f in field_specs()]

hostile = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True), st.integers(min_value=-10**30, max_value=10**30),
    st.booleans(), st.none(), st.text(max_size=8), st.lists(st.floats(), max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
    st.sampled_from(["pd", "off", "bias_only", "exact", "maclaurin3", "hold", ""]),
)


#: the cross-field checks of TwinParams: refused field -> the fields of its relation
CROSS = {
    "rotor.stiffness_asymmetry_n_per_m": {"rotor.stiffness_asymmetry_n_per_m", "rotor.stiffness_n_per_m"},
    "rotor.cubic_stiffness_asymmetry_n_per_m3": {"rotor.cubic_stiffness_asymmetry_n_per_m3",
                                                 "rotor.cubic_stiffness_n_per_m3"},
    "numerics.step_s": {"numerics.step_s", "controller.rate_hz"},
}


@settings(max_examples=400, deadline=None)
@given(changes=st.lists(st.tuples(st.sampled_from(FIELDS), hostile), min_size=1, max_size=4))
def test_loader_refuses_with_the_field_name_or_accepts_a_valid_set(changes):
    data: dict = {}
    for (sec, name), value in changes:
        data.setdefault(sec, {})[name] = value
    try:
        p = from_dict(data)
    except ParameterError as exc:
        msg = str(exc)
        changed = {f"{s}.{n}" for (s, n), _ in changes}
        head = msg.split(":", 1)[0]
        # a field's own refusal names it; a cross-field one names the field it refuses, and one of
        # the fields of that relation was changed
        assert head in changed or changed & CROSS.get(head, set()), msg
        return
    assert isinstance(p, TwinParams)
    for v in p.flat().values():  # whatever was accepted is finite and typed
        assert not (isinstance(v, float) and not math.isfinite(v))


@settings(max_examples=200, deadline=None)
@given(sec=st.one_of(st.sampled_from(list(SECTIONS)), st.text(max_size=6)),
       key=st.text(max_size=12), value=hostile)
def test_unknown_keys_and_sections_are_named(sec, key, value):
    try:
        from_dict({sec: {key: value}})
    except ParameterError as exc:
        assert (sec in str(exc)) or (key in str(exc))
    else:
        assert sec in SECTIONS and key in {f.name for s, f in field_specs() if s == sec}


@settings(max_examples=200, deadline=None)
@given(doc=st.one_of(hostile, st.dictionaries(st.text(max_size=5), hostile, max_size=3)))
def test_whole_document_of_any_shape(doc):
    try:
        from_dict(doc)
    except ParameterError:
        pass


@settings(max_examples=300, deadline=None)
@given(effort=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), max_size=8),
       names=st.sampled_from([None, "right", "wrong"]))
def test_coil_current_messages_of_any_content(effort, names):
    from rotor_sim.ros.messages import POLE_NAMES, currents_from_msg
    from rotor_sim.ros.topics import COIL_CURRENTS
    from sensor_msgs.msg import JointState

    msg = JointState(effort=effort)
    if names == "right":
        msg.name = list(POLE_NAMES)[: len(effort)] if len(effort) != 4 else list(POLE_NAMES)
    elif names == "wrong":
        msg.name = ["a"] * len(effort)
    try:
        got = currents_from_msg(msg)
    except ValueError as exc:
        assert COIL_CURRENTS in str(exc)
        return
    assert len(got) == 4 and all(math.isfinite(c) for c in got)


@settings(max_examples=300, deadline=None)
@given(value=hostile)
def test_node_options_check_any_value(value):
    from rotor_sim.sim_node import OPTIONS

    for o in OPTIONS:
        reason = o.check(value)
        assert reason is None or o.name in reason

"""Fuzzing live parameter sets (hypothesis; settings in fuzz_helpers): in-process controller and
plant nodes, random sets of 1..3 live parameters through ``set_parameters_atomically`` (what the
parameter services call).

Values: in range, out of range, not finite, of another type (an int for a string, a string for a
number, lists), huge integers. Properties: no exception leaves the call (rclpy's parameter
service would pass it up and end the node); a refused set has a one-line reason naming a
parameter (of the set, or one checked with it; or its core field: ``rs_ohm`` for ``motor.rs_ohm``, ``values`` for
``reference.values_rpm``) and leaves every value, the configuration and the hosted controller or plant
as they were; an accepted set is what the node now holds.

``fo_method: gl`` is left out: its synchronous stability check takes minutes (issue 14 item 2,
"parameter validation never blocks the loop", has its own test).
"""
from __future__ import annotations

import math

import pytest
from hypothesis import assume, event, given, note, strategies as st

from fuzz_helpers import fuzz
from ifoadrc_ros.controller_params import CONTROLLER_SPECS
from ifoadrc_ros.plant_params import PLANT_SPECS

pytest.importorskip("rclpy")

ANY = (st.none() | st.booleans() | st.integers(-2**63, 2**63 - 1) | st.integers()
       | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=6)
       | st.lists(st.floats(allow_nan=True), max_size=3) | st.lists(st.text(max_size=3), min_size=1, max_size=3))


def _value(spec):
    """Values for one parameter: mostly of its type (in and out of range), sometimes anything."""
    kind = spec.kind
    if kind == "float":
        lo = spec.lo if spec.lo is not None else -1e6
        hi = spec.hi if spec.hi is not None else 1e6
        own = (st.floats(lo, hi) | st.sampled_from([lo, hi, spec.default, 0.0, -1.0, lo * 0.5, hi * 2.0])
               | st.floats(allow_nan=True, allow_infinity=True))
    elif kind == "int":
        lo = spec.lo if spec.lo is not None else -10**6
        hi = spec.hi if spec.hi is not None else 10**6
        own = st.integers(int(lo), int(hi)) | st.sampled_from([int(lo) - 1, int(hi) + 1, spec.default])
    elif kind == "str":
        own = st.sampled_from(spec.choices) if spec.choices else st.text(max_size=8)
        if spec.choices:
            own = own.filter(lambda c: c != "gl") | st.text(max_size=5)
    elif kind == "bool":
        own = st.booleans()
    elif kind == "float[]":
        own = st.lists(st.floats(-1e4, 1e4) | st.floats(allow_nan=True, allow_infinity=True), min_size=1, max_size=4)
    else:
        own = st.lists(st.text(max_size=5), min_size=1, max_size=3)
    return st.integers(0, 9).flatmap(lambda i: ANY if i == 0 else own)  # one in ten: anything at all


@st.composite
def parameter_sets(draw, specs):
    from rclpy.parameter import Parameter

    live = [s for s in specs if not s.read_only]
    chosen = draw(st.lists(st.sampled_from(live), min_size=1, max_size=3, unique_by=lambda s: s.name))
    out = []
    for spec in chosen:
        value = draw(_value(spec))
        try:
            out.append(Parameter(spec.name, value=value))
        except (TypeError, ValueError):  # rclpy cannot even express it (mixed lists, None...): client side
            assume(False)
    return out


def _same(a, b) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b


#: refusals of rclpy itself, before the node's callback (type mismatch, a NOT_SET value)
RCLPY_REASONS = ("Wrong parameter type", "Static parameter cannot be undeclared")


def _check_set(node, params, state) -> None:
    names = [p.name for p in params]
    note(f"set: {[(p.name, p.value) for p in params]}")
    before = {n: node.get_parameter(n).value for n in node._specs}
    held = dict(node._values)
    old_state = state(node)
    res = node.set_parameters_atomically(params)  # must not raise
    event("accepted" if res.successful else "refused by rclpy" if res.reason.startswith(RCLPY_REASONS) else
          "refused by the node")
    if res.successful:
        for p in params:
            if p.name == "fault.clear":  # an action: the node clears the fault and sets it back to false
                continue
            assert _same(node._values[p.name], float(p.value) if isinstance(p.value, int) and
                         node._specs[p.name].kind == "float" else p.value), p.name
        return
    assert isinstance(res.reason, str) and res.reason and "\n" not in res.reason, res.reason
    assert "Traceback" not in res.reason
    # the set's parameters, or one it is checked together with (gamma=0.01 accepted under io, then refused for fo)
    assert any(n.rsplit(".", 1)[-1].split("_")[0] in res.reason for n in list(names) + list(node._specs)) or "stability" in res.reason or res.reason in RCLPY_REASONS \
        or res.reason.startswith(RCLPY_REASONS), res.reason
    after = {n: node.get_parameter(n).value for n in node._specs}
    assert all(_same(before[n], after[n]) for n in before), [n for n in before if not _same(before[n], after[n])]
    assert all(_same(held[n], node._values[n]) for n in held)
    assert state(node) == old_state


@pytest.fixture
def controller(rclpy_ready):
    from rclpy.task import Future

    from ifoadrc_ros.controller import ControllerNode

    node = ControllerNode(Future())
    yield node
    node.destroy_node()


@pytest.fixture
def plant(rclpy_ready):
    from rclpy.task import Future

    from ifoadrc_ros.plant import PlantNode

    node = PlantNode(Future())
    yield node
    node.destroy_node()


def _controller_state(node):
    return node._config, node._ref, node.host.label


def _plant_state(node):
    m = node.host.model
    return m.params, m.sensors, m.load_torque_at(m.t_s), dict(node.timing._pending)


@fuzz(150)
@given(parameter_sets(CONTROLLER_SPECS))
def test_a_controller_parameter_set_is_applied_or_refused_leaving_the_old_values(controller, params):
    _check_set(controller, params, _controller_state)


@fuzz(150)
@given(parameter_sets(PLANT_SPECS))
def test_a_plant_parameter_set_is_applied_or_refused_leaving_the_old_values(plant, params):
    _check_set(plant, params, _plant_state)


def test_found_by_fuzzing_lti_disturbance_on_a_pmsm_plant_is_refused(plant):
    """``lti.disturbance`` set live on a PMSM plant raised out of the post-set callback (the PMSM has
    no such input): through the parameter service it would end the node. Now refused in one line."""
    from rclpy.parameter import Parameter

    res = plant.set_parameters_atomically([Parameter("lti.disturbance", value=0.5)])
    assert not res.successful and res.reason.startswith("lti.disturbance is not allowed: it applies to plant=lti")
    assert plant.get_parameter("lti.disturbance").value == 0.0
    assert plant.set_parameters_atomically([Parameter("load_torque_N_m", value=0.1)]).successful

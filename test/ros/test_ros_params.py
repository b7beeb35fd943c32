"""Parameters of the nodes: descriptors, defaults = the paper's configurations, the single
validating callback (in-process nodes, no second process), the shipped parameter files."""
from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("rclpy")

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("alg", ["io", "fo", "ifo"])
def test_default_parameters_are_section6(alg):
    from ifoadrc_core.presets import section6_servo_config

    from ifoadrc_ros.controller_params import CONTROLLER_SPECS, servo_config

    v = {s.name: s.default for s in CONTROLLER_SPECS} | {"algorithm": alg}
    assert servo_config(v) == section6_servo_config(alg)
    v["gain_scale"] = 1.4
    assert servo_config(v) == section6_servo_config(alg, 1.4)


def test_specs_are_complete():
    from ifoadrc_ros.parameters import check_value
    from ifoadrc_ros.controller_params import CONTROLLER_SPECS
    from ifoadrc_ros.plant_params import PLANT_SPECS

    for specs in (CONTROLLER_SPECS, PLANT_SPECS):
        names = [s.name for s in specs]
        assert len(names) == len(set(names))
        for s in specs:
            assert s.description and check_value(s, s.default) is None, s.name
    need = {"algorithm", "io.kp", "io.kd", "fo.kp", "ifo.kp", "gain_scale", "omega_o", "gamma", "b0", "fo_method",
            "fo_order", "current_loop.bandwidth_rad_s", "current_loop.current_limit_A"}
    assert need <= {s.name for s in CONTROLLER_SPECS}
    ro = {s.name for s in CONTROLLER_SPECS if s.read_only}
    assert {"rate_hz", "plant", "motor.rs_ohm"} <= ro and not (need & ro)
    assert {"load_torque_N_m", "sensors.seed", "motor.j_kg_m2"} <= {s.name for s in PLANT_SPECS if not s.read_only}


def test_controller_callback_validates_the_whole_set(rclpy_ready):
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from ifoadrc_ros.controller import ControllerNode

    node = ControllerNode(Future())
    try:
        d = node.describe_parameter("gain_scale")
        assert d.floating_point_range[0].from_value == 0.01 and "K of Section VI" in d.description
        assert node.describe_parameter("rate_hz").read_only
        assert "one of: io, fo, ifo" in node.describe_parameter("algorithm").additional_constraints
        res = node.set_parameters_atomically([Parameter("algorithm", value="fo"), Parameter("gain_scale", value=50.0)])
        assert not res.successful and "discrete-time closed-loop stability" in res.reason
        assert node.get_parameter("algorithm").value == "ifo" and node.get_parameter("gain_scale").value == 1.0
        res = node.set_parameters_atomically([Parameter("fo_order", value=40)])
        assert not res.successful and "fo_order" in res.reason
        res = node.set_parameters_atomically([Parameter("reference.times_s", value=[0.0, 0.1]),
                                              Parameter("reference.values_rpm", value=[1.0])])
        assert not res.successful and "times_s" in res.reason
        res = node.set_parameters_atomically([Parameter("reference.values_rpm", value=[3500.0])])
        assert not res.successful and "rated speed" in res.reason
        assert node.set_parameters_atomically([Parameter("algorithm", value="io")]).successful
        assert node.host.servo._pending["kp"] == pytest.approx(2314.69)  # handed over at the step boundary
    finally:
        node.destroy_node()


def test_lti_controller_takes_live_changes(rclpy_ready):
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from ifoadrc_ros.controller import ControllerNode

    node = ControllerNode(Future(), parameter_overrides=[Parameter("plant", value="lti"),
                                                        Parameter("rate_hz", value=8000.0)])
    try:
        assert node.host.ctrl.config.eso.b0 == 383.635  # b0 = 0 -> the nominal LTI b
        assert node.set_parameters_atomically([Parameter("gain_scale", value=1.2)]).successful
        assert node.host.ctrl._pending[0].kp == pytest.approx(1.2 * 750.0)
        res = node.set_parameters_atomically([Parameter("omega_o", value=20000.0)])
        assert not res.successful and "stability" in res.reason, res.reason
    finally:
        node.destroy_node()


def test_plant_rejects_invalid_motor_and_keeps_old(rclpy_ready):
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from ifoadrc_ros.plant import PlantNode

    node = PlantNode(Future())
    try:
        res = node.set_parameters_atomically([Parameter("motor.rs_ohm", value=0.0)])
        assert not res.successful and "rs_ohm" in res.reason
        assert node.get_parameter("motor.rs_ohm").value == 11.6
        assert node.set_parameters_atomically([Parameter("load_torque_N_m", value=0.2)]).successful
        assert node.host.model.load_torque_at(0.0) == 0.2  # not waiting for a command: applied at once
    finally:
        node.destroy_node()


def test_motor_file_sets_the_motor_defaults(rclpy_ready, tmp_path):
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from ifoadrc_ros.plant import PlantNode

    f = tmp_path / "motor.yaml"
    f.write_text((ROOT / "config" / "motor_60st_m00630c.yaml").read_text().replace("rs_ohm: 11.6", "rs_ohm: 12.5"))
    node = PlantNode(Future(), parameter_overrides=[Parameter("motor_file", value=str(f))])
    try:
        assert node.get_parameter("motor.rs_ohm").value == 12.5
        assert node.host.model.params.rs_ohm == 12.5
    finally:
        node.destroy_node()


@pytest.mark.parametrize("path", sorted((ROOT / "config").glob("servo_*.yaml")), ids=lambda p: p.name)
def test_shipped_parameter_files_name_declared_parameters(path):
    from rclpy.parameter import parameter_dict_from_yaml_file

    from ifoadrc_ros.parameters import MOTOR_FILE
    from ifoadrc_ros.controller_params import CONTROLLER_SPECS
    from ifoadrc_ros.plant_params import PLANT_SPECS

    declared = {"controller": {s.name for s in CONTROLLER_SPECS} | {MOTOR_FILE.name},
                "plant": {s.name for s in PLANT_SPECS} | {MOTOR_FILE.name}}
    for node, specs in declared.items():
        params = parameter_dict_from_yaml_file(str(path), target_nodes=[f"/**/{node}"])
        assert params, f"{path.name} has no section for {node}"
        unknown = set(params) - specs
        assert not unknown, f"{path.name}: {sorted(unknown)} are not parameters of {node}"


def test_spec_constraints_reach_descriptor_help_and_table():
    """A spec's ``constraints`` text becomes ``additional_constraints`` (after the choices), and is
    shown in ``--help`` and in the Markdown table; gamma states the m-1 < n*gamma < m rule."""
    from ifoadrc_ros._node_parameters import descriptor
    from ifoadrc_ros.controller_params import CONTROLLER_SPECS
    from ifoadrc_ros.parameters import Spec, by_name, help_text, markdown_table

    s = Spec("x", "a", "a choice", choices=("a", "b"), constraints="b only on Sundays")
    assert descriptor(s).additional_constraints == "one of: a, b; b only on Sundays"
    assert descriptor(Spec("y", 1.0, "plain", lo=0.0, hi=2.0)).additional_constraints == ""
    gamma = by_name(CONTROLLER_SPECS)["gamma"]
    d = descriptor(gamma)
    assert "m-1 < n*gamma < m" in d.additional_constraints and "0.5 < gamma < 1" in d.additional_constraints
    assert "2/3 < gamma < 1" in d.additional_constraints
    assert d.floating_point_range[0].from_value == 0.01 and d.floating_point_range[0].to_value == 0.99
    assert gamma.constraints in help_text("controller", "", CONTROLLER_SPECS)
    row = next(r for r in markdown_table(CONTROLLER_SPECS).splitlines() if r.startswith("| `gamma`"))
    assert "0.01 .. 0.99; admitted: m-1 < n*gamma < m" in row


def test_rclpy_own_parameters_pass_the_validating_callback(rclpy_ready):
    """use_sim_time and the other parameters rclpy declares itself pass the node's callback and are
    left to rclpy (which refuses its read-only start_type_description_service itself), alone and
    together with a table parameter; the table is still checked."""
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from ifoadrc_ros.controller import ControllerNode
    from ifoadrc_ros.parameters import candidate
    from ifoadrc_ros.plant import PlantNode

    cand, reason = candidate({}, {}, [Parameter("use_sim_time", value=False)])
    assert reason is None and cand == {}
    for cls in (ControllerNode, PlantNode):
        node = cls(Future())
        try:
            assert node.set_parameters_atomically([Parameter("use_sim_time", value=False)]).successful
            res = node.set_parameters_atomically([Parameter("start_type_description_service", value=True)])
            assert not res.successful and "read-only" in res.reason  # rclpy's own answer, not ours
            key = "gain_scale" if cls is ControllerNode else "load_torque_N_m"
            res = node.set_parameters_atomically([Parameter("use_sim_time", value=False), Parameter(key, value=1.2)])
            assert res.successful, res.reason
            assert node.get_parameter(key).value == 1.2
            res = node.set_parameters_atomically([Parameter("use_sim_time", value=False), Parameter(key, value=-1e9)])
            assert not res.successful and key in res.reason
        finally:
            node.destroy_node()


def test_param_get_prints_like_ros2_param_get_and_set_matches_the_declared_type():
    """``ros2 param get``'s labels; YAML's guess matched to the declared type where only the
    spelling differs (an integer or YAML 1.1 text ``1e308`` for a double), else left for the refusal."""
    from rcl_interfaces.msg import ParameterType as T
    from rcl_interfaces.msg import ParameterValue
    from rclpy.parameter import get_parameter_value

    from ifoadrc_ros.param import _as_declared, get_text

    assert get_text(ParameterValue(type=T.PARAMETER_STRING, string_value="ifo")) == "String value is: ifo"
    assert get_text(ParameterValue(type=T.PARAMETER_DOUBLE, double_value=700.0)) == "Double value is: 700.0"
    assert get_text(ParameterValue(type=T.PARAMETER_INTEGER, integer_value=7)) == "Integer value is: 7"
    assert get_text(ParameterValue(type=T.PARAMETER_BOOL, bool_value=True)) == "Boolean value is: True"
    assert get_text(ParameterValue(type=T.PARAMETER_DOUBLE_ARRAY, double_array_value=[0.0, 26.08])) == \
        "Double values are: [0.0, 26.08]"
    assert get_text(ParameterValue(type=T.PARAMETER_STRING_ARRAY, string_array_value=["a", "b"])) == \
        "String values are: ['a', 'b']"
    assert get_text(ParameterValue(type=T.PARAMETER_DOUBLE, double_value=1.5), hide_type=True) == "1.5"
    assert get_text(ParameterValue()) == "Parameter not set."
    big = _as_declared(get_parameter_value("1e308"), T.PARAMETER_DOUBLE)  # YAML 1.1: a string
    assert big.type == T.PARAMETER_DOUBLE and big.double_value == 1e308
    assert _as_declared(get_parameter_value("2000"), T.PARAMETER_DOUBLE).double_value == 2000.0
    assert _as_declared(get_parameter_value("[1, 2]"), T.PARAMETER_DOUBLE_ARRAY).type == T.PARAMETER_DOUBLE_ARRAY
    assert _as_declared(get_parameter_value("abc"), T.PARAMETER_DOUBLE).type == T.PARAMETER_STRING
    assert _as_declared(get_parameter_value("1.5"), T.PARAMETER_INTEGER).type == T.PARAMETER_DOUBLE


def test_cli_sets_use_sim_time_and_describes_gamma_over_dds(ros_procs):
    """``ifoadrc param set NODE use_sim_time false`` succeeds on running plant and controller
    processes (isolated domain); the gamma descriptor served over DDS states the admitted set."""
    import subprocess
    import sys

    from ros_helpers import node_cmd, wait_for_node

    from ifoadrc_ros.param import ParamClient

    ros_procs.start("controller", node_cmd("controller"))
    ros_procs.start("plant", node_cmd("plant", "-p", "hold_at_s:=0.0"))  # held: no CPU spent on the loop
    wait_for_node("/controller")
    r = subprocess.run([sys.executable, "-m", "ifoadrc_ros.cli", "param", "set", "/controller", "use_sim_time",
                        "false"], capture_output=True, text=True, timeout=20)
    assert r.returncode == 0 and "Set parameter successful" in r.stdout, r.stderr
    wait_for_node("/plant")
    with ParamClient(timeout_s=10.0) as pc:
        assert pc.set("/plant", {"use_sim_time": False}) == (True, "")  # what the CLI sends
        (d,) = pc.describe("/controller", ["gamma"])
        assert "m-1 < n*gamma < m" in d.additional_constraints and "0.5 < gamma < 1" in d.additional_constraints
        assert pc.get("/controller", ["use_sim_time"])["use_sim_time"] is False
        assert pc.get("/plant", ["use_sim_time"])["use_sim_time"] is False
    _cli_matches_ros2_param()


def _cli_matches_ros2_param() -> None:
    """``ifoadrc param get|set`` against the running controller: ros2cli's output lines; a number
    for a double is taken whatever YAML guessed, another type is refused naming both types (the CLI
    itself for three cases, its client for the rest: each CLI call starts rclpy, ~2 s here)."""
    from cli_helpers import run_cli

    from ifoadrc_ros.controller_params import CONTROLLER_SPECS
    from ifoadrc_ros.param import ParamClient, get_text
    from ifoadrc_ros.parameters import by_name

    def cli(*args: str):
        return run_cli(["param", "--timeout", "10", *args], ROOT)

    r = cli("get", "/controller", "algorithm")
    assert (r.returncode, r.stdout) == (0, "String value is: ifo\n"), r.stderr
    r = cli("set", "/controller", "omega_o", "1e3")
    assert (r.returncode, r.stdout) == (0, "Set parameter successful\n"), r.stderr
    r = cli("set", "/controller", "omega_o", "abc")
    assert r.returncode == 1 and r.stderr == ("Setting parameter failed: omega_o is a double parameter; 'abc' is a "
                                              "string (write a number, e.g. 700 or 1.5e3)\n"), r.stderr
    with ParamClient(timeout_s=10.0) as pc:
        text = lambda name, hide=False: get_text(pc.get_values("/controller", [name])[0], hide)
        assert text("omega_o") == "Double value is: 1000.0"
        assert text("fo_order", hide=True) == str(by_name(CONTROLLER_SPECS)["fo_order"].default)
        assert pc.set("/controller", {"omega_o": "800"}) == (True, "") and text("omega_o") == "Double value is: 800.0"
        ok, reason = pc.set("/controller", {"omega_o": "1e308"})  # a number (YAML 1.1 reads text): out of range
        assert not ok and "out of range" in reason and "1e+308" in reason, reason
        ok, reason = pc.set("/controller", {"fo_order": "4.5"})
        assert not ok and reason.startswith("fo_order is an integer parameter; '4.5' is a double"), reason

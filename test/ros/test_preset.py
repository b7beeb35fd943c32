"""The controller node's ``preset`` (accurate | paper) and the explicit parameters that win over it."""
from __future__ import annotations

import pytest

from ifoadrc_core.presets import (ACCURATE_OBSERVER, PAPER_SECTION5_OBSERVER, PAPER_SECTION6_OBSERVER,
                                  section6_servo_config)
from ifoadrc_ros.controller_params import CONTROLLER_SPECS, controller_config, observer_options, servo_config

DEFAULTS = {s.name: s.default for s in CONTROLLER_SPECS}


def _eso(cfg):
    e = getattr(cfg, "speed_loop", cfg).eso
    return {"method": e.method, "order": e.order, "fractional_options": e.fractional_options,
            "realization": e.realization}


@pytest.mark.parametrize("alg", ["fo", "ifo"])
def test_presets_give_the_core_configurations(alg):
    v = DEFAULTS | {"algorithm": alg}
    assert v["preset"] == "accurate" and servo_config(v) == section6_servo_config(alg)
    assert _eso(servo_config(v)) == ACCURATE_OBSERVER
    paper = servo_config(v | {"preset": "paper"})
    assert paper == section6_servo_config(alg, **PAPER_SECTION6_OBSERVER)
    lti = controller_config(v | {"preset": "paper", "plant": "lti", "rate_hz": 8000.0})
    assert _eso(lti) == PAPER_SECTION5_OBSERVER  # plant=lti: the paper's Section V (IRID 7)


def test_explicit_parameters_win_over_the_preset():
    v = DEFAULTS | {"fo_order": 9}
    assert observer_options(v | {"preset": "paper"}) == {"method": "irid", "order": 9, "realization": "faithful",
                                                         "fractional_options": ()}
    assert observer_options(v) == {**ACCURATE_OBSERVER, "order": 9}
    o = observer_options(DEFAULTS | {"preset": "paper", "fo_method": "oustaloup", "fo_band_high_rad_s": 2e4})
    assert o == {"method": "oustaloup", "order": 5, "realization": "faithful",
                 "fractional_options": (("band", (0.01, 2e4)),)}
    o = observer_options(DEFAULTS | {"fo_method": "irid", "fo_irid_window": 800, "fo_realization": "faithful"})
    assert o == {"method": "irid", "order": 7, "realization": "faithful", "fractional_options": (("window", 800),)}
    with pytest.raises(ValueError, match=r"^fo_band_low_rad_s=20000.0 is out of range: .*< fo_band_high_rad_s"):
        observer_options(DEFAULTS | {"fo_band_low_rad_s": 2e4})


def test_live_preset_switch_keeps_explicit_values(ros_env):
    import rclpy
    from rclpy.parameter import Parameter
    from rclpy.task import Future

    from ifoadrc_ros.controller import ControllerNode

    rclpy.init(args=[])
    try:
        node = ControllerNode(Future(), parameter_overrides=[Parameter("preset", value="paper"),
                                                             Parameter("fo_order", value=7)])
        try:
            assert _eso(node._config) == {**PAPER_SECTION6_OBSERVER, "order": 7}  # start-up: explicit order wins
            assert node.set_parameters_atomically([Parameter("preset", value="accurate")]).successful
            assert _eso(node._config) == {**ACCURATE_OBSERVER, "order": 7}  # live: fo_order stays explicit
            assert node.host.servo._pending["eso"].method == "oustaloup"  # handed to the servo
            assert node.set_parameters_atomically([Parameter("fo_order", value=0)]).successful
            assert _eso(node._config) == ACCURATE_OBSERVER  # 0: follow the preset again
            res = node.set_parameters_atomically([Parameter("fo_band_low_rad_s", value=1e5)])
            assert not res.successful and "fo_band_low_rad_s" in res.reason
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown()


def test_snapshots_older_than_preset_replay_the_observer_they_ran():
    """A bag recorded before ``preset`` existed (fo_method/fo_order given, faithful, discretize's band)."""
    import math

    from ifoadrc_ros.controller_params import snapshot_values

    old = {k: v for k, v in DEFAULTS.items() if not k.startswith("fo_") and k != "preset"}
    got = servo_config(snapshot_values(old | {"fo_method": "irid", "fo_order": 5}))
    assert _eso(got) == PAPER_SECTION6_OBSERVER
    got = _eso(servo_config(snapshot_values(old | {"fo_method": "oustaloup", "fo_order": 7})))
    assert got["realization"] == "faithful" and got["fractional_options"] == (("band", (0.01, 0.8 * math.pi * 8000)),)
    assert servo_config(snapshot_values(DEFAULTS)) == servo_config(DEFAULTS)  # a new snapshot is taken as it is


@pytest.mark.parametrize("name", ["servo_section6.yaml", "servo_section5.yaml", "servo_realtime_1khz.yaml"])
def test_shipped_parameter_files_start_every_algorithm(name, ros_env):
    """Each shipped file's controller section gives a loop the node's stability check accepts, for
    every algorithm (servo_realtime_1khz.yaml needs preset paper: see its comment)."""
    from pathlib import Path

    from rclpy.parameter import parameter_dict_from_yaml_file, parameter_value_to_python

    from ifoadrc_ros.controller_params import stability_reason

    path = Path(__file__).resolve().parents[2] / "config" / name
    raw = parameter_dict_from_yaml_file(str(path), target_nodes=["/**/controller"])
    given = {k: parameter_value_to_python(p.value) for k, p in raw.items()}
    given = {k: list(v) if isinstance(v, (list, tuple)) else v for k, v in given.items()}
    for alg in ("io", "fo", "ifo"):
        v = DEFAULTS | given | {"algorithm": alg}
        assert stability_reason(v, controller_config(v)) is None, (name, alg)
    if name == "servo_realtime_1khz.yaml":  # the reason for its preset: accurate IFO at 1 kHz is unstable
        v = DEFAULTS | given | {"algorithm": "ifo", "preset": "accurate"}
        assert "spectral radius 1.02" in stability_reason(v, controller_config(v))

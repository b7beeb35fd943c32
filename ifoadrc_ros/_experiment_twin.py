"""The in-process twin of a protocol run: the same scenario on ``ifoadrc_core.simulation``.

The twin builds exactly what the nodes build from their parameters: the controller's
configuration from the startup values (``controller_params.controller_config``), the live change at
t = 0 as the node hands it to its host (``servo_changes`` -> ``schedule``), the plant node's
model (PMSM with its motor and sensor parameters, or the Section V LTI plant), and the
protocol's load steps as plant changes at their ticks. A lockstep run on the stack must
therefore give the same trace (to 1e-9) and the same scores.

Free of rclpy: the parameter tables and model builders come from ``controller_params`` and
``plant_params``.
"""
from __future__ import annotations

from typing import Any

from ifoadrc_core.controllers import ADRCServo, SpeedServo
from ifoadrc_core.plants import PMSM, LTIPlant, LTIPlantParams, LTIPlantTick
from ifoadrc_core.simulation import Piecewise, ScheduledChange, simulate

from ifoadrc_ros.protocol import Protocol, RunSpec
from ifoadrc_core.scoring import Run, run_from_trace

from .controller_params import CONTROLLER_SPECS, controller_config, servo_changes
from .parameters import check_value
from .plant_params import PLANT_SPECS, plant_models

__all__ = ["controller_start_values", "plant_start_values", "twin_run", "tick_of", "load_parameter"]


def tick_of(protocol: Protocol, t_s: float) -> int:
    """The plant tick at which an event at ``t_s`` happens (the plant holds at round(t/ts)).

    Parameters
    ----------
    protocol : Protocol
    t_s : float
        Simulation time in s.

    Returns
    -------
    int
    """
    return int(round(t_s * protocol.rate_hz))


def load_parameter(protocol: Protocol) -> str:
    """The live plant parameter a load step sets.

    Parameters
    ----------
    protocol : Protocol

    Returns
    -------
    str
        ``lti.disturbance`` (LTI plant) or ``load_torque_N_m`` (PMSM).
    """
    return "lti.disturbance" if protocol.plant == "lti" else "load_torque_N_m"


def _coerce(spec, value: Any) -> Any:
    if spec.kind == "float" and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if spec.kind == "float[]" and isinstance(value, (list, tuple)):
        return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
    return value


def _values(protocol: Protocol, specs, given: dict[str, Any], section: str, node: str) -> dict[str, Any]:
    by_name = {s.name: s for s in specs}
    values = {s.name: s.default for s in specs}
    for name, (where, value) in given.items():
        if name == "motor_file":
            raise ValueError(f"{protocol.source}: {where}.motor_file is not supported by the experiment: give the "
                             f"motor.* values instead (the in-process twin must build the same motor)")
        spec = by_name.get(name)
        if spec is None:
            raise ValueError(f"{protocol.source}: {where}.{name} is not a parameter of the {node} node "
                             f"(see `ros2 run ifoadrc_ros {node} --help`)")
        value = _coerce(spec, value)
        reason = check_value(spec, value)
        if reason:
            raise ValueError(f"{protocol.source}: {where}.{reason}")
        values[name] = value
    return values


def controller_start_values(protocol: Protocol) -> dict[str, Any]:
    """Every controller parameter at start-up.

    The node's defaults, the plant kind and rate, the nominal LTI model (default: the plant's),
    the protocol's ``controller`` entries and the reference profile.

    Parameters
    ----------
    protocol : Protocol

    Returns
    -------
    dict of str to Any
        ``ValueError`` naming the file and the field of a value the node would refuse.
    """
    given: dict[str, tuple[str, Any]] = {"plant": ("plant", protocol.plant), "rate_hz": ("rate_hz", protocol.rate_hz)}
    if protocol.plant == "lti":
        for name in ("lti.a", "lti.b"):
            if name in protocol.plant_params:
                given[name] = ("plant_params", protocol.plant_params[name])
    given.update({k: ("controller", v) for k, v in protocol.controller.items()})
    given.update({"reference.initial_rpm": ("reference", protocol.reference.initial),
                  "reference.times_s": ("reference", protocol.reference.times_s),
                  "reference.values_rpm": ("reference", protocol.reference.values)})
    return _values(protocol, CONTROLLER_SPECS, given, "controller", "controller")


def plant_start_values(protocol: Protocol) -> dict[str, Any]:
    """Every plant-node parameter at start-up.

    Defaults, the plant kind and rate, the protocol's ``plant_params`` and the initial load.

    Parameters
    ----------
    protocol : Protocol

    Returns
    -------
    dict of str to Any
        ``ValueError`` naming the file and the field of a value the node would refuse.
    """
    given: dict[str, tuple[str, Any]] = {"plant": ("plant", protocol.plant), "rate_hz": ("rate_hz", protocol.rate_hz)}
    given.update({k: ("plant_params", v) for k, v in protocol.plant_params.items()})
    given[load_parameter(protocol)] = ("load", protocol.load.initial)
    return _values(protocol, PLANT_SPECS, given, "plant_params", "plant")


def twin_run(protocol: Protocol, run: RunSpec) -> Run:
    """The in-process run of one protocol run: what the nodes would compute, on ``simulate``.

    Parameters
    ----------
    protocol : Protocol
    run : RunSpec
        The algorithm and gains set live at t = 0.

    Returns
    -------
    ifoadrc_core.scoring.Run
    """
    c0 = controller_start_values(protocol)
    c1 = {**c0, **run.live_parameters()}
    cfg0, cfg1 = controller_config(c0), controller_config(c1)
    p0 = plant_start_values(protocol)
    ts = 1.0 / float(p0["rate_hz"])
    load = load_parameter(protocol)
    if protocol.plant == "lti":
        ctrl = ADRCServo(cfg0)
        plant = LTIPlantTick(LTIPlant(LTIPlantParams(a=tuple(float(x) for x in p0["lti.a"]), b=float(p0["lti.b"]),
                                                     ts_s=ts)), disturbance=float(p0[load]))
        core_load, output, unit, tag, aux = "disturbance", "y", "", "y", ()
    else:
        ctrl = SpeedServo(cfg0)
        motor, sensors = plant_models(p0)
        plant = PMSM(motor, sensors, ts, load_torque=float(p0[load]), computation_delay=bool(p0["computation_delay"]),
                     initial_speed_rpm=float(p0["initial_speed_rpm"]), integrator=p0["integrator"])
        core_load, output, unit, tag, aux = "load_torque", "speed_rpm", "r/min", "rpm", ("i_q_ref_A",)
    changes = [ScheduledChange(0.0, "controller", servo_changes(cfg0, cfg1))]
    changes += [ScheduledChange(tick_of(protocol, s.t_s) * ts, "plant", {core_load: s.value})
                for s in protocol.load.steps]
    ref = Piecewise(tuple(protocol.reference.times_s), tuple(protocol.reference.values), protocol.reference.initial)
    trace = simulate(plant, ctrl, ref, protocol.duration_s, changes=changes, meta={"name": run.name})
    loads = [(tick_of(protocol, s.t_s) * ts, {f"plant.{load}": s.value}) for s in protocol.load.steps]
    return run_from_trace(trace, c1, changes=loads, plant=p0, output=output, reference_before=protocol.reference.initial,
                          unit=unit, unit_tag=tag, source=f"in-process/{run.name}", aux=aux)

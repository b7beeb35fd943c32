"""Parameters of the ``plant`` node and the core models they describe (free of rclpy).

:data:`PLANT_SPECS` is the node's table; :func:`plant_models` turns parameter values into the
``PMSMParams`` and ``SensorParams`` of ``ifoadrc_core.plants.PMSM``, and :func:`plant_host`
builds the object the node steps (PMSM, or the Section V LTI plant with ``plant=lti``). The
in-process twin of an experiment builds its plant with the same functions.
"""
from __future__ import annotations

from dataclasses import fields, replace
from typing import Any, Mapping

from ifoadrc_core.plants import MOTOR_60ST_M00630C
from ifoadrc_core.plants import PMSMParams, SensorParams

from ._hosts import LTIPlantHost, PMSMPlantHost
from .parameters import Spec

__all__ = ["PLANT_SPECS", "CORE_NAMES", "plant_models", "plant_host", "SAFE_COMMANDS", "kind_reason",
           "JOINT_STATE_SPECS", "JOINT_RATE_TOLERANCE", "joint_states_every", "joint_states_reason"]

_M = MOTOR_60ST_M00630C
_MOTOR = (("rs_ohm", "ohm"), ("ld_H", "H"), ("lq_H", "H"), ("psi_f_Wb", "Wb"), ("j_kg_m2", "kg*m^2"),
          ("b_N_m_s", "N*m*s/rad"), ("coulomb_N_m", "N*m"), ("u_dc_V", "V"))
#: what the plant applies after a lockstep timeout (see ``ifoadrc_ros.timing``)
SAFE_COMMANDS = ("inverter_off", "zero_voltage", "hold_last")
#: largest relative difference between ``joint_states.rate_hz`` and the decimated rate it gives
JOINT_RATE_TOLERANCE = 0.01

#: the ``joint_states`` topic (``ifoadrc_ros.joint_states``): the true shaft as a ros2_control
#: ``joint_state_broadcaster`` publishes a joint
JOINT_STATE_SPECS: tuple[Spec, ...] = (
    Spec("joint_states.rate_hz", 100.0, "rate of joint_states in plant time: every N-th plant step, "
         "N = round(rate_hz / joint_states.rate_hz) (0 = off; live)", "Hz", 0.0, 100000.0,
         constraints=f"0, or within {100 * JOINT_RATE_TOLERANCE:g} % of rate_hz / N for an integer N >= 1"),
    Spec("joint_states.joint_name", "motor_shaft", "name of the shaft joint in joint_states (as in the robot's "
         "URDF / ros2_control configuration)", read_only=True, constraints="non-empty"),
)

PLANT_SPECS: tuple[Spec, ...] = (
    Spec("plant", "pmsm", "plant model: the PMSM, or the LTI plant b/(s^2 + a_1 s + a_0) of Section V",
         choices=("pmsm", "lti"), read_only=True),
    Spec("lti.a", [0.0, 26.08], "LTI plant (a_0, a_1) (plant=lti)", read_only=True),
    Spec("lti.b", 383.635, "LTI plant gain b (plant=lti)", "", -1e12, 1e12, read_only=True),
    Spec("lti.disturbance", 0.0, "input-side disturbance d added to y'' (plant=lti; live)", "", -1e12, 1e12),
    Spec("timing", "lockstep", "lockstep (deterministic) or realtime (wall-clock timer)",
         choices=("lockstep", "realtime"), read_only=True),
    Spec("rate_hz", 16000.0, "plant step rate (the period ts is the simulation step)", "Hz", 100.0, 100000.0,
         read_only=True),
    *(Spec(f"motor.{n}", float(getattr(_M, n)), f"true motor {n} (live)", u, 0.0, 1e6) for n, u in _MOTOR),
    Spec("motor.pole_pairs", _M.pole_pairs, "true motor pole pairs", "", 1, 100),
    Spec("load_torque_N_m", 0.0, "load torque T_L (live)", "N*m", -1e4, 1e4),
    Spec("sensors.encoder_counts_per_rev", 0, "encoder counts per revolution (0 = ideal angle)", "", 0, 10**9),
    Spec("sensors.current_noise_std_A", 0.0, "std of the Gaussian noise on each measured dq current", "A", 0.0, 1e3),
    Spec("sensors.speed_filter_tc_s", 0.01, "T_i of the speed feedback filter 1/(T_i s + 1)", "s", 0.0, 10.0),
    Spec("sensors.seed", 0, "seed of the current noise (a change reseeds)", "", 0, 2**31 - 1),
    Spec("computation_delay", False, "apply each command one period late", read_only=True),
    Spec("initial_speed_rpm", 0.0, "speed at start", "r/min", -1e6, 1e6, read_only=True),
    Spec("integrator", "etd2", "integration scheme of the PMSM", choices=("etd2", "rk4"), read_only=True),
    Spec("duration_s", 0.0, "simulated time after which the node exits (0 = run until stopped)", "s", 0.0, 1e9),
    Spec("hold_at_s", -1.0, "pause before the measurement at this simulation time (< 0: never)", "s", -1.0, 1e9),
    Spec("paused", False, "hold the plant (set by hold_at_s; set false to resume)"),
    Spec("min_subscribers", 1, "start when 'measurement' has this many subscribers (recorder: 2)", "", 0, 100),
    Spec("min_clock_subscribers", 0, "start when /clock has this many matched subscribers (--record: 1, the recorder)", "", 0, 100),
    Spec("start_on", "", "start only after a latched std_msgs/Bool true on this topic (e.g. recorder/ready; "
         "empty: do not wait)", read_only=True),
    Spec("start_delay_s", 0.0, "wall time between the subscribers matching and the first step", "s", 0.0, 3600.0),
    Spec("clock_rate_hz", 1000.0, "rate of /clock in simulation time (every round(rate_hz/clock_rate_hz)-th "
         "step; >= rate_hz: every step; 0: never)", "Hz", 0.0, 1e6),
    Spec("realtime.clock", "thread", "realtime period source: a thread sleeping to absolute deadlines (the last "
         "0.2 ms polled) or an executor wall timer", choices=("thread", "timer"), read_only=True),
    Spec("realtime.priority", 0, "SCHED_FIFO priority of the realtime thread (0: normal scheduling; needs "
         "CAP_SYS_NICE)", "", 0, 99, read_only=True),
    Spec("lockstep.timeout_s", 2.0, "wall time without a command before the safe command", "s", 0.001, 3600.0),
    Spec("lockstep.retransmit_s", 0.25, "wall time after which an unanswered measurement is sent again",
         "s", 0.001, 3600.0),
    Spec("lockstep.safe_command", "inverter_off", "command applied after a timeout",
         choices=SAFE_COMMANDS),
    Spec("lockstep.on_timeout", "continue", "after a timeout: continue (the node still exits with code 3 at the end), or stop the "
         "node at once (exit code 3)",
         choices=("continue", "stop")),
    *JOINT_STATE_SPECS,
)

#: live parameter -> keyword of the plant host's ``reconfigure`` (``PMSM.reconfigure`` names)
CORE_NAMES: dict[str, str] = {f"motor.{n}": n for n, _ in _MOTOR} | {
    "motor.pole_pairs": "pole_pairs", "load_torque_N_m": "load_torque", "lti.disturbance": "disturbance",
    **{f"sensors.{f.name}": f.name for f in fields(SensorParams)}}


def plant_models(v: Mapping[str, Any]) -> tuple[PMSMParams, SensorParams]:
    """The true motor and the sensors the parameter values describe.

    Parameters
    ----------
    v : mapping of str to Any
        Values of every parameter of :data:`PLANT_SPECS`.

    Returns
    -------
    motor : PMSMParams
        ``MOTOR_60ST_M00630C`` with the ``motor.*`` values (``ValueError`` naming a bad field).
    sensors : SensorParams
        The ``sensors.*`` values.
    """
    motor = replace(_M, pole_pairs=int(v["motor.pole_pairs"]), **{n: float(v[f"motor.{n}"]) for n, _ in _MOTOR})
    sensors = SensorParams(**{f.name: v[f"sensors.{f.name}"] for f in fields(SensorParams)})
    return motor, sensors


def plant_host(v: Mapping[str, Any]) -> PMSMPlantHost | LTIPlantHost:
    """The plant the node steps, at the period 1/``rate_hz``.

    Parameters
    ----------
    v : mapping of str to Any
        Values of every parameter of :data:`PLANT_SPECS`.

    Returns
    -------
    PMSMPlantHost or LTIPlantHost
        ``plant=pmsm``: ``ifoadrc_core.plants.PMSM`` of :func:`plant_models`; ``plant=lti``: the
        LTI plant b/(s^2 + a_1 s + a_0) (``ValueError`` unless ``lti.a`` has two entries).
    """
    ts = 1.0 / float(v["rate_hz"])
    motor, sensors = plant_models(v)  # checked for both plants
    if v["plant"] == "lti":
        if len(v["lti.a"]) != 2:
            raise ValueError(f"lti.a={v['lti.a']!r} is out of range: give (a_0, a_1) of b/(s^2 + a_1 s + a_0)")
        return LTIPlantHost(v["lti.a"], float(v["lti.b"]), ts, float(v["lti.disturbance"]))
    return PMSMPlantHost(motor, sensors, ts, load_torque=float(v["load_torque_N_m"]),
                         computation_delay=bool(v["computation_delay"]),
                         initial_speed_rpm=float(v["initial_speed_rpm"]), integrator=v["integrator"])


def kind_reason(plant: str, names) -> str | None:
    """Why a live set of the parameters ``names`` does not apply to a plant of kind ``plant``.

    ``lti.disturbance`` is the LTI plant's input; the PMSM has no such input and its
    ``reconfigure`` refuses the keyword, which in a live set would end the node (found by the fuzz
    suite, test/ros/test_fuzz_params.py).

    Parameters
    ----------
    plant : str
        ``plant`` of the node (``pmsm`` or ``lti``).
    names : iterable of str
        Names of the set.

    Returns
    -------
    str or None
        One line naming the parameter and the rule; None when every name applies.
    """
    if plant == "pmsm" and "lti.disturbance" in names:
        return ("lti.disturbance is not allowed: it applies to plant=lti only; this plant is pmsm "
                "(its load is load_torque_N_m)")
    return None


def joint_states_every(plant_rate_hz: float, rate_hz: float) -> int:
    """Plant steps per ``joint_states`` message.

    Parameters
    ----------
    plant_rate_hz : float
        The plant's ``rate_hz``.
    rate_hz : float
        ``joint_states.rate_hz`` (0: off).

    Returns
    -------
    int
        N = round(plant_rate_hz / rate_hz), at least 1; 0 when ``rate_hz`` is 0.
    """
    return 0 if rate_hz <= 0.0 else max(1, round(plant_rate_hz / rate_hz))


def joint_states_reason(v: Mapping[str, Any]) -> str | None:
    """Why the ``joint_states.*`` values of ``v`` are refused.

    Parameters
    ----------
    v : mapping of str to Any
        Values of every parameter of :data:`PLANT_SPECS`.

    Returns
    -------
    str or None
        One line naming the parameter, its value and the rule; None when allowed. The rate must be
        0 or within :data:`JOINT_RATE_TOLERANCE` of a decimated plant rate ``rate_hz / N``.
    """
    if not v["joint_states.joint_name"].strip():
        return (f"joint_states.joint_name={v['joint_states.joint_name']!r} is not allowed: the joint needs a "
                f"non-empty name")
    rate, plant = float(v["joint_states.rate_hz"]), float(v["rate_hz"])
    every = joint_states_every(plant, rate)
    if every and abs(plant / every - rate) > JOINT_RATE_TOLERANCE * rate:
        near = sorted({plant / n for n in (max(1, int(plant // rate)), int(plant // rate) + 1)}, reverse=True)
        return (f"joint_states.rate_hz={rate!r} is not allowed: joint_states are sent every N-th step of the "
                f"{plant:g} Hz plant, so the rate must be 0 or within {100 * JOINT_RATE_TOLERANCE:g} % of "
                f"{plant:g}/N Hz for an integer N >= 1 "
                f"(nearest: {' or '.join(f'{r:.6g}' for r in near)} Hz)")
    return None

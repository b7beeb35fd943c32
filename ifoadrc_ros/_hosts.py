"""What the nodes host, behind one calling convention (no control math: each method forwards to
an ``ifoadrc_core`` object and names the message entries).

Controller side (``step(t_s, values, reference) -> command values``):
* :class:`ServoHost` - PMSM: ``ifoadrc_core.controllers.SpeedServo`` (speed loop + current loop).
* :class:`ADRCHost` - LTI plant of Section V: ``ifoadrc_core.controllers.ADRCController``,
  ``u = ctrl.step(r, y)`` every tick.

Plant side (``measure() -> values``, ``step(command values | None)``, ``joint() -> (position,
velocity, effort)`` of the true state for ``joint_states``):
* :class:`PMSMPlantHost` - ``ifoadrc_core.plants.PMSM``; ``None`` = inverter disabled.
* :class:`LTIPlantHost` - ``ifoadrc_core.plants.LTIPlant``; ``None`` = no actuation (u = 0).
"""
from __future__ import annotations

import math
from typing import Any

from ifoadrc_core.controllers import ADRCController
from ifoadrc_core.plants import PMSM, CurrentCommand, LTIPlant, LTIPlantParams, PMSMMeasurement, VoltageCommand
from ifoadrc_core.controllers import SpeedServo

__all__ = ["PMSM_MEASUREMENT", "LTI_MEASUREMENT", "ServoHost", "ADRCHost", "PMSMPlantHost", "LTIPlantHost",
           "command_names"]

#: measurement entries, in the order of ``PMSMMeasurement`` (t_s travels in the stamp)
PMSM_MEASUREMENT = ("angle_rad", "speed_rpm", "speed_raw_rpm", "i_d_A", "i_q_A")
LTI_MEASUREMENT = ("y",)
_VOLTAGE, _CURRENT, _LTI_U = ("u_d_V", "u_q_V"), ("i_d_A", "i_q_A"), ("u",)


def command_names(plant: str, ideal_current_loop: bool = False) -> tuple[str, ...]:
    """JointState names of the command a plant takes.

    Parameters
    ----------
    plant : str
        ``pmsm`` or ``lti``.
    ideal_current_loop : bool, optional
        PMSM commanded by currents instead of voltages.

    Returns
    -------
    tuple of str
        ``(u_d_V, u_q_V)``, ``(i_d_A, i_q_A)`` or ``(u,)``.
    """
    if plant == "lti":
        return _LTI_U
    return _CURRENT if ideal_current_loop else _VOLTAGE


class ServoHost:
    """Controller side, PMSM: ``SpeedServo`` (speed loop + current loop) behind ``step(t_s, values, reference)``.

    Parameters
    ----------
    config : ServoConfig
    """

    frame = "pmsm"
    in_names = PMSM_MEASUREMENT

    def __init__(self, config) -> None:
        self.servo = SpeedServo(config)
        self.divider = config.divider
        self.out_names = command_names("pmsm", config.ideal_current_loop)
        self.label = config.label

    @property
    def tick(self) -> int:
        return self.servo.tick

    def step(self, t_s: float, values: tuple[float, ...], reference: float) -> tuple[float, float]:
        c = self.servo.step(PMSMMeasurement(t_s, *values), reference)
        return (c.i_d_A, c.i_q_A) if c.__class__ is CurrentCommand else (c.u_d_V, c.u_q_V)

    @property
    def i_q_ref_A(self) -> float:
        """The speed loop's current reference i_q* (A)."""
        return self.servo.i_q_ref_A

    def schedule(self, changes: dict[str, Any]) -> None:
        self.servo.schedule(**changes)

    def reset(self) -> None:
        self.servo.reset()

    def estimates(self) -> tuple[list[str], list[float]]:
        est = self.servo.estimates
        z = [float(x) for x in est.get("z", ())]
        names = [f"z_{i + 1}" for i in range(len(z))] + ["f_hat", "q_hat", "u0", "u", "i_q_ref_A"]
        return names, z + [est.get("f_hat", 0.0), est.get("q_hat", 0.0), est.get("u0", 0.0), est.get("u", 0.0),
                           est.get("i_q_ref_A", 0.0)]


class ADRCHost:
    """Controller side, Section V LTI plant: ``ADRCController``, ``u = ctrl.step(r, y)`` every tick.

    Parameters
    ----------
    config : ADRCConfig
    """

    frame = "lti"
    in_names = LTI_MEASUREMENT
    out_names = _LTI_U
    divider = 1
    i_q_ref_A = 0.0  # no current loop

    def __init__(self, config) -> None:
        self.ctrl = ADRCController(config)
        self.label = f"{config.kind}-adrc kp={config.kp:g}"
        self._k = 0

    @property
    def tick(self) -> int:
        return self._k

    def step(self, t_s: float, values: tuple[float, ...], reference: float) -> tuple[float]:
        self._k += 1
        return (self.ctrl.step(reference, values[0]),)

    def schedule(self, changes: dict[str, Any]) -> None:
        self.ctrl.reconfigure(**changes)  # takes effect at the next step

    def reset(self) -> None:
        self.ctrl.reset()
        self._k = 0

    def estimates(self) -> tuple[list[str], list[float]]:
        est = self.ctrl.estimates
        z = [float(x) for x in est["z"]]
        return ([f"z_{i + 1}" for i in range(len(z))] + ["f_hat", "q_hat", "u0", "u"],
                z + [est["f_hat"], est["q_hat"], est["u0"], est["u"]])


class PMSMPlantHost:
    """Plant side: ``ifoadrc_core.plants.PMSM``; a ``None`` command disables the inverter.

    Parameters
    ----------
    motor : PMSMParams
    sensors : SensorParams
    ts_s : float
        Step in s.
    **options
        ``PMSM`` keywords (``load_torque``, ``computation_delay``, ``initial_speed_rpm``, ``integrator``).
    """

    frame = "pmsm"
    out_names = PMSM_MEASUREMENT

    def __init__(self, motor, sensors, ts_s: float, **options: Any) -> None:
        self.model = PMSM(motor, sensors, ts_s, **options)
        self.commands = {_VOLTAGE: VoltageCommand, _CURRENT: CurrentCommand}
        self.label = f"PMSM {motor.name!r}"

    @property
    def tick(self) -> int:
        return self.model.tick

    @property
    def t_s(self) -> float:
        return self.model.t_s

    def measure(self) -> tuple[float, ...]:
        m = self.model.measure()
        return m.angle_rad, m.speed_rpm, m.speed_raw_rpm, m.i_d_A, m.i_q_A

    def joint(self) -> tuple[float, float, float]:
        """The shaft at the present tick: true cumulative mechanical angle (rad), true mechanical
        speed (rad/s), electromagnetic torque T_e = 1.5 p (psi_f i_q + (L_d - L_q) i_d i_q) (N·m)."""
        m = self.model
        return m.angle_rad, m.omega_m_rad_s, m.torque_N_m

    def command(self, names: tuple[str, ...], values) -> Any:
        cls = self.commands.get(names)
        if cls is None:
            raise ValueError(f"command with names {list(names)} is not a PMSM command")
        return cls(*values)

    def step(self, command) -> None:
        self.model.step(command)

    def safe(self, kind: str, last):
        return {"inverter_off": None, "zero_voltage": VoltageCommand(0.0, 0.0), "hold_last": last}[kind]

    def reconfigure(self, changes: dict[str, Any]) -> None:
        self.model.reconfigure(**changes)


class LTIPlantHost:
    """Plant side: the LTI plant b/(s^2 + a_1 s + a_0); a ``None`` command is u = 0.

    Parameters
    ----------
    a : sequence of float
        ``(a_0, a_1)``.
    b : float
        Gain.
    ts_s : float
        Step in s.
    disturbance : float, optional
        Input-side disturbance d added to y''.
    """

    frame = "lti"
    out_names = LTI_MEASUREMENT

    def __init__(self, a, b: float, ts_s: float, disturbance: float = 0.0) -> None:
        self.model = LTIPlant(LTIPlantParams(a=tuple(a), b=b, ts_s=ts_s))
        self.disturbance = float(disturbance)
        self.label = f"LTI plant {b:g}/(s^{len(a)} + ...), a = {list(a)}"

    @property
    def tick(self) -> int:
        return round(self.model.t_s / self.model.params.ts_s)

    @property
    def t_s(self) -> float:
        return self.model.t_s

    def measure(self) -> tuple[float]:
        return (self.model.output,)

    def joint(self) -> tuple[float, float, float]:
        """The plant state at the present tick: y and dy/dt (the plant's own units, not rad), and
        NaN for the effort (the model has no torque; NaN is what ``joint_state_broadcaster``
        sends for an interface a joint lacks)."""
        y, dy = self.model.state[:2]
        return float(y), float(dy), math.nan

    def command(self, names: tuple[str, ...], values) -> float:
        if names != _LTI_U:
            raise ValueError(f"command with names {list(names)} is not an LTI actuator command ['u']")
        return values[0]

    def step(self, command) -> None:
        self.model.step(0.0 if command is None else command, self.disturbance)

    def safe(self, kind: str, last):
        return last if kind == "hold_last" else None

    def reconfigure(self, changes: dict[str, Any]) -> None:
        if "disturbance" in changes:
            self.disturbance = float(changes["disturbance"])

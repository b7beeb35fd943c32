"""The paper's presets: the Section V loop (LTI plant, ``eq_53_``) and the Section VI speed servo.

Section V (``eq_53_``): plant ``b / (s (s + a_o))`` with b = 383.635, a_o = 26.08, sampled at
8 kHz; observers with omega_o = 700 rad/s, gamma = 0.75, s^gamma by IRID of order 7; P law
K_fp = 356 (FO, IFO), fair PD ``C_pd = 1559.83 (1 + 0.0199 s)`` (IO) designed for the crossover
42 rad/s with phase margin 39.9 deg.

Section VI speed loop (`figure_21`(b)), 8 kHz: r = K_1 n*, y = n_r = K_1 n_f, output i_q* (A) with
b0 = K_1 K_v C_m / (T_i J) = 2380.9 (the numerator of `eq_45`, ``plants.speed_loop_b0``), or
per unit of 1/K_2 = 9.9 A with b0 = 23570.9 (``iq_unit="pu"``; the same loop).
Observers: beta = (3 omega_o, 3 omega_o^2, omega_o^3), omega_o = 700 rad/s; FO/IFO: gamma = 0.75
(n = m = 2, n gamma = 1.5), s^gamma by IRID at 8 kHz, order 5 in the paper (``PAPER_SECTION6_OBSERVER``;
the builders below default to ``ACCURATE_OBSERVER``, which realizes the design); auxiliary laws: P with K_fp = 750
(FO, IFO, `eq:CP`), PD C_pd = 2314.69(1 + 0.0185 s) (IO, `eq_13`). The gain scale K multiplies
K_fp and K_ip. The output is limited to +-I_max (the observer is fed the limited value).
"""
from __future__ import annotations

from typing import Any, Callable

from .controllers import ADRCConfig, CurrentLoopConfig, ServoConfig, pd_gains
from .observers import ESO_OUSTALOUP_BAND_RAD_S, ESOConfig
from .plants import MOTOR_60ST_M00630C, LTIPlant, LTIPlantParams, PMSMParams, SpeedLoopScaling, speed_loop_b0
from .simulation import ProfileLike, Scenario, Step
from .validation import ALGORITHMS

__all__ = ["SECTION5", "SECTION5_DESIGN", "section5_plant", "PAPER_SCALING", "PAPER_SPEED_LOOP_PLANT", "SECTION6",
           "OBSERVER_PRESETS", "PAPER_SECTION5_OBSERVER", "PAPER_SECTION6_OBSERVER", "ACCURATE_OBSERVER",
           "section6_adrc_config", "section6_servo_config", "section6_scenario"]

#: Section V loop: plant ``b / (s (s + a_o))`` (``eq_53_``), observer and gains.
SECTION5: dict[str, Any] = {
    "a_o": 26.08,
    "b": 383.635,
    "fs_hz": 8000.0,
    "omega_o_rad_s": 700.0,
    "gamma": 0.75,
    "method": "irid",
    "order": 7,
    "kfp": 356.0,
}

#: Section V fair PD of the IO-ADRC as printed: crossover (rad/s), phase margin (deg), K_ip, K_id (s).
SECTION5_DESIGN: dict[str, float] = {"omega_c_rad_s": 42.0, "phase_margin_deg": 39.9, "kip": 1559.83, "kid_s": 0.0199}

#: Per-unit factors of the Section VI servo (`figure_21`): 1/K_1 = 1200 r/min, 1/K_2 = 9.9 A,
#: K_0 = 20.3, T_i = 0.01 s (the defaults of ``SpeedLoopScaling``).
PAPER_SCALING = SpeedLoopScaling()

#: `eq_45` as printed: (num, den), highest power first, input i_q in amperes, output n_r.
PAPER_SPEED_LOOP_PLANT: tuple[tuple[float, ...], tuple[float, ...]] = ((2380.9,), (1.0, 138.1, 3819.7))


def section5_plant(ts_s: float = 1.0 / 8000.0, a_o: float = SECTION5["a_o"], b: float = SECTION5["b"],
                   disturbance: Callable[[float], float] | None = None,
                   disturbance_side: str = "input") -> LTIPlant:
    """The Section V plant ``b / (s (s + a_o))`` (``eq_53_``: a_1 = a_o, a_0 = 0).

    Parameters
    ----------
    ts_s : float
        Sample period (s); the paper's 8 kHz by default.
    a_o : float
        Pole ``a_o`` (1/s).
    b : float
        High-frequency gain (units of y per unit of u per s^2).
    disturbance : callable, optional
        d(t), added on ``disturbance_side``.
    disturbance_side : {"input", "output"}
        Where d enters (see ``LTIPlantParams``).

    Returns
    -------
    LTIPlant
    """
    return LTIPlant(LTIPlantParams(a=(0.0, a_o), b=b, ts_s=ts_s, disturbance_side=disturbance_side), disturbance)


#: Parameters printed in Section VI.
SECTION6: dict[str, Any] = {
    "omega_o_rad_s": 700.0,
    "gamma": 0.75,
    "method": "irid",
    "order": 5,
    "kfp": 750.0,
    "kip": 2314.69,
    "kid_s": 0.0185,
    "speed_loop_rate_hz": 8000.0,
    "current_loop_rate_hz": 16000.0,
}


#: The paper's discretization of the FO/IFO-ESO in Section V: IRID order 7 (Chen's 200-sample
#: window), the observer realized as printed (``eq_10`` with the IRID ``1/s^gamma``).
PAPER_SECTION5_OBSERVER: dict[str, Any] = {"method": "irid", "order": 7, "fractional_options": (),
                                           "realization": "faithful"}
#: The paper's discretization of the FO/IFO-ESO in Section VI: IRID order 5, faithful.
PAPER_SECTION6_OBSERVER: dict[str, Any] = {"method": "irid", "order": 5, "fractional_options": (),
                                           "realization": "faithful"}
#: The discretization that realizes the designed controller (docs/notes/accurate-operators):
#: Oustaloup order 7 over [1e-2, 1e4] rad/s with the integral realization of ``1/s^gamma``.
#: On the Section VI servo at K = 1 it is within 0.23 pp (FO) / 0.80 pp (IFO) of the continuous
#: truth's overshoot and keeps integral action (|1 - y/r| <= 1.5e-6, d->y DC gain <= 3e-17).
#: These are the defaults of ``ESOConfig`` and of the Section VI builders below.
ACCURATE_OBSERVER: dict[str, Any] = {"method": "oustaloup", "order": 7,
                                     "fractional_options": (("band", ESO_OUSTALOUP_BAND_RAD_S),),
                                     "realization": "integral"}
#: Observer presets by name: ``accurate`` (the design, the default) and ``paper`` (Section VI as printed).
OBSERVER_PRESETS: dict[str, dict[str, Any]] = {"accurate": ACCURATE_OBSERVER, "paper": PAPER_SECTION6_OBSERVER}


def section6_adrc_config(
    algorithm: str = "ifo",
    gain_scale: float = 1.0,
    *,
    motor: PMSMParams = MOTOR_60ST_M00630C,
    scaling: SpeedLoopScaling = PAPER_SCALING,
    iq_unit: str = "A",
    b0: float | None = None,
    omega_o_rad_s: float = SECTION6["omega_o_rad_s"],
    gamma: float = SECTION6["gamma"],
    method: str = ACCURATE_OBSERVER["method"],
    order: int = ACCURATE_OBSERVER["order"],
    realization: str = ACCURATE_OBSERVER["realization"],
    fractional_options: tuple[tuple[str, Any], ...] | None = None,
    kfp: float = SECTION6["kfp"],
    kip: float = SECTION6["kip"],
    kid_s: float = SECTION6["kid_s"],
    speed_loop_rate_hz: float = SECTION6["speed_loop_rate_hz"],
    current_limit_A: float | None = None,
) -> ADRCConfig:
    """The speed-loop ADRC of Section VI (see the module docstring).

    Parameters
    ----------
    algorithm : {"io", "fo", "ifo"}
        IO-ADRC (PD ``eq_13``), FO-ADRC or IFO-ADRC (P law ``eq:CP``).
    gain_scale : float
        K, multiplies K_fp (FO, IFO) or K_ip (IO).
    motor : PMSMParams
        Nominal motor: b0 (``speed_loop_b0``) and the current limit come from it.
    scaling : SpeedLoopScaling
        Per-unit factors K_1, K_2, T_i.
    iq_unit : {"A", "pu"}
        Unit of the speed-loop output i_q*.
    b0 : float, optional
        Override of the nominal gain (per unit of speed per unit of output per s^2).
    omega_o_rad_s, gamma, method, order, realization, fractional_options
        Observer: bandwidth (rad/s), fractional order, discretization of s^r and its order, the
        realization of ``1/s^gamma`` and the discretization's options (``band``, ``window``, ...;
        ``ESOConfig``; None: ``ESOConfig``'s default for the method). The defaults are
        ``ACCURATE_OBSERVER`` (the design); ``**PAPER_SECTION6_OBSERVER`` gives the paper's IRID-5.
    kfp, kip, kid_s : float
        K_fp, K_ip and K_id (s).
    speed_loop_rate_hz : float
        Speed-loop rate (Hz).
    current_limit_A : float, optional
        |i_q*| limit (A); default the motor's.

    Returns
    -------
    ADRCConfig
    """
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm={algorithm!r} is out of range: choose one of {', '.join(ALGORITHMS)}")
    if b0 is None:
        b0 = speed_loop_b0(motor, scaling, iq_unit)
    ts = 1.0 / speed_loop_rate_hz
    ilim = motor.current_limit_A if current_limit_A is None else current_limit_A
    ulim = ilim / (1.0 if iq_unit == "A" else scaling.current_base_A)
    if algorithm == "io":
        eso = ESOConfig("io", b0, ts, omega_o_rad_s=omega_o_rad_s, plant_order=2)
        kp, kd = pd_gains(gain_scale * kip, kid_s)
        return ADRCConfig(eso, kp, kd, u_min=-ulim, u_max=ulim)
    eso = ESOConfig(algorithm, b0, ts, omega_o_rad_s=omega_o_rad_s, gamma=gamma, plant_order=2,
                    method=method, order=order, realization=realization,
                    fractional_options=None if fractional_options is None else tuple(fractional_options))
    return ADRCConfig(eso, gain_scale * kfp, u_min=-ulim, u_max=ulim)


def section6_servo_config(
    algorithm: str = "ifo",
    gain_scale: float = 1.0,
    *,
    motor: PMSMParams = MOTOR_60ST_M00630C,
    scaling: SpeedLoopScaling = PAPER_SCALING,
    iq_unit: str = "A",
    current_bandwidth_rad_s: float = 5000.0,
    current_limit_A: float | None = None,
    ideal_current_loop: bool = False,
    allow_over_rated_speed: bool = False,
    **adrc_options: Any,
) -> ServoConfig:
    """The Section VI servo: :func:`section6_adrc_config` plus the dq PI current loop.

    Parameters
    ----------
    algorithm, gain_scale, motor, scaling, iq_unit, current_limit_A
        As in :func:`section6_adrc_config`.
    current_bandwidth_rad_s : float
        Bandwidth of the current loop tuned for the nominal ``motor`` (rad/s).
    ideal_current_loop : bool
        Impose the currents (G_i = 1) instead of running the PI.
    allow_over_rated_speed : bool
        Accept references above the motor's rated speed.
    **adrc_options
        Further keywords of :func:`section6_adrc_config`.

    Returns
    -------
    ServoConfig
    """
    ilim = motor.current_limit_A if current_limit_A is None else current_limit_A
    adrc = section6_adrc_config(algorithm, gain_scale, motor=motor, scaling=scaling, iq_unit=iq_unit,
                                current_limit_A=ilim, **adrc_options)
    rate = SECTION6["current_loop_rate_hz"]
    cl = CurrentLoopConfig.from_motor(motor, ts_s=1.0 / rate, bandwidth_rad_s=current_bandwidth_rad_s,
                                      current_limit_A=ilim)
    return ServoConfig(current_loop=cl, speed_loop=adrc, current_loop_rate_hz=rate,
                       speed_loop_rate_hz=adrc_options.get("speed_loop_rate_hz", SECTION6["speed_loop_rate_hz"]),
                       scaling=scaling, iq_unit=iq_unit, rated_speed_rpm=motor.rated_speed_rpm,
                       allow_over_rated_speed=allow_over_rated_speed, ideal_current_loop=ideal_current_loop,
                       label=f"{algorithm}-adrc K={gain_scale:g}")


def section6_scenario(
    algorithm: str = "ifo",
    gain_scale: float = 1.0,
    *,
    step_rpm: float = 1000.0,
    t_step_s: float = 0.0,
    duration_s: float = 0.5,
    load_torque_N_m: ProfileLike = 0.0,
    plant_motor: PMSMParams | None = None,
    servo: ServoConfig | None = None,
    name: str = "",
    **servo_options: Any,
) -> Scenario:
    """The Section VI step response: 0 -> ``step_rpm`` from rest with the nominal controller.

    Parameters
    ----------
    algorithm, gain_scale
        As in :func:`section6_adrc_config`.
    step_rpm : float
        Step height (r/min).
    t_step_s : float
        Step time (s).
    duration_s : float
        Simulated time (s).
    load_torque_N_m : float or callable
        Load profile (N m).
    plant_motor : PMSMParams, optional
        True motor of the plant (robustness runs); default the nominal one.
    servo : ServoConfig, optional
        Servo to use instead of :func:`section6_servo_config`.
    name : str
        Label of the run.
    **servo_options
        Further keywords of :func:`section6_servo_config`.

    Returns
    -------
    Scenario
    """
    if servo is None:
        servo = section6_servo_config(algorithm, gain_scale, **servo_options)
    return Scenario(servo=servo, motor=plant_motor, duration_s=duration_s,
                    speed_ref_rpm=Step(t_step_s, 0.0, step_rpm), load_torque_N_m=load_torque_N_m,
                    name=name or f"{algorithm}-adrc K={gain_scale:g} step {step_rpm:g} r/min")

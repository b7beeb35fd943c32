"""Parameters of the ``controller`` node and their mapping onto the core configurations.

The node holds no control math: :func:`servo_config` turns the parameter values into the
``ServoConfig`` of ``ifoadrc_core.simulation.SpeedServo`` (the same builders as the in-process
Section VI study, so default parameters give exactly ``section6_servo_config("ifo")``), and
:func:`stability_reason` runs the exact discrete-time check of ``ifoadrc_core.analysis``
(``discrete_loop_stability``: eigenvalues of the implemented speed-loop controller's linear
realization closed around the ZOH of the nominal plant `eq_45`).
"""
from __future__ import annotations

import math
from dataclasses import fields, replace
from typing import Any, Mapping

import numpy as np
from threadpoolctl import threadpool_limits

from ifoadrc_core.analysis import plant_ss_zoh
from ifoadrc_core.fractional import DEFAULT_MEMORY as DEFAULT_GL_MEMORY
from ifoadrc_core.statespace import discrete_stability, feedback_compose
from ifoadrc_core.controllers import ADRCController, CurrentLoopConfig, ServoConfig
from ifoadrc_core.plants import MOTOR_60ST_M00630C, PMSMParams, SpeedLoopScaling, speed_loop_plant
from ifoadrc_core.observers import ESO_OUSTALOUP_BAND_RAD_S
from ifoadrc_core.presets import (ACCURATE_OBSERVER, PAPER_SCALING, PAPER_SECTION5_OBSERVER, PAPER_SECTION6_OBSERVER,
                                  SECTION6, section6_adrc_config)
from ifoadrc_core.simulation import Piecewise
from ifoadrc_core.validation import ALGORITHMS, check_rated_speed

from ._watchdog import WatchdogLimits
from .parameters import Spec

__all__ = ["CONTROLLER_SPECS", "snapshot_values", "PRESETS", "PRESET_PARAMETERS", "FROM_PRESET", "observer_options",
           "servo_config", "controller_config", "nominal_motor", "stability_reason", "servo_changes", "ALGORITHMS",
           "reference_profile", "check_speed", "speed_loop", "lti_adrc_config", "nominal_plant", "GL_MEMORY_MAX",
           "CHECK_STATES_MAX", "stability_realization", "watchdog_limits"]

_M = MOTOR_60ST_M00630C
_S = PAPER_SCALING

_MOTOR_FIELDS = (  # nominal model of the controller (read-only: the current loop is tuned on it)
    ("rs_ohm", "stator resistance R_s", "ohm", 1e-6, 1e4),
    ("ld_H", "d-axis inductance L_d", "H", 1e-9, 10.0),
    ("lq_H", "q-axis inductance L_q", "H", 1e-9, 10.0),
    ("psi_f_Wb", "PM flux linkage psi_f", "Wb", 1e-6, 100.0),
    ("j_kg_m2", "total inertia J", "kg*m^2", 1e-9, 1e3),
    ("b_N_m_s", "viscous friction B", "N*m*s/rad", 0.0, 1e3),
    ("u_dc_V", "DC-bus voltage U_dc", "V", 1e-3, 1e5),
    ("rated_speed_rpm", "rated speed (|speed_ref| limit)", "r/min", 1.0, 1e6),
    ("current_limit_A", "current limit |i_dq*|", "A", 1e-6, 1e5),
)

#: Largest ``fo_gl_memory`` the node admits. The stability check builds the closed loop's dense
#: realization (each Grünwald–Letnikov operator a shift register of M - 1 states, five operators
#: for the IFO-ESO) and computes all its eigenvalues, O(states^3): memory 1000 took 75-107 s, 64
#: keeps the check's realization under :data:`CHECK_STATES_MAX` states.
GL_MEMORY_MAX = 64
#: Bound on the number of states of the closed-loop realization the stability check builds (the
#: largest admissible configuration: IFO-ESO, ``fo_method gl`` at :data:`GL_MEMORY_MAX`).
CHECK_STATES_MAX = 400

#: Value of a string parameter of :data:`PRESET_PARAMETERS` that takes the preset's value.
FROM_PRESET = "preset"
#: Observer presets of the node: ``accurate`` (``presets.ACCURATE_OBSERVER``, the discretization that
#: realizes the design; the default) and ``paper`` (the paper's IRID: order 5 for plant=pmsm,
#: ``PAPER_SECTION6_OBSERVER``, order 7 for plant=lti, ``PAPER_SECTION5_OBSERVER``).
PRESETS = ("accurate", "paper")
#: The parameters a preset sets when they are left at their "from the preset" value
#: (``preset`` for strings, 0 for numbers); an explicit value wins over the preset.
PRESET_PARAMETERS = ("fo_method", "fo_order", "fo_realization", "fo_band_low_rad_s", "fo_band_high_rad_s")


def _preset_values(preset: str, plant: str) -> dict[str, Any]:
    """The values ``preset`` gives the parameters of :data:`PRESET_PARAMETERS`."""
    obs = ACCURATE_OBSERVER if preset == "accurate" else (
        PAPER_SECTION5_OBSERVER if plant == "lti" else PAPER_SECTION6_OBSERVER)
    lo, hi = dict(obs["fractional_options"]).get("band", ESO_OUSTALOUP_BAND_RAD_S)
    return {"fo_method": obs["method"], "fo_order": obs["order"], "fo_realization": obs["realization"],
            "fo_band_low_rad_s": lo, "fo_band_high_rad_s": hi}


def observer_options(v: Mapping[str, Any]) -> dict[str, Any]:
    """The FO/IFO-ESO discretization the parameter values select.

    Each parameter of :data:`PRESET_PARAMETERS` left at its "from the preset" value (``preset``,
    0) takes the value of the ``preset`` parameter; an explicit value wins, at start-up and when
    ``preset`` is changed live. ``fo_irid_window`` (0: Chen's 200 samples) is never set by a preset.

    Parameters
    ----------
    v : mapping of str to Any
        Controller parameter values.

    Returns
    -------
    dict
        ``method``, ``order``, ``realization`` and ``fractional_options`` for
        ``presets.section6_adrc_config`` (the Oustaloup band, the IRID window).
    """
    p = _preset_values(v["preset"], v["plant"])
    got = {k: (p[k] if v[k] in (FROM_PRESET, 0, 0.0) else v[k]) for k in PRESET_PARAMETERS}
    method = got["fo_method"]
    if method == "oustaloup":
        lo, hi = float(got["fo_band_low_rad_s"]), float(got["fo_band_high_rad_s"])
        if not lo < hi:
            raise ValueError(f"fo_band_low_rad_s={lo!r} is out of range: the Oustaloup band needs "
                             f"fo_band_low_rad_s < fo_band_high_rad_s = {hi!r} rad/s")
        opts: tuple = (("band", (lo, hi)),)
    elif method == "irid" and int(v["fo_irid_window"]):
        opts = (("window", int(v["fo_irid_window"])),)
    elif method == "gl":
        opts = (("memory", int(v["fo_gl_memory"])),)
    else:
        opts = ()
    return {"method": method, "order": int(got["fo_order"]), "realization": got["fo_realization"],
            "fractional_options": opts}


CONTROLLER_SPECS: tuple[Spec, ...] = (
    Spec("plant", "pmsm", "plant the controller is configured for: PMSM servo (speed + current loop) or the "
         "Section V LTI plant (ADRC only, every tick)", choices=("pmsm", "lti"), read_only=True),
    Spec("lti.a", [0.0, 26.08], "nominal LTI plant b/(s^2 + a_1 s + a_0): (a_0, a_1) (plant=lti)", read_only=True),
    Spec("lti.b", 383.635, "nominal LTI plant gain b (plant=lti)", "", -1e12, 1e12, read_only=True),
    Spec("rate_hz", 16000.0, "current-loop rate = plant rate (the lockstep tick is 1/rate_hz)", "Hz",
         100.0, 100000.0, read_only=True),
    Spec("timing", "lockstep", "the plant's timing; when the measurement stamps show another period than "
         "1/rate_hz, lockstep stops the node (exit 1), realtime warns on /diagnostics (ifoadrc stack --timing "
         "sets both nodes)", choices=("lockstep", "realtime"), read_only=True),
    Spec("speed_loop_divider", 2, "current-loop ticks per speed-loop sample (2: 8 kHz at 16 kHz)", "",
         1, 64, read_only=True),
    Spec("iq_unit", "A", "unit of the speed-loop output i_q*: amperes or per unit of 1/K_2",
         choices=("A", "pu"), read_only=True),
    Spec("algorithm", "ifo", "speed-loop ADRC (switch live, bumpless)", choices=ALGORITHMS),
    Spec("gain_scale", 1.0, "K of Section VI: multiplies io.kp, fo.kp and ifo.kp", "", 0.01, 100.0),
    Spec("io.kp", SECTION6["kip"], "K_ip of the IO-ADRC PD C_pd = K_ip (1 + K_id s) (eq_13)", "", 0.0, 1e9),
    Spec("io.kd", SECTION6["kid_s"], "K_id of the IO-ADRC PD", "s", 0.0, 10.0),
    Spec("fo.kp", SECTION6["kfp"], "K_fp of the FO-ADRC P law (eq:CP)", "", 0.0, 1e9),
    Spec("ifo.kp", SECTION6["kfp"], "K_fp of the IFO-ADRC P law (eq:CP)", "", 0.0, 1e9),
    Spec("omega_o", SECTION6["omega_o_rad_s"], "observer bandwidth omega_o (beta_i = C(n+1,i) omega_o^i)",
         "rad/s", 1.0, 1e6),
    Spec("gamma", SECTION6["gamma"], "fractional order gamma of the FO/IFO-ESO", "", 0.01, 0.99,
         constraints="admitted: m-1 < n*gamma < m with n = observer order = m = plant order, and for ifo also "
                     "gamma > m/(n+1); i.e. for this node's n = m = 2: 0.5 < gamma < 1 (fo), 2/3 < gamma < 1 "
                     "(ifo); not used by io"),
    Spec("b0", 0.0, "nominal gain b0 of the speed loop; 0 = from the nominal motor (eq_45 numerator)",
         "1/(A*s^2) per unit speed", 0.0, 1e12),
    Spec("preset", "accurate", "FO/IFO-ESO discretization: accurate (Oustaloup 7 on [0.01, 1e4] rad/s, integral "
         "realization: realizes the design) or paper (the paper's IRID, faithful: order 5 for plant=pmsm as in "
         "Section VI, 7 for plant=lti as in Section V); it sets fo_method, fo_order, fo_realization, fo_band_* "
         "where they are left at preset/0, an explicit value wins", choices=PRESETS),
    Spec("fo_method", FROM_PRESET, "discretization of s^r (preset: the preset's)",
         choices=(FROM_PRESET, "irid", "oustaloup", "gl")),
    Spec("fo_order", 0, "order of the s^r discretization (0: the preset's)", "", 0, 12,
         constraints="2..12 or 0"),
    Spec("fo_realization", FROM_PRESET, "realization of 1/s^gamma: faithful (direct fit, finite DC gain, as in the "
         "paper) or integral ((1/s) s^(1-gamma), keeps integral action); preset: the preset's",
         choices=(FROM_PRESET, "faithful", "integral")),
    Spec("fo_band_low_rad_s", 0.0, "lower edge w_b of the Oustaloup band (fo_method oustaloup; 0: the preset's)",
         "rad/s", 0.0, 1e9),
    Spec("fo_band_high_rad_s", 0.0, "upper edge w_h of the Oustaloup band (fo_method oustaloup; 0: the preset's)",
         "rad/s", 0.0, 1e9),
    Spec("fo_irid_window", 0, "IRID window in samples (fo_method irid; 0: Chen's 200)", "", 0, 100000),
    Spec("fo_gl_memory", GL_MEMORY_MAX, "Grünwald–Letnikov memory M in samples (fo_method gl); at most "
         f"{GL_MEMORY_MAX} so that the exact stability check of a set stays well under a second", "", 10,
         GL_MEMORY_MAX),
    Spec("current_loop.bandwidth_rad_s", 5000.0, "current-loop bandwidth alpha (k_p = alpha L, k_i = alpha R)",
         "rad/s", 1.0, 1e7),
    Spec("current_loop.kp_d", 0.0, "explicit d-axis proportional gain (0 = from the bandwidth)", "V/A", 0.0, 1e6),
    Spec("current_loop.ki_d", 0.0, "explicit d-axis integral gain (0 = from the bandwidth)", "V/(A*s)", 0.0, 1e9),
    Spec("current_loop.kp_q", 0.0, "explicit q-axis proportional gain (0 = from the bandwidth)", "V/A", 0.0, 1e6),
    Spec("current_loop.ki_q", 0.0, "explicit q-axis integral gain (0 = from the bandwidth)", "V/(A*s)", 0.0, 1e9),
    Spec("current_loop.current_limit_A", 0.0, "limit of |i_dq*| and of the speed-loop output "
         "(0 = motor.current_limit_A)", "A", 0.0, 1e5),
    Spec("current_loop.voltage_limit_V", 0.0, "limit of |u_dq| (0 = U_dc/sqrt 3)", "V", 0.0, 1e5),
    Spec("current_loop.decoupling", True, "dq decoupling feed-forward"),
    Spec("ideal_current_loop", False, "command the currents (G_i = 1) instead of voltages", read_only=True),
    Spec("allow_over_rated_speed", False, "accept |speed_ref| above motor.rated_speed_rpm"),
    Spec("scaling.speed_base_rpm", _S.speed_base_rpm, "1/K_1: r/min per unit of speed", "r/min", 1e-3, 1e7,
         read_only=True),
    Spec("scaling.current_base_A", _S.current_base_A, "1/K_2: amperes per unit of current", "A", 1e-6, 1e5,
         read_only=True),
    Spec("scaling.speed_filter_tc_s", _S.speed_filter_tc_s, "T_i of the speed feedback filter (nominal model)",
         "s", 1e-6, 10.0, read_only=True),
    *(Spec(f"motor.{name}", float(getattr(_M, name)), f"nominal {what}", unit, lo, hi, read_only=True)
      for name, what, unit, lo, hi in _MOTOR_FIELDS),
    Spec("motor.pole_pairs", _M.pole_pairs, "nominal pole pairs p", "", 1, 100, read_only=True),
    Spec("reference.initial_rpm", 0.0, "speed reference before reference.times_s[0]", "r/min", -1e6, 1e6),
    Spec("reference.times_s", [0.0], "simulation times of the reference steps", "s"),
    Spec("reference.values_rpm", [0.0], "reference from each time on (a speed_ref message overrides)", "r/min"),
    Spec("realtime.priority", 0, "SCHED_FIFO priority of the node's executor thread (0: normal scheduling; needs "
         "CAP_SYS_NICE)", "", 0, 99, read_only=True),
    Spec("stability_check", True, "reject parameter sets the discrete-time stability check finds unstable"),
    Spec("measurement.max_bad_samples", 16, "consecutive bad measurements (unreadable, other names or lengths, "
         "not finite) after which the safe output (zero command) replaces the control until a good one arrives; "
         "a single bad one is dropped and answered with the last good sample", "", 1, 1000000),
    Spec("watchdog.speed_factor", 2.0, "fault when |speed| exceeds this multiple of max(motor.rated_speed_rpm, "
         "|reference|) (plant=pmsm)", "", 1.0, 1e6),
    Spec("watchdog.current_factor", 2.0, "fault when the measured |i_dq| exceeds this multiple of the current limit "
         "(plant=pmsm)", "", 1.0, 1e6),
    Spec("watchdog.saturation_time_s", 0.5, "fault when |i_q*| stays at the current limit longer than this "
         "(0: not checked; a step from rest to 3000 r/min holds it there for at most 0.04 s: tools/saturation_time.py)", "s", 0.0, 1e6),
    Spec("fault.clear", False, "set true to clear a watchdog fault: the controller's state is reset and control "
         "resumes (the node sets it back to false)"),
    Spec("estimates_every", 1, "publish estimates every n-th speed-loop sample (0 = never)", "", 0, 1000000),
    Spec("min_command_subscribers", 0, "subscribe to 'measurement' (so a plant waiting for its subscribers "
         "starts) only once 'command' has this many matched subscribers (--record: 2, plant and recorder)", "", 0,
         100, read_only=True),
    Spec("min_estimates_subscribers", 0, "subscribe to 'measurement' only once 'estimates' has this many matched "
         "subscribers (--record: 1, the recorder)", "", 0, 100, read_only=True),
)


def snapshot_values(snapshot: Mapping[str, Any]) -> dict[str, Any]:
    """Controller parameter values of a recorded snapshot, also from bags older than ``preset``.

    A controller without ``preset`` ran ``fo_method``/``fo_order`` as given, the ``faithful``
    realization and ``discretize``'s own Oustaloup band (0.01, 0.8 pi/ts) at the speed-loop period;
    parameters newer than the snapshot take those values, every other missing one its default.

    Parameters
    ----------
    snapshot : mapping of str to Any
        Parameter values as recorded (``ifoadrc_core.bags`` parameter snapshot).

    Returns
    -------
    dict of str to Any
    """
    v = {s.name: s.default for s in CONTROLLER_SPECS} | dict(snapshot)
    if "fo_gl_memory" not in snapshot:  # older controllers ran gl with discretize's default memory
        v["fo_gl_memory"] = DEFAULT_GL_MEMORY
    if "preset" not in snapshot:
        ts = int(v["speed_loop_divider"]) / float(v["rate_hz"]) if v["plant"] == "pmsm" else 1.0 / float(v["rate_hz"])
        v.update(preset="paper", fo_realization="faithful", fo_band_low_rad_s=0.01,
                 fo_band_high_rad_s=0.8 * math.pi / ts)
    return v


def nominal_motor(v: Mapping[str, Any]) -> PMSMParams:
    """The controller's nominal motor model.

    Parameters
    ----------
    v : mapping of str to Any
        Controller parameter values.

    Returns
    -------
    PMSMParams
        ``MOTOR_60ST_M00630C`` with the ``motor.*`` values.
    """
    kw = {name: float(v[f"motor.{name}"]) for name, *_ in _MOTOR_FIELDS}
    return replace(_M, pole_pairs=int(v["motor.pole_pairs"]), **kw)


def _scaling(v: Mapping[str, Any]) -> SpeedLoopScaling:
    return replace(_S, speed_base_rpm=float(v["scaling.speed_base_rpm"]),
                   current_base_A=float(v["scaling.current_base_A"]),
                   speed_filter_tc_s=float(v["scaling.speed_filter_tc_s"]))


def servo_config(v: Mapping[str, Any]) -> ServoConfig:
    """The speed servo the parameter values describe (``plant=pmsm``).

    Parameters
    ----------
    v : mapping of str to Any
        Values of every parameter of :data:`CONTROLLER_SPECS`.

    Returns
    -------
    ServoConfig
        Speed loop (IO/FO/IFO-ADRC at ``rate_hz/speed_loop_divider``) and dq PI current loop at
        ``rate_hz``; ``ValueError`` naming a bad field.
    """
    motor, scaling = nominal_motor(v), _scaling(v)
    rate = float(v["rate_hz"])
    speed_rate = rate / int(v["speed_loop_divider"])
    ilim = float(v["current_loop.current_limit_A"]) or motor.current_limit_A
    alg = v["algorithm"]
    kfp = float(v["ifo.kp"] if alg == "ifo" else v["fo.kp"])
    adrc = section6_adrc_config(
        alg, float(v["gain_scale"]), motor=motor, scaling=scaling, iq_unit=v["iq_unit"],
        b0=float(v["b0"]) or None, omega_o_rad_s=float(v["omega_o"]), gamma=float(v["gamma"]),
        **observer_options(v), kfp=kfp, kip=float(v["io.kp"]),
        kid_s=float(v["io.kd"]), speed_loop_rate_hz=speed_rate, current_limit_A=ilim)
    gains = {f"{k}_V_per_A" + ("_s" if k.startswith("ki") else ""): float(v[f"current_loop.{k}"]) or None
             for k in ("kp_d", "ki_d", "kp_q", "ki_q")}
    cl = CurrentLoopConfig.from_motor(
        motor, ts_s=1.0 / rate, bandwidth_rad_s=float(v["current_loop.bandwidth_rad_s"]), current_limit_A=ilim,
        voltage_limit_V=float(v["current_loop.voltage_limit_V"]) or motor.voltage_limit_V,
        decoupling=bool(v["current_loop.decoupling"]), **gains)
    return ServoConfig(current_loop=cl, speed_loop=adrc, current_loop_rate_hz=rate, speed_loop_rate_hz=speed_rate,
                       scaling=scaling, iq_unit=v["iq_unit"], rated_speed_rpm=motor.rated_speed_rpm,
                       allow_over_rated_speed=bool(v["allow_over_rated_speed"]),
                       ideal_current_loop=bool(v["ideal_current_loop"]),
                       label=f"{alg}-adrc K={float(v['gain_scale']):g}")


def lti_adrc_config(v: Mapping[str, Any]):
    """The ADRC of the Section V loop (``plant=lti``): every tick at ``rate_hz``, no output limit.

    Parameters
    ----------
    v : mapping of str to Any
        Controller parameter values (``lti.a`` must have two entries).

    Returns
    -------
    ADRCConfig
    """
    a = tuple(float(x) for x in v["lti.a"])
    if len(a) != 2:
        raise ValueError(f"lti.a={list(a)!r} is out of range: the LTI plant is b/(s^2 + a_1 s + a_0), give (a_0, a_1)")
    alg = v["algorithm"]
    return section6_adrc_config(
        alg, float(v["gain_scale"]), b0=float(v["b0"]) or float(v["lti.b"]), omega_o_rad_s=float(v["omega_o"]),
        gamma=float(v["gamma"]), **observer_options(v),
        kfp=float(v["ifo.kp"] if alg == "ifo" else v["fo.kp"]), kip=float(v["io.kp"]), kid_s=float(v["io.kd"]),
        speed_loop_rate_hz=float(v["rate_hz"]), current_limit_A=math.inf)


def controller_config(v: Mapping[str, Any]):
    """What the controller node hosts.

    Parameters
    ----------
    v : mapping of str to Any
        Controller parameter values.

    Returns
    -------
    ServoConfig or ADRCConfig
        :func:`servo_config` (``plant=pmsm``) or :func:`lti_adrc_config` (``plant=lti``).
    """
    return lti_adrc_config(v) if v["plant"] == "lti" else servo_config(v)


def nominal_plant(v: Mapping[str, Any], cfg) -> tuple[float, tuple[float, float], Any, str, str]:
    """The nominal plant the speed-loop ADRC is checked against, and what to call it.

    Parameters
    ----------
    v : mapping of str to Any
        Controller parameter values.
    cfg : ServoConfig or ADRCConfig
        The configuration of :func:`controller_config`.

    Returns
    -------
    tuple
        ``(b, (a_0, a_1), adrc, label, what)``: ``G(s) = b/(s^2 + a_1 s + a_0)`` (`eq_45` for the
        PMSM speed loop, ``lti.*`` for plant=lti), the ``ADRCConfig``, its label and the plant's name.
    """
    if isinstance(cfg, ServoConfig):
        num, den = speed_loop_plant(nominal_motor(v), _scaling(v), cfg.iq_unit)
        return float(num[0]), (float(den[2]), float(den[1])), cfg.speed_loop, cfg.label, "speed-loop plant"
    a0, a1 = (float(x) for x in v["lti.a"])
    return float(v["lti.b"]), (a0, a1), cfg, f"{cfg.kind}-adrc K={float(v['gain_scale']):g}", "LTI plant"


def stability_realization(v: Mapping[str, Any], cfg) -> np.ndarray:
    """State matrix of the closed loop the stability check examines.

    The implemented speed-loop controller's linear realization closed around the ZOH of the
    nominal plant (`eq_45` for the PMSM speed loop); at most :data:`CHECK_STATES_MAX` states for
    every admissible parameter set (``fo_gl_memory`` <= :data:`GL_MEMORY_MAX`).

    Parameters
    ----------
    v : mapping of str to Any
        Controller parameter values (the nominal plant).
    cfg : ServoConfig or ADRCConfig
        The configuration of :func:`controller_config`.

    Returns
    -------
    ndarray, shape (k, k)
    """
    b, (a0, a1), adrc, _, _ = nominal_plant(v, cfg)
    return feedback_compose(ADRCController(adrc).linear_realization(), plant_ss_zoh(b, (a0, a1), adrc.ts_s))[0]


def stability_reason(v: Mapping[str, Any], cfg) -> str | None:
    """The exact discrete-time stability check of a configuration.

    The eigenvalues of :func:`stability_realization` (a ``ValueError`` when it would exceed
    :data:`CHECK_STATES_MAX` states: the check never runs unbounded), computed with one BLAS
    thread (multi-threaded LAPACK on this small matrix contends with the node's executor and
    other processes: 0.5-6 s instead of 0.1 s measured for the largest admissible realization).

    Parameters
    ----------
    v : mapping of str to Any
        Controller parameter values (the nominal plant).
    cfg : ServoConfig or ADRCConfig
        The configuration of :func:`controller_config`.

    Returns
    -------
    str or None
        Why the loop is unstable (spectral radius >= 1); None when it is stable.
    """
    b, (a0, a1), adrc, label, what = nominal_plant(v, cfg)
    A = stability_realization(v, cfg)
    if A.shape[0] > CHECK_STATES_MAX:
        raise ValueError(f"the stability check's realization has {A.shape[0]} states, more than the "
                         f"{CHECK_STATES_MAX} it admits")
    ts = adrc.ts_s
    with threadpool_limits(limits=1, user_api="blas"):  # threaded BLAS on a loaded machine: 5-50x slower
        res = discrete_stability(A)
    if res.stable:
        return None
    return (f"rule 'discrete-time closed-loop stability': {label} with the nominal {what} "
            f"G(s) = {b:.6g}/(s^2 + {a1:.6g} s + {a0:.6g}) (ZOH, ts = {ts:g} s) is unstable: spectral radius "
            f"{res.spectral_radius:.6f} >= 1")


def watchdog_limits(v: Mapping[str, Any], cfg) -> WatchdogLimits:
    """The watchdog limits the parameter values set (``_watchdog``).

    Parameters
    ----------
    v : mapping of str to Any
        Controller parameter values.
    cfg : ServoConfig or ADRCConfig
        The configuration of :func:`controller_config` (its current limit; none for plant=lti).

    Returns
    -------
    WatchdogLimits
    """
    ilim = cfg.current_loop.current_limit_A if isinstance(cfg, ServoConfig) else math.inf
    return WatchdogLimits(speed_factor=float(v["watchdog.speed_factor"]),
                          rated_speed_rpm=float(v["motor.rated_speed_rpm"]), current_limit_A=ilim,
                          current_factor=float(v["watchdog.current_factor"]),
                          saturation_time_s=float(v["watchdog.saturation_time_s"]))


def servo_changes(old, new) -> dict[str, Any]:
    """Keyword changes that turn the hosted controller configured with ``old`` into ``new``.

    Parameters
    ----------
    old, new : ServoConfig or ADRCConfig

    Returns
    -------
    dict of str to Any
        ``SpeedServo.schedule`` keywords (ServoConfig) or ``ADRCController.reconfigure`` keywords
        (ADRCConfig); empty when nothing changes.
    """
    ch: dict[str, Any] = {}
    if not isinstance(new, ServoConfig):
        if new != old:
            ch.update(eso=new.eso, kp=new.kp, kd=new.kd, u_min=new.u_min, u_max=new.u_max)
        return ch
    if new.speed_loop != old.speed_loop:
        s = new.speed_loop
        ch.update(eso=s.eso, kp=s.kp, kd=s.kd, u_min=s.u_min, u_max=s.u_max)
    for f in fields(CurrentLoopConfig):
        a, b = getattr(old.current_loop, f.name), getattr(new.current_loop, f.name)
        if a != b:
            ch[f.name] = b
    for name in ("rated_speed_rpm", "allow_over_rated_speed", "i_d_ref_A"):
        if getattr(old, name) != getattr(new, name):
            ch[name] = getattr(new, name)
    return ch


def reference_profile(v: Mapping[str, Any]) -> Piecewise:
    """The speed reference the ``reference.*`` parameters describe.

    Parameters
    ----------
    v : mapping of str to Any
        Controller parameter values.

    Returns
    -------
    Piecewise
        ``reference.initial_rpm`` before ``reference.times_s[0]``, then ``reference.values_rpm``
        (r/min; ``ValueError`` when it exceeds the rated speed of the PMSM).
    """
    ref = Piecewise(tuple(v["reference.times_s"]), tuple(v["reference.values_rpm"]), float(v["reference.initial_rpm"]))
    check_speed(v, max((abs(x) for x in (ref.initial, *ref.values)), default=0.0), "reference.values_rpm")
    return ref


def speed_loop(cfg):
    """The ADRC configuration of a ``ServoConfig`` (PMSM) or the ``ADRCConfig`` itself (LTI).

    Parameters
    ----------
    cfg : ServoConfig or ADRCConfig

    Returns
    -------
    ADRCConfig
    """
    return getattr(cfg, "speed_loop", cfg)


def check_speed(v: Mapping[str, Any], speed_rpm: float, name: str) -> None:
    """``ValueError`` when ``speed_rpm`` (of parameter or topic ``name``) exceeds the rated speed.

    Parameters
    ----------
    v : mapping of str to Any
        Controller parameter values (``motor.rated_speed_rpm``, ``allow_over_rated_speed``, ``plant``).
    speed_rpm : float
        Speed in r/min; only checked for the PMSM.
    name : str
        What the speed comes from, named in the error.
    """
    if v["plant"] == "pmsm":
        check_rated_speed(name, speed_rpm, float(v["motor.rated_speed_rpm"]), bool(v["allow_over_rated_speed"]))

"""Default motor and the paper's speed-loop scaling (Section VI, `eq_100`, `eq_101`, `eq_45`).

The paper's motor table (`table_3`) is an image that is not available, so the default motor is
*assembled* from two kinds of sources and says which value comes from where:

* catalog class of the 60ST-M00630 (60 mm frame, 220 V, 200 W, 3000 r/min, 0.637 N·m rated,
  1.5 A rms rated, 4 pole pairs, R = 11.6 Ω, L = 22 mH, rotor inertia 0.17e-4 kg·m²; values from
  a public table of a sensorless-control study that used this motor). The "C" suffix is not
  documented there: these are **assumptions** for the 60ST-M00630C.
* the paper's speed-loop plant `eq_45`, G(s) = 2380.9 / (s² + 138.1 s + 3819.7), which pins only
  two mechanical ratios (see :func:`speed_loop_plant`):

      375 C_m K_1 / (T_i GD²) = K_1 K_v C_m / (T_i J) = 2380.9        ->  C_m / J = 2991.93 1/(A s²)
      s² + (1/T_i + B/J) s + B/(T_i J)                                ->  B / J  ≈ 38.2 1/s

  (`eq_101` with GD²/375 = J π/30 and viscous torque B·ω = B·n/K_v; the paper's literal
  "K_v B n" would put K_v² = 91.2 into B in SI units.) The adopted factorization is
  (s + 100)(s + 38.18) = s² + 138.18 s + 3818.0 (+0.058 % and −0.045 % against the paper's
  138.1 and 3819.7; the paper's polynomial has roots 99.84 and 38.26, so no factorization with
  the filter pole 1/T_i = 100 rad/s matches both printed coefficients).

With ψ_f = 0.05 Wb (catalog torque constant 0.637 N·m / (1.5 A·√2) = 0.30 N·m per dq ampere,
amplitude-invariant Park transform, T_e = 1.5 p ψ_f i_q), the two ratios give the *total* inertia
J = 1.0027e-4 kg·m² (5.9× the catalog rotor inertia: motor plus the test bench's coupled load,
an assumption) and B = 3.828e-3 N·m·s/rad. Consequences to keep in mind: holding 1000 r/min needs
i_q = 1.34 A (0.95 A rms, 63 % of rated), holding 3000 r/min needs 4.0 A (190 % of rated): the
paper's B/J = 38 1/s is a heavily damped bench.

Units: the speed loop commands i_q* in **amperes** (``iq_unit="A"``, the input of `eq_45`, whose
numerator contains no K_2), so b0 = 2380.9. In per unit of K_2 = 1/9.9 (``iq_unit="pu"``, as
drawn in `figure_21`) the same loop has b0 = 9.9 · 2380.9 = 23570.9.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from pathlib import Path

from ..validation import cap_message, check_positive, safe_yaml
from ._pmsm_types import PMSMParams

__all__ = [
    "MOTOR_60ST_M00630C",
    "SpeedLoopScaling",
    "speed_loop_b0",
    "speed_loop_plant",
    "MOTOR_SOURCES",
    "KV_RPM_PER_RAD_S",
    "load_motor_yaml",
]

#: K_v of the paper: r/min per rad/s.
KV_RPM_PER_RAD_S = 30.0 / math.pi


@dataclass(frozen=True)
class SpeedLoopScaling:
    """Per-unit factors of the speed servo (`figure_21`, Section VI text).

    n_r = K_1 · n_f with n_f = n / (T_i s + 1) (r/min); i_qr = K_2 · i_q; u_q = K_0 · u_qr.

    Parameters
    ----------
    speed_base_rpm : 1/K_1 = 1200 r/min per unit of n_r.
    current_base_A : 1/K_2 = 9.9 A per unit of i_qr.
    voltage_base_V : K_0 = 20.3 (hardware factor; reported only: the current loop here works in
        volts and amperes, which is equivalent for any PI).
    speed_filter_tc_s : T_i = 0.01 s, speed feedback filter 1/(T_i s + 1).
    """

    speed_base_rpm: float = 1200.0
    current_base_A: float = 9.9
    voltage_base_V: float = 20.3
    speed_filter_tc_s: float = 0.01

    def __post_init__(self) -> None:
        for name in ("speed_base_rpm", "current_base_A", "voltage_base_V", "speed_filter_tc_s"):
            check_positive(name, getattr(self, name), "it")

    @property
    def k1(self) -> float:
        """K_1 (per unit of speed per r/min)."""
        return 1.0 / self.speed_base_rpm

    @property
    def k2(self) -> float:
        """K_2 (per unit of current per ampere)."""
        return 1.0 / self.current_base_A


_PAPER_SCALING = SpeedLoopScaling()  # the defaults are the paper's factors (``presets.PAPER_SCALING``)

_PSI_F = 0.05  # Wb: C_m = 1.5·4·ψ_f = 0.30 N·m/A = 0.637 N·m / (1.5 A rms · √2), rounded
_TORQUE_CONSTANT = 1.5 * 4 * _PSI_F
_CM_OVER_J = 2380.9 * _PAPER_SCALING.speed_filter_tc_s / (_PAPER_SCALING.k1 * KV_RPM_PER_RAD_S)
_J_TOTAL = _TORQUE_CONSTANT / _CM_OVER_J
_B_OVER_J = 38.18  # 1/s, adopted factorization (s + 100)(s + 38.18)

#: Default motor: 60ST-M00630C class with the test bench's inertia and friction from `eq_45`.
MOTOR_60ST_M00630C = PMSMParams(
    rs_ohm=11.6,
    ld_H=0.022,
    lq_H=0.022,
    psi_f_Wb=_PSI_F,
    pole_pairs=4,
    j_kg_m2=_J_TOTAL,
    b_N_m_s=_B_OVER_J * _J_TOTAL,
    coulomb_N_m=0.0,
    u_dc_V=311.0,
    rated_speed_rpm=3000.0,
    rated_torque_N_m=0.637,
    current_limit_A=3.0 * 1.5 * math.sqrt(2.0),
    name="60ST-M00630C (catalog class + eq_45 bench; assumed values)",
)

#: Where each default value comes from (printed by the Section VI report).
MOTOR_SOURCES: dict[str, str] = {
    "rs_ohm": "catalog class 60ST-M00630 (stator resistance 11.6 ohm, used as phase value)",
    "ld_H": "catalog class (stator inductance 22 mH), surface PM assumed: L_d = L_q",
    "lq_H": "catalog class (stator inductance 22 mH)",
    "psi_f_Wb": "catalog rated torque / rated current: 0.637 N·m / (1.5 A·sqrt 2) = 0.30 N·m/A = 1.5·p·psi_f",
    "pole_pairs": "catalog class (4 pole pairs)",
    "j_kg_m2": "eq_45: C_m/J = 2380.9·T_i/(K_1·K_v); total inertia (motor + bench load), assumption",
    "b_N_m_s": "eq_45: B/J = 38.18 1/s (adopted factorization (s+100)(s+38.18))",
    "coulomb_N_m": "not in the paper: 0 by default",
    "u_dc_V": "assumption: 220 V AC mains rectified, sqrt(2)·220 = 311 V",
    "rated_speed_rpm": "catalog class (3000 r/min)",
    "rated_torque_N_m": "catalog class (0.637 N·m)",
    "current_limit_A": "assumption: 3 x rated 1.5 A rms as a dq amplitude (catalog peak torque 1.91 N·m)",
}


def speed_loop_plant(
    motor: PMSMParams = MOTOR_60ST_M00630C, scaling: SpeedLoopScaling = _PAPER_SCALING, iq_unit: str = "A"
) -> tuple[list[float], list[float]]:
    """Speed-loop plant of `eq_45` in SI-consistent form, from i_q* (ideal current loop) to n_r.

        G(s) = K_1 K_v C_m / ((T_i s + 1)(J s + B)),   C_m = 1.5 p ψ_f

    Parameters
    ----------
    motor : PMSMParams
        The motor (C_m from ψ_f and p; J; B).
    scaling : SpeedLoopScaling
        K_1 and T_i (default: the paper's factors).
    iq_unit : {"A", "pu"}
        Input in amperes, or in per unit of ``scaling.current_base_A`` (the numerator times 1/K_2).

    Returns
    -------
    (num, den) : tuple of list of float
        Coefficients, highest power first, den monic; output n_r (per unit of speed).
    """
    kt = motor.torque_constant_N_m_per_A
    ti = scaling.speed_filter_tc_s
    gain = scaling.k1 * KV_RPM_PER_RAD_S * kt / (ti * motor.j_kg_m2) * _unit_factor(iq_unit, scaling)
    a_m = motor.b_N_m_s / motor.j_kg_m2
    return [gain], [1.0, 1.0 / ti + a_m, a_m / ti]


def speed_loop_b0(
    motor: PMSMParams = MOTOR_60ST_M00630C, scaling: SpeedLoopScaling = _PAPER_SCALING, iq_unit: str = "A"
) -> float:
    """b0 of the speed-loop ADRC: the high-frequency gain (numerator) of :func:`speed_loop_plant`.

    Parameters
    ----------
    motor, scaling, iq_unit
        As in :func:`speed_loop_plant`.

    Returns
    -------
    float
        b0 (per unit of speed per unit of i_q* per s^2).
    """
    return speed_loop_plant(motor, scaling, iq_unit)[0][0]


def _unit_factor(iq_unit: str, scaling: SpeedLoopScaling) -> float:
    if iq_unit == "A":
        return 1.0
    if iq_unit == "pu":
        return scaling.current_base_A
    raise ValueError(f"iq_unit={iq_unit!r} is not allowed: choose 'A' (amperes) or 'pu' (per unit of K_2)")


def load_motor_yaml(path: str | Path, base: PMSMParams = MOTOR_60ST_M00630C) -> PMSMParams:
    """Load a motor from YAML: a mapping ``motor: {field: value}`` (or the fields at top level).

    Parameters
    ----------
    path : str or Path
        The YAML file.
    base : PMSMParams
        Values of the fields the file does not give.

    Returns
    -------
    PMSMParams

    Raises
    ------
    ValueError
        For unknown fields, a file that is not a mapping, or values out of range.
    """
    import yaml  # PyYAML is needed only to read motor files: the numeric core imports without it

    try:
        data = safe_yaml(Path(path).read_text()) or {}
    except yaml.YAMLError as exc:
        raise ValueError(f"motor file {path}: not valid YAML: {cap_message(exc, 160)}") from None
    if not isinstance(data, dict):
        raise ValueError(f"motor file {path}: expected a mapping, got {type(data).__name__}")
    data = data.get("motor", data)
    known = {f.name for f in fields(PMSMParams)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"motor file {path}: unknown field(s) {unknown}; allowed: {sorted(known)}")
    return replace(base, **data)

"""Typed data of the PMSM plant: motor and sensor parameters (validated), and the per-tick
measurement and command records (plain float fields, one per message entry)."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ..validation import check_nonneg, check_positive

__all__ = ["PMSMParams", "SensorParams", "PMSMMeasurement", "VoltageCommand", "CurrentCommand",
           "RPM_PER_RAD_S"]

RPM_PER_RAD_S = 30.0 / math.pi


@dataclass(frozen=True)
class PMSMParams:
    """Motor parameters (phase values, SI). Validated on construction.

    Parameters
    ----------
    rs_ohm : stator phase resistance R_s (Ω), > 0.
    ld_H, lq_H : d- and q-axis inductances L_d, L_q (H), > 0.
    psi_f_Wb : permanent-magnet flux linkage ψ_f (Wb, amplitude), > 0.
    pole_pairs : p, positive integer.
    j_kg_m2 : total inertia J on the shaft (kg·m²), > 0.
    b_N_m_s : viscous friction B (N·m·s/rad), >= 0.
    coulomb_N_m : Coulomb friction T_c (N·m), >= 0.
    u_dc_V : DC-bus voltage U_dc (V), > 0; the voltage limit is U_dc/√3.
    rated_speed_rpm : rated speed (r/min); references beyond it need an explicit allow flag.
    rated_torque_N_m : rated torque (N·m), informative.
    current_limit_A : largest |i_dq| the drive may command (A, dq amplitude), > 0.
    name : label.
    """

    rs_ohm: float
    ld_H: float
    lq_H: float
    psi_f_Wb: float
    pole_pairs: int
    j_kg_m2: float
    b_N_m_s: float
    coulomb_N_m: float = 0.0
    u_dc_V: float = 311.0
    rated_speed_rpm: float = 3000.0
    rated_torque_N_m: float = 0.637
    current_limit_A: float = 6.36
    name: str = "pmsm"

    def __post_init__(self) -> None:
        check_positive("rs_ohm", self.rs_ohm, "the stator resistance R_s", unit=" ohm")
        check_positive("ld_H", self.ld_H, "the d-axis inductance L_d", unit=" H")
        check_positive("lq_H", self.lq_H, "the q-axis inductance L_q", unit=" H")
        check_positive("psi_f_Wb", self.psi_f_Wb, "the flux linkage psi_f", unit=" Wb")
        p = self.pole_pairs
        if isinstance(p, bool) or not isinstance(p, int) or p < 1:
            raise ValueError(f"pole_pairs={p!r} is out of range: the number of pole pairs must be an integer >= 1")
        check_positive("j_kg_m2", self.j_kg_m2, "the inertia J", unit=" kg*m^2")
        check_nonneg("b_N_m_s", self.b_N_m_s, "the viscous friction B", unit=" N*m*s/rad")
        check_nonneg("coulomb_N_m", self.coulomb_N_m, "the Coulomb friction T_c", unit=" N*m")
        check_positive("u_dc_V", self.u_dc_V, "the DC-bus voltage U_dc", unit=" V")
        check_positive("rated_speed_rpm", self.rated_speed_rpm, "the rated speed", unit=" r/min")
        check_positive("rated_torque_N_m", self.rated_torque_N_m, "the rated torque", unit=" N*m")
        check_positive("current_limit_A", self.current_limit_A, "the current limit", unit=" A")

    @property
    def torque_constant_N_m_per_A(self) -> float:
        """C_m = 1.5 p ψ_f (N·m per dq ampere, i_d = 0)."""
        return 1.5 * self.pole_pairs * self.psi_f_Wb

    @property
    def voltage_limit_V(self) -> float:
        """Largest applied |u_dq| = U_dc/√3 (V)."""
        return self.u_dc_V / math.sqrt(3.0)

    @property
    def electrical_time_constant_s(self) -> float:
        """L_q / R_s (s)."""
        return self.lq_H / self.rs_ohm

    def scaled(self, **factors: float) -> "PMSMParams":
        """Copy with fields multiplied, e.g. ``scaled(j_kg_m2=2.0, rs_ohm=1.3)``.

        Parameters
        ----------
        **factors : float
            Field names and the factors they are multiplied by.

        Returns
        -------
        PMSMParams
        """
        return replace(self, **{k: getattr(self, k) * v for k, v in factors.items()})


@dataclass(frozen=True)
class SensorParams:
    """Sensor chain of the drive.

    Parameters
    ----------
    encoder_counts_per_rev : quantization of the mechanical angle (counts per revolution,
        e.g. 10000 for a 2500-line quadrature encoder); 0 = ideal angle.
    current_noise_std_A : standard deviation of the Gaussian noise on each measured dq current (A).
    speed_filter_tc_s : T_i of the speed feedback filter 1/(T_i s + 1) (s); 0 = no filter.
    seed : seed of the noise generator (same seed, same trace).
    """

    encoder_counts_per_rev: int = 0
    current_noise_std_A: float = 0.0
    speed_filter_tc_s: float = 0.01
    seed: int = 0

    def __post_init__(self) -> None:
        c = self.encoder_counts_per_rev
        if isinstance(c, bool) or not isinstance(c, int) or c < 0:
            raise ValueError(f"encoder_counts_per_rev={c!r} is out of range: it must be an integer >= 0 (0 = ideal)")
        check_nonneg("current_noise_std_A", self.current_noise_std_A, "the current noise", unit=" A")
        check_nonneg("speed_filter_tc_s", self.speed_filter_tc_s, "the speed filter time constant T_i", unit=" s")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int):
            raise ValueError(f"seed={self.seed!r} is not allowed: the noise seed must be an integer")


@dataclass(slots=True)
class PMSMMeasurement:
    """What the drive measures at one tick (plain floats; one field per message entry).

    t_s : sample time (s); angle_rad : cumulative mechanical angle (encoder, rad);
    speed_rpm : speed feedback n after the filter 1/(T_i s + 1) (r/min);
    speed_raw_rpm : unfiltered speed, angle difference over one period (r/min);
    i_d_A, i_q_A : measured dq currents (A).
    """

    t_s: float
    angle_rad: float
    speed_rpm: float
    speed_raw_rpm: float
    i_d_A: float
    i_q_A: float


@dataclass(slots=True)
class VoltageCommand:
    """dq voltage reference for the inverter (V)."""

    u_d_V: float
    u_q_V: float


@dataclass(slots=True)
class CurrentCommand:
    """dq currents imposed by an ideal current loop (A), G_i(s) = 1."""

    i_d_A: float
    i_q_A: float

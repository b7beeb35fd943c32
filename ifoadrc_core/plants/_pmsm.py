"""PMSM in the rotor (dq) frame with inverter, sensors and load (Section VI, `eq_100`, `eq_101`).

Continuous-time model (amplitude-invariant Park transform, SI units):

    L_d di_d/dt = u_d - R_s i_d + ω_e L_q i_q
    L_q di_q/dt = u_q - R_s i_q - ω_e L_d i_d - ω_e ψ_f          (`eq_100`: E = ω_e ψ_f = C_e n)
    T_e = 1.5 p (ψ_f i_q + (L_d - L_q) i_d i_q)
    J dω_m/dt = T_e - B ω_m - T_c sign(ω_m) - T_L(t)              (`eq_101` in SI, see ``plants._motors``)
    dθ_m/dt = ω_m,   ω_e = p ω_m

Inverter: average model; the applied voltage is the command projected onto the circle
|u_dq| <= U_dc/√3 (linear SVPWM range); an optional one-sample computation delay applies the
command of tick k during tick k+1. ``step(None)`` models the inverter with its gates off (see
:meth:`PMSM.step`). ``step(CurrentCommand(...))`` imposes the currents (ideal current loop,
G_i = 1, the assumption behind `eq_45`).

Integration (voltage and load torque held over the step, the load evaluated at the midpoint, so
ramps are exact; ``substeps`` steps per period):

* ``integrator="etd2"`` (default): the linear part x' = A x + B u of x = (i_d, i_q, ω_m, θ_m)
  (R_s, L, back-EMF ψ_f ω_e, torque 1.5 p ψ_f i_q, B, θ' = ω) is discretized exactly
  (Φ = e^{Ah} and its input integrals, computed once with ``scipy.linalg.expm``); the bilinear
  rest N(x) = (ω_e L_q i_q / L_d, -ω_e L_d i_d / L_q, 1.5 p (L_d - L_q) i_d i_q / J) enters by
  the second-order exponential Runge-Kutta scheme of Cox & Matthews (ETD2RK): predictor with N
  held, corrector with N varying linearly over the step. Exact where N = 0 (locked rotor,
  ideal-current mechanics); otherwise O(h^3) local error in the ω_e·i terms (tested against RK4).
* ``integrator="rk4"``: classic RK4 on the full nonlinear model (the reference integrator).

The ideal current mode integrates the (then linear) mechanics exactly. Coulomb friction uses the friction
sign of the start of the step, stops the rotor when ω_m would cross zero, and holds it while
|T_e - T_L| <= T_c (stick).

Sensors, sampled at the tick instants: encoder angle quantized to ``encoder_counts_per_rev``
(0: ideal); speed from the angle difference over one period (the average speed of the period);
the speed feedback filter 1/(T_i s + 1) of `figure_21` as y_k = a y_{k-1} + (1 - a) x_k,
a = exp(-ts/T_i); dq currents with seeded Gaussian noise.
"""
from __future__ import annotations

import math
import random
from dataclasses import fields, replace
from typing import Callable, Union

from ..validation import check_positive
from ._motors import MOTOR_60ST_M00630C
from ._pmsm_integration import etd2_advance, etd_tables, limit_voltage, rk4_advance, sense
from ._pmsm_types import RPM_PER_RAD_S, CurrentCommand, PMSMMeasurement, PMSMParams, SensorParams, VoltageCommand

__all__ = [
    "PMSM",
    "PMSMParams",
    "SensorParams",
    "PMSMMeasurement",
    "VoltageCommand",
    "CurrentCommand",
    "RPM_PER_RAD_S",
]

TWO_PI = 2.0 * math.pi

LoadTorque = Union[float, Callable[[float], float]]


class PMSM:
    """Sample-by-sample PMSM plant: ``reset()``, ``measure()``, ``step(command)``.

    Parameters
    ----------
    params : motor (default: ``ifoadrc_core.plants.MOTOR_60ST_M00630C``).
    sensors : sensor chain (default: ideal angle, no noise, T_i = 0.01 s).
    ts_s : plant period (s), default 62.5 µs (16 kHz).
    load_torque : T_L in N·m, a number or any function of time t_s -> N·m (see ``simulation``
        profiles); settable later through :meth:`reconfigure` (``load_torque=...``).
    computation_delay : apply each command one period late (DSP computation delay).
    substeps : integration steps per period (>= 1).
    integrator : "etd2" (exact linear part + ETD2RK for the bilinear terms) or "rk4".
    locked_rotor : hold ω_m = 0 (locked-rotor tests).
    initial_speed_rpm : speed after :meth:`reset`.
    """

    #: names of :meth:`log_row` entries (engine trace columns): true speed and currents at the tick,
    #: the voltage the inverter applied during the period that ended at the tick (NaN with an
    #: ideal current loop), the electromagnetic torque at the tick and the load of the next period
    LOG_FIELDS = ("speed_true_rpm", "i_d_true_A", "i_q_true_A", "u_d_V", "u_q_V", "torque_N_m", "load_N_m")

    def __init__(
        self,
        params: PMSMParams | None = None,
        sensors: SensorParams | None = None,
        ts_s: float = 62.5e-6,
        *,
        load_torque: LoadTorque = 0.0,
        computation_delay: bool = False,
        substeps: int = 1,
        locked_rotor: bool = False,
        initial_speed_rpm: float = 0.0,
        integrator: str = "etd2",
    ) -> None:
        if params is None:
            params = MOTOR_60ST_M00630C
        if not isinstance(params, PMSMParams):
            raise ValueError(f"params={params!r} is not allowed: expected a PMSMParams")
        check_positive("ts_s", ts_s, "the plant period", unit=" s")
        if isinstance(substeps, bool) or not isinstance(substeps, int) or substeps < 1:
            raise ValueError(f"substeps={substeps!r} is out of range: the integration substeps must be an integer >= 1")
        if integrator not in ("etd2", "rk4"):
            raise ValueError(f"integrator={integrator!r} is not allowed: choose 'etd2' or 'rk4'")
        self.integrator = integrator
        if not math.isfinite(initial_speed_rpm):
            raise ValueError(f"initial_speed_rpm={initial_speed_rpm!r} is out of range: it must be finite")
        self.params = params
        self.sensors = sensors if sensors is not None else SensorParams()
        self.ts_s = float(ts_s)
        self.substeps = substeps
        self.computation_delay = bool(computation_delay)
        self.locked_rotor = bool(locked_rotor)
        self.initial_speed_rpm = float(initial_speed_rpm)
        self._set_load(load_torque)
        self._build()
        self.reset()

    # ------------------------------------------------------------------ configuration
    def _set_load(self, load: LoadTorque) -> None:
        if callable(load):
            self._load_fn: Callable[[float], float] | None = load
            self._load_const = 0.0
        else:
            value = float(load)
            if not math.isfinite(value):
                raise ValueError(f"load_torque={load!r} is out of range: it must be a finite number (N*m) or a "
                                 f"function of time")
            self._load_fn = None
            self._load_const = value

    def _build(self) -> None:
        p, s = self.params, self.sensors
        h = self.ts_s / self.substeps
        pp = p.pole_pairs
        self._h = h
        # RK4 coefficients: di_d = ud/Ld - rd*id + cdq*w*iq ; di_q = uq/Lq - rq*iq - cqd*w*id - ce*w
        self._coef = (
            p.rs_ohm / p.ld_H,
            pp * p.lq_H / p.ld_H,
            p.rs_ohm / p.lq_H,
            pp * p.ld_H / p.lq_H,
            pp * p.psi_f_Wb / p.lq_H,
            1.5 * pp * p.psi_f_Wb / p.j_kg_m2,
            1.5 * pp * (p.ld_H - p.lq_H) / p.j_kg_m2,
            p.b_N_m_s / p.j_kg_m2,
            1.0 / p.j_kg_m2,
        )
        self._etd = (etd_tables(self._coef, h, 1.0), etd_tables(self._coef, h, 0.0))
        self._kt = 1.5 * pp * p.psi_f_Wb
        self._krel = 1.5 * pp * (p.ld_H - p.lq_H)
        self._inv_ld = 1.0 / p.ld_H
        self._inv_lq = 1.0 / p.lq_H
        self._ulim = p.voltage_limit_V
        self._ulim2 = self._ulim * self._ulim
        # exact mechanics for the ideal current mode
        a_m = p.b_N_m_s / p.j_kg_m2
        self._mech_decay = math.exp(-a_m * self.ts_s)
        self._mech_a = a_m
        tc = s.speed_filter_tc_s
        self._filt_a = math.exp(-self.ts_s / tc) if tc > 0 else 0.0
        self._filt_b = 1.0 - self._filt_a
        self._raw_gain = RPM_PER_RAD_S / self.ts_s
        self._fast = (self.integrator == "etd2" and self.substeps == 1 and not self.locked_rotor
                      and p.coulomb_N_m == 0.0)
        c = self._coef
        self._fast_tab = (1.0 / p.ld_H, 1.0 / p.lq_H, c[8])
        self._counts = s.encoder_counts_per_rev
        self._rad_per_count = TWO_PI / s.encoder_counts_per_rev if s.encoder_counts_per_rev else 0.0
        self._noise = s.current_noise_std_A

    def reconfigure(self, **changes: object) -> None:
        """Change motor fields (``PMSMParams`` names), sensor fields (``SensorParams`` names) or
        ``load_torque`` at a step boundary; the state (currents, speed, angle) is kept."""
        pnames = {f.name for f in fields(PMSMParams)}
        snames = {f.name for f in fields(SensorParams)}
        pch = {k: v for k, v in changes.items() if k in pnames}
        sch = {k: v for k, v in changes.items() if k in snames}
        unknown = sorted(set(changes) - pnames - snames - {"load_torque"})
        if unknown:
            raise ValueError(f"unknown plant parameter(s) {unknown}: allowed are load_torque, "
                             f"{sorted(pnames)} and {sorted(snames)}")
        params = replace(self.params, **pch) if pch else self.params
        sensors = replace(self.sensors, **sch) if sch else self.sensors
        if "load_torque" in changes:
            self._set_load(changes["load_torque"])  # type: ignore[arg-type]
        reseed = "seed" in sch
        self.params, self.sensors = params, sensors
        self._build()
        if reseed:
            self._rng = random.Random(self.sensors.seed)

    # ------------------------------------------------------------------ state
    def reset(self) -> None:
        """Rest state (or ``initial_speed_rpm``), zero currents, angle 0, t = 0, noise reseeded."""
        self._k = 0
        self._id = 0.0
        self._iq = 0.0
        self._w = 0.0 if self.locked_rotor else self.initial_speed_rpm / RPM_PER_RAD_S
        self._th = 0.0
        self._thq_prev = 0.0
        self._ud = 0.0
        self._uq = 0.0
        self._pending: VoltageCommand | CurrentCommand | None = VoltageCommand(0.0, 0.0)
        self._rng = random.Random(self.sensors.seed)
        self._speed_raw = self._w * RPM_PER_RAD_S
        self._speed_f = self._speed_raw
        self._id_m = self._id
        self._iq_m = self._iq
        self._sample_noise()

    def _sample_noise(self) -> None:
        if self._noise > 0.0:
            g = self._rng.gauss
            self._id_m = self._id + self._noise * g(0.0, 1.0)
            self._iq_m = self._iq + self._noise * g(0.0, 1.0)
        else:
            self._id_m = self._id
            self._iq_m = self._iq

    @property
    def t_s(self) -> float:
        """Time of the current state (s)."""
        return self._k * self.ts_s

    @property
    def tick(self) -> int:
        """Periods stepped since :meth:`reset`."""
        return self._k

    @property
    def omega_m_rad_s(self) -> float:
        """True mechanical speed (rad/s)."""
        return self._w

    @property
    def speed_rpm(self) -> float:
        """True speed (r/min)."""
        return self._w * RPM_PER_RAD_S

    @property
    def i_d_A(self) -> float:
        """True d-axis current (A)."""
        return self._id

    @property
    def i_q_A(self) -> float:
        """True q-axis current (A)."""
        return self._iq

    @property
    def angle_rad(self) -> float:
        """True cumulative mechanical angle (rad)."""
        return self._th

    @property
    def applied_voltage_V(self) -> tuple[float, float]:
        """(u_d, u_q) applied during the last step (after the inverter limit)."""
        return self._ud, self._uq

    @property
    def torque_N_m(self) -> float:
        """Electromagnetic torque T_e of the present currents (N·m)."""
        p = self.params
        return 1.5 * p.pole_pairs * (p.psi_f_Wb * self._iq + (p.ld_H - p.lq_H) * self._id * self._iq)

    def load_torque_at(self, t_s: float) -> float:
        """The load torque profile.

        Parameters
        ----------
        t_s : float
            Time (s).

        Returns
        -------
        float
            T_L(t) (N·m).
        """
        return self._load_fn(t_s) if self._load_fn is not None else self._load_const

    def set_state(self, *, i_d_A: float | None = None, i_q_A: float | None = None,
                  speed_rpm: float | None = None, angle_rad: float | None = None) -> None:
        """Overwrite parts of the true state (tests, initial conditions); sensors follow.

        Parameters
        ----------
        i_d_A, i_q_A : float, optional
            dq currents (A).
        speed_rpm : float, optional
            Mechanical speed (r/min).
        angle_rad : float, optional
            Cumulative mechanical angle (rad).
        """
        if i_d_A is not None:
            self._id = float(i_d_A)
        if i_q_A is not None:
            self._iq = float(i_q_A)
        if speed_rpm is not None:
            self._w = float(speed_rpm) / RPM_PER_RAD_S
            self._speed_raw = self._speed_f = float(speed_rpm)
        if angle_rad is not None:
            self._th = float(angle_rad)
            self._thq_prev = self._quantize(self._th)
        self._sample_noise()

    def log_row(self) -> tuple[float, float, float, float, float, float, float]:
        """The trace row at the present tick.

        Returns
        -------
        tuple of float
            The values of ``LOG_FIELDS`` (voltages: those of the last step; load: the value the
            next step applies).
        """
        i_d, i_q = self._id, self._iq
        fn = self._load_fn
        load = fn((self._k + 0.5) * self.ts_s) if fn is not None else self._load_const
        return (self._w * RPM_PER_RAD_S, i_d, i_q, self._ud, self._uq,
                self._kt * i_q + self._krel * i_d * i_q, load)

    # ------------------------------------------------------------------ per tick
    def measure(self) -> PMSMMeasurement:
        """Sensor values at the present tick (pure: calling it twice gives the same values).

        Returns
        -------
        PMSMMeasurement
        """
        return PMSMMeasurement(self._k * self.ts_s, self._thq_prev, self._speed_f, self._speed_raw,
                               self._id_m, self._iq_m)

    def step(self, command: VoltageCommand | CurrentCommand | None) -> None:
        """Advance one period ts with ``command`` held (zero-order hold).

        * ``VoltageCommand``: dq voltage reference; the inverter applies it limited to the circle
          |u| <= U_dc/√3 (radial projection).
        * ``CurrentCommand``: ideal current loop, the currents are imposed (G_i = 1).
        * ``None``: inverter disabled (gates off). While current flows, the free-wheeling diodes
          apply the largest voltage against it (-U_dc/√3 along i_dq) until it reaches zero; with
          zero current and |ω_e ψ_f| <= U_dc/√3 the diodes block (no torque, the rotor coasts);
          above that speed the bridge clamps the back-EMF (voltage U_dc/√3 along the q axis,
          a braking current flows).

        Parameters
        ----------
        command : VoltageCommand, CurrentCommand or None
            The command held over the period.
        """
        if self.computation_delay:
            command, self._pending = self._pending, command
        if self._fast and command.__class__ is VoltageCommand:
            # the common case: ETD2RK, one substep, free rotor without Coulomb friction (the
            # arithmetic of _integrate + _update_sensors with fewer branches)
            ud, uq = limit_voltage(command.u_d_V, command.u_q_V, self._ulim, self._ulim2)  # type: ignore[union-attr]
            self._ud = ud
            self._uq = uq
            inv_ld, inv_lq, inv_j = self._fast_tab
            fn = self._load_fn
            k = self._k
            tl = (fn((k + 0.5) * self.ts_s) if fn is not None else self._load_const) * inv_j
            i_d, i_q, w, th = etd2_advance(self._etd[0], self._coef, (self._id, self._iq, self._w, self._th),
                                           ud * inv_ld, uq * inv_lq, tl, 1.0, 1)
            self._id, self._iq, self._w, self._th = i_d, i_q, w, th
            self._k = k + 1
            self._thq_prev, self._speed_raw, self._speed_f = sense(th, self._thq_prev, self._rad_per_count,
                                                                   self._raw_gain, self._filt_a, self._filt_b,
                                                                   self._speed_f)
            sigma = self._noise
            if sigma > 0.0:
                g = self._rng.gauss
                self._id_m = i_d + sigma * g(0.0, 1.0)
                self._iq_m = i_q + sigma * g(0.0, 1.0)
            else:
                self._id_m = i_d
                self._iq_m = i_q
            return
        if command is None:
            self._step_disabled()
        elif command.__class__ is CurrentCommand:
            self._step_current(command.i_d_A, command.i_q_A)  # type: ignore[union-attr]
        else:
            ud, uq = limit_voltage(command.u_d_V, command.u_q_V, self._ulim, self._ulim2)  # type: ignore[union-attr]
            self._ud = ud
            self._uq = uq
            self._integrate(ud, uq)
        self._k += 1
        self._update_sensors()

    def _load_mid(self) -> float:
        fn = self._load_fn
        if fn is None:
            return self._load_const
        return fn((self._k + 0.5) * self.ts_s)

    def _friction(self, i_d: float, i_q: float, w: float, tl: float) -> tuple[float, float]:
        """(total opposing torque / J, free flag) for Coulomb friction (see the module docstring)."""
        tc_j = self.params.coulomb_N_m * self._coef[8]
        if w > 0.0:
            return tl + tc_j, 1.0
        if w < 0.0:
            return tl - tc_j, 1.0
        net = self._coef[5] * i_q + self._coef[6] * i_d * i_q - tl
        if abs(net) <= tc_j:
            return tl, 0.0
        return tl + (tc_j if net > 0 else -tc_j), 1.0

    def _integrate(self, ud: float, uq: float) -> None:
        """Advance (i_d, i_q, ω, θ) one period under (u_d, u_q), friction handled here."""
        tl = self._load_mid() * self._coef[8]
        x = (self._id, self._iq, self._w, self._th)
        free = 0.0 if self.locked_rotor else 1.0
        coulomb = self.params.coulomb_N_m > 0.0
        if coulomb and free:
            tl, free = self._friction(x[0], x[1], x[2], tl)
        a, c = ud * self._inv_ld, uq * self._inv_lq
        if self.integrator == "rk4":
            i_d, i_q, w, th = rk4_advance(self._coef, x, a, c, tl, free, self._h, self.substeps)
        else:
            i_d, i_q, w, th = etd2_advance(self._etd[0 if free else 1], self._coef, x, a, c, tl, free, self.substeps)
        if coulomb and x[2] != 0.0 and (w > 0.0) != (x[2] > 0.0):
            w = 0.0  # the rotor stops; it sticks while |T_e - T_L| <= T_c
        self._id, self._iq, self._w, self._th = i_d, i_q, w, th

    def _step_current(self, i_d: float, i_q: float) -> None:
        p = self.params
        self._id, self._iq = i_d, i_q
        self._ud = self._uq = math.nan
        if self.locked_rotor:
            return
        torque = 1.5 * p.pole_pairs * (p.psi_f_Wb * i_q + (p.ld_H - p.lq_H) * i_d * i_q) - self._load_mid()
        w0 = self._w
        tc = p.coulomb_N_m
        if tc > 0.0:
            if w0 > 0.0:
                torque -= tc
            elif w0 < 0.0:
                torque += tc
            elif abs(torque) <= tc:
                return
            else:
                torque -= tc if torque > 0 else -tc
        ts = self.ts_s
        if self._mech_a > 0.0:
            w_inf = torque / p.b_N_m_s
            e = self._mech_decay
            w1 = w_inf + (w0 - w_inf) * e
            self._th += w_inf * ts + (w0 - w_inf) * (1.0 - e) / self._mech_a
        else:
            acc = torque / p.j_kg_m2
            w1 = w0 + acc * ts
            self._th += w0 * ts + 0.5 * acc * ts * ts
        if tc > 0.0 and w0 != 0.0 and (w1 > 0.0) != (w0 > 0.0):
            w1 = 0.0
        self._w = w1

    def _step_disabled(self) -> None:
        i_d, i_q = self._id, self._iq
        mag = math.hypot(i_d, i_q)
        ulim = self._ulim
        if mag > 1e-12:
            ud, uq = -ulim * i_d / mag, -ulim * i_q / mag
            self._ud, self._uq = ud, uq
            self._integrate(ud, uq)
            if self._id * i_d + self._iq * i_q <= 0.0:  # current reached zero within the step
                self._id = self._iq = 0.0
            return
        e_q = self.params.pole_pairs * self._w * self.params.psi_f_Wb
        if abs(e_q) <= ulim:
            self._ud = self._uq = 0.0
            self._id = self._iq = 0.0
            self._step_current(0.0, 0.0)
            self._ud = self._uq = 0.0
        else:
            uq = math.copysign(ulim, e_q)
            self._ud, self._uq = 0.0, uq
            self._integrate(0.0, uq)

    def _quantize(self, th: float) -> float:
        if self._counts:
            return math.floor(th / self._rad_per_count) * self._rad_per_count
        return th

    def _update_sensors(self) -> None:
        self._thq_prev, self._speed_raw, self._speed_f = sense(self._th, self._thq_prev, self._rad_per_count,
                                                               self._raw_gain, self._filt_a, self._filt_b,
                                                               self._speed_f)
        if self._noise > 0.0:
            g = self._rng.gauss
            self._id_m = self._id + self._noise * g(0.0, 1.0)
            self._iq_m = self._iq + self._noise * g(0.0, 1.0)
        else:
            self._id_m = self._id
            self._iq_m = self._iq

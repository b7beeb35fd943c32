"""Per-tick servo controller of the PMSM: speed loop every N-th tick, current loop every tick.

Sequence of one 62.5 µs tick k (`figure_21`):

    if k % N == 0:  i_q* = speed_loop.step(K_1 n*, K_1 n_f) · s_i     (8 kHz, N = 2)
    (u_d, u_q) = current_loop.step(i_d* = 0, i_q*, i_d, i_q, ω_e)        (16 kHz)

n_f is the filtered speed feedback of the measurement (r/min), s_i = 1 (speed loop output in
amperes, ``iq_unit="A"``) or 1/K_2 = 9.9 A (``iq_unit="pu"``). With ``ideal_current_loop`` the
servo returns the current command itself (G_i = 1). Parameter changes requested with
:meth:`SpeedServo.schedule` are applied at the start of the next :meth:`SpeedServo.step`.
No wall clock is read anywhere.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any

from ..plants import RPM_PER_RAD_S, CurrentCommand, PMSMMeasurement, SpeedLoopScaling, VoltageCommand
from ..validation import check_positive, check_rated_speed
from ._adrc import ADRCController
from ._current_loop import CurrentController, CurrentLoopConfig

__all__ = ["ServoConfig", "SpeedServo", "check_rates"]


def check_rates(current_loop_rate_hz: float, speed_loop_rate_hz: float) -> int:
    """Ratio N of the two loop rates (current-loop ticks per speed-loop sample).

    Parameters
    ----------
    current_loop_rate_hz : float
        Current-loop (tick) rate (Hz), > 0.
    speed_loop_rate_hz : float
        Speed-loop rate (Hz), > 0.

    Returns
    -------
    int
        N = current_loop_rate_hz / speed_loop_rate_hz.

    Raises
    ------
    ValueError
        Unless both rates are positive and N is an integer >= 1.
    """
    for name, value in (("current_loop_rate_hz", current_loop_rate_hz), ("speed_loop_rate_hz", speed_loop_rate_hz)):
        check_positive(name, value, "a loop rate", unit=" Hz")
    ratio = current_loop_rate_hz / speed_loop_rate_hz
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * max(1.0, ratio):
        raise ValueError(f"current_loop_rate_hz={current_loop_rate_hz!r} is not allowed: it must be an integer "
                         f"multiple (1, 2, 3, ...) of speed_loop_rate_hz={speed_loop_rate_hz!r} (ratio {ratio:g})")
    return int(n)


@dataclass(frozen=True)
class ServoConfig:
    """Configuration of :class:`SpeedServo`.

    Parameters
    ----------
    current_loop : dq PI configuration (its ``ts_s`` must be 1/current_loop_rate_hz).
    speed_loop : configuration of the speed controller (an ``ADRCConfig``) or ``None`` when a
        controller object is handed to :class:`SpeedServo` directly.
    current_loop_rate_hz, speed_loop_rate_hz : 16000 and 8000 Hz (integer ratio).
    scaling : K_1, K_2, T_i factors (default: the paper's, ``presets.PAPER_SCALING``).
    iq_unit : "A" (speed loop outputs amperes) or "pu" (per unit of 1/K_2 amperes).
    rated_speed_rpm : |speed_ref_rpm| above it raises ``ValueError`` unless
        ``allow_over_rated_speed``.
    ideal_current_loop : return ``CurrentCommand`` (G_i = 1) instead of voltages.
    i_d_ref_A : d-axis current reference (0 for a surface PMSM).
    """

    current_loop: CurrentLoopConfig
    speed_loop: Any = None
    current_loop_rate_hz: float = 16000.0
    speed_loop_rate_hz: float = 8000.0
    scaling: SpeedLoopScaling = SpeedLoopScaling()
    iq_unit: str = "A"
    rated_speed_rpm: float = 3000.0
    allow_over_rated_speed: bool = False
    ideal_current_loop: bool = False
    i_d_ref_A: float = 0.0
    label: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        check_rates(self.current_loop_rate_hz, self.speed_loop_rate_hz)
        ts = 1.0 / self.current_loop_rate_hz
        if abs(self.current_loop.ts_s - ts) > 1e-12:
            raise ValueError(f"current_loop.ts_s={self.current_loop.ts_s!r} is not allowed: it must equal "
                             f"1/current_loop_rate_hz = {ts!r} s")
        spd_ts = getattr(self.speed_loop, "ts_s", None)
        if spd_ts is None:
            spd_ts = getattr(self.speed_loop, "ts", None)
        if spd_ts is not None and abs(float(spd_ts) - 1.0 / self.speed_loop_rate_hz) > 1e-12:
            raise ValueError(f"speed_loop ts={spd_ts!r} is not allowed: it must equal 1/speed_loop_rate_hz = "
                             f"{1.0 / self.speed_loop_rate_hz!r} s")
        if self.iq_unit not in ("A", "pu"):
            raise ValueError(f"iq_unit={self.iq_unit!r} is not allowed: choose 'A' or 'pu'")
        check_positive("rated_speed_rpm", self.rated_speed_rpm, "it", unit=" r/min")
        if not math.isfinite(self.i_d_ref_A) or abs(self.i_d_ref_A) > self.current_loop.current_limit_A:
            raise ValueError(f"i_d_ref_A={self.i_d_ref_A!r} is out of range: |i_d_ref_A| must be <= "
                             f"current_limit_A={self.current_loop.current_limit_A!r}")

    @property
    def divider(self) -> int:
        """Current-loop ticks per speed-loop sample (2 for 16 kHz / 8 kHz)."""
        return check_rates(self.current_loop_rate_hz, self.speed_loop_rate_hz)

    @property
    def iq_scale_A(self) -> float:
        """Amperes per unit of the speed-loop output."""
        return 1.0 if self.iq_unit == "A" else self.scaling.current_base_A

    @property
    def ts_s(self) -> float:
        """Tick period (s) = current-loop period."""
        return 1.0 / self.current_loop_rate_hz


_SERVO_KEYS = ("rated_speed_rpm", "allow_over_rated_speed", "i_d_ref_A")
_CURRENT_LOOP_KEYS = frozenset(f.name for f in fields(CurrentLoopConfig))


def _split_changes(changes: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """(current-loop, servo, speed-controller) parts of a change set."""
    cl = {k: v for k, v in changes.items() if k in _CURRENT_LOOP_KEYS}
    sv = {k: v for k, v in changes.items() if k in _SERVO_KEYS}
    sp = {k: v for k, v in changes.items() if k not in _CURRENT_LOOP_KEYS and k not in _SERVO_KEYS}
    return cl, sv, sp


class SpeedServo:
    """Per-tick PMSM servo controller: ``reset()``, ``step(measurement, speed_ref_rpm) -> command``.

    Parameters
    ----------
    config : :class:`ServoConfig`.
    speed_controller : object with ``step(r, y) -> u``, ``reset()`` (and optionally
        ``reconfigure(**changes)``, ``estimates``); default ``ADRCController(config.speed_loop)``.
    """

    #: trace columns of :meth:`log_row`: i_q* (A), r and y of the speed loop (per unit), its output
    #: u, and (when ``log_estimates``) the observer's z_1, f_hat, q_hat and u0 of the last speed
    #: sample (per-unit speed units; NaN otherwise)
    LOG_FIELDS = ("i_q_ref_A", "speed_ref_pu", "speed_fb_pu", "speed_u", "z1", "f_hat", "q_hat", "u0")
    _NO_EST = (math.nan, math.nan, math.nan, math.nan)

    def __init__(self, config: ServoConfig, speed_controller: Any = None, *, log_estimates: bool = False) -> None:
        if speed_controller is None:
            if config.speed_loop is None:
                raise ValueError("speed_loop=None is not allowed without a speed_controller object")
            speed_controller = ADRCController(config.speed_loop)
        self.speed_controller = speed_controller
        self.config = config
        self.current_controller = CurrentController(config.current_loop)
        self._pending: dict[str, Any] = {}
        #: read the observer signals at every speed sample for :meth:`log_row` (the ADRC's
        #: ``signals()``; controllers without it log NaN)
        self._signals = getattr(speed_controller, "signals", None) if log_estimates else None
        self.log_estimates = callable(self._signals)
        self._build()
        self.reset()

    def _build(self) -> None:
        c = self.config
        self._div = c.divider
        self._k1 = c.scaling.k1
        self._iq_scale = c.iq_scale_A
        self._rated = c.rated_speed_rpm
        # the reference check of every tick: two comparisons (infinite bounds when allowed)
        self._ref_max = math.inf if c.allow_over_rated_speed else c.rated_speed_rpm
        self._ref_min = -self._ref_max
        self._ideal = c.ideal_current_loop
        self._id_ref = c.i_d_ref_A
        self._we_per_rpm = c.current_loop.pole_pairs / RPM_PER_RAD_S
        self._cl_step = self.current_controller.step

    def reset(self) -> None:
        """Reset both loops and the tick counter (the next tick runs the speed loop)."""
        self.speed_controller.reset()
        self.current_controller.reset()
        self._k = 0
        self._iq_ref = 0.0
        self._est = self._NO_EST
        self._row = (0.0, 0.0, 0.0, 0.0) + self._NO_EST

    # ------------------------------------------------------------------ parameters
    def reconfigure(self, **changes: Any) -> None:
        """Apply changes now: current-loop fields (``CurrentLoopConfig`` names), servo fields
        (``rated_speed_rpm``, ``allow_over_rated_speed``, ``i_d_ref_A``); everything else goes to
        the speed controller's ``reconfigure``. A change of ``current_limit_A`` also moves the
        speed controller's output limits (``u_min``/``u_max`` when it has them)."""
        cl, sv, sp = _split_changes(changes)
        new_cfg = self.config
        if cl:
            new_cfg = replace(new_cfg, current_loop=replace(new_cfg.current_loop, **cl))
        if sv:
            new_cfg = replace(new_cfg, **sv)
        if "current_limit_A" in cl and _has_output_limits(self.speed_controller):
            lim = float(cl["current_limit_A"]) / new_cfg.iq_scale_A
            sp.setdefault("u_max", lim)
            sp.setdefault("u_min", -lim)
        if sp:
            if not hasattr(self.speed_controller, "reconfigure"):
                raise ValueError(f"unknown servo parameter(s) {sorted(sp)}: the speed controller cannot be "
                                 f"reconfigured")
            self.speed_controller.reconfigure(**sp)
        if new_cfg is not self.config:
            self.config = new_cfg
            if cl:
                self.current_controller.reconfigure(**cl)
            self._build()

    def validate(self, **changes: Any) -> None:
        """Raise ``ValueError`` (naming the parameter and the allowed range) if ``changes`` would
        be rejected by :meth:`reconfigure`; change nothing (for parameter callbacks)."""
        cl, sv, sp = _split_changes(changes)
        new_cl = replace(self.config.current_loop, **cl) if cl else self.config.current_loop
        replace(self.config, current_loop=new_cl, **sv)
        if sp:
            cfg = getattr(self.speed_controller, "config", None)
            if cfg is None or not hasattr(cfg, "replace"):
                if not hasattr(self.speed_controller, "reconfigure"):
                    raise ValueError(f"unknown servo parameter(s) {sorted(sp)}: the speed controller cannot be "
                                     f"reconfigured")
            else:
                cfg.replace(**sp)

    def schedule(self, **changes: Any) -> None:
        """Validate ``changes`` now and apply them at the start of the next :meth:`step`."""
        self.validate(**changes)
        self._pending.update(changes)

    # ------------------------------------------------------------------ per tick
    def step(self, m: PMSMMeasurement, speed_ref_rpm: float) -> VoltageCommand | CurrentCommand:
        """One tick (current-loop period): measurement and speed reference -> inverter command.

        Parameters
        ----------
        m : PMSMMeasurement
            Measurement of this tick (filtered speed for the speed loop, dq currents and raw
            speed for the current loop).
        speed_ref_rpm : float
            Speed reference n* (r/min).

        Returns
        -------
        VoltageCommand or CurrentCommand
            dq voltages (V) of the current loop, or the dq current references (A) with
            ``ideal_current_loop``.

        Raises
        ------
        ValueError
            If |speed_ref_rpm| exceeds the rated speed and ``allow_over_rated_speed`` is off.
        """
        if self._pending:
            pending, self._pending = self._pending, {}
            self.reconfigure(**pending)
        if speed_ref_rpm > self._ref_max or speed_ref_rpm < self._ref_min:
            check_rated_speed("speed_ref_rpm", speed_ref_rpm, self._rated, False)
        k = self._k
        if k % self._div == 0:
            k1 = self._k1
            r = k1 * speed_ref_rpm
            y = k1 * m.speed_rpm
            u = self.speed_controller.step(r, y)
            self._iq_ref = u * self._iq_scale
            if self.log_estimates:
                self._est = self._signals()
            self._row = (self._iq_ref, r, y, u) + self._est  # changes only at speed samples
        self._k = k + 1
        if self._ideal:
            return CurrentCommand(self._id_ref, self._iq_ref)
        ud, uq = self._cl_step(self._id_ref, self._iq_ref, m.i_d_A, m.i_q_A, self._we_per_rpm * m.speed_raw_rpm)
        return VoltageCommand(ud, uq)

    # ------------------------------------------------------------------ introspection
    @property
    def tick(self) -> int:
        """Ticks stepped since :meth:`reset`."""
        return self._k

    @property
    def i_q_ref_A(self) -> float:
        """The q-axis current reference i_q* of the last speed sample (A)."""
        return self._iq_ref

    @property
    def estimates(self) -> dict[str, Any]:
        """The speed controller's ``estimates`` (per-unit speed units) plus ``i_q_ref_A``."""
        est = dict(getattr(self.speed_controller, "estimates", {}) or {})
        est["i_q_ref_A"] = self._iq_ref
        return est

    @property
    def diagnostics(self) -> dict[str, Any]:
        """Loop state for a diagnostics topic (no timing: the host measures that)."""
        cc = self.current_controller
        return {
            "tick": self._k,
            "speed_loop_samples": (self._k + self._div - 1) // self._div,
            "speed_ref_pu": self._row[1],
            "speed_fb_pu": self._row[2],
            "i_q_ref_A": self._iq_ref,
            "u_d_V": cc.u_d_V,
            "u_q_V": cc.u_q_V,
            "voltage_saturated": cc.saturated,
        }

    def log_row(self) -> tuple[float, ...]:
        """The trace row after the last step.

        Returns
        -------
        tuple of float
            The values of ``LOG_FIELDS``.
        """
        return self._row


def _has_output_limits(ctrl: Any) -> bool:
    cfg = getattr(ctrl, "config", None)
    return cfg is not None and hasattr(cfg, "u_max") and hasattr(cfg, "u_min")

"""Scenarios of the PMSM servo: what to run (reference, load, changes, plant variations).

A :class:`Scenario` builds a fresh ``PMSM`` (the *true* motor, possibly varied) and a fresh
``SpeedServo`` (configured from the *nominal* motor), resets both, and runs ``simulate``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable

from ..controllers import ServoConfig, SpeedServo
from ..plants import MOTOR_60ST_M00630C, PMSM, PMSMParams, SensorParams
from ..validation import check_rated_speed
from ._engine import ScheduledChange, Trace, simulate
from ._profiles import ProfileLike, Step, as_profile

__all__ = ["Scenario", "run_scenario"]


@dataclass(frozen=True)
class Scenario:
    """One closed-loop run of the PMSM servo.

    Parameters
    ----------
    servo : controller configuration (nominal model).
    motor : true motor of the plant (default: the nominal default motor).
    duration_s : simulated time.
    speed_ref_rpm : reference profile (r/min), number or function of time.
    load_torque_N_m : load profile (N·m), number or function of time.
    changes : parameter changes at given times (``ScheduledChange``).
    sensors : sensor chain of the plant (T_i defaults to the servo's scaling).
    computation_delay : one-sample computation delay in the plant's inverter.
    initial_speed_rpm : plant speed at t = 0.
    speed_controller_factory : builds the speed controller instead of ``ADRCController`` (tests).
    log_every : trace decimation.
    log_estimates : record the observer estimates (z1, f_hat, q_hat, u0) in the trace.
    name : label copied into ``trace.meta``.
    """

    servo: ServoConfig
    motor: PMSMParams | None = None
    duration_s: float = 0.5
    speed_ref_rpm: ProfileLike = Step(0.0, 0.0, 1000.0)
    load_torque_N_m: ProfileLike = 0.0
    changes: tuple[ScheduledChange, ...] = ()
    sensors: SensorParams | None = None
    computation_delay: bool = False
    initial_speed_rpm: float = 0.0
    speed_controller_factory: Callable[[], Any] | None = field(default=None, compare=False)
    log_every: int = 1
    log_estimates: bool = True
    name: str = ""

    def __post_init__(self) -> None:
        if not math.isfinite(self.duration_s) or self.duration_s <= 0:
            raise ValueError(f"duration_s={self.duration_s!r} is out of range: it must be a finite number > 0 s")
        object.__setattr__(self, "changes", tuple(self.changes))
        if not self.servo.allow_over_rated_speed:
            ref = as_profile(self.speed_ref_rpm)
            ts = self.servo.ts_s
            n = int(round(self.duration_s / ts))
            # check on the tick grid (and the end point): the servo checks every tick anyway
            step = max(1, n // 4000)
            worst = max(abs(ref(k * ts)) for k in list(range(0, n, step)) + [n - 1])
            check_rated_speed("speed_ref_rpm", worst, self.servo.rated_speed_rpm, False)

    def build_plant(self) -> PMSM:
        """Fresh, reset plant (the true motor).

        Returns
        -------
        PMSM
        """
        motor = self.motor or MOTOR_60ST_M00630C
        sensors = self.sensors or SensorParams(speed_filter_tc_s=self.servo.scaling.speed_filter_tc_s)
        return PMSM(motor, sensors, self.servo.ts_s, load_torque=self.load_torque_N_m,
                    computation_delay=self.computation_delay, initial_speed_rpm=self.initial_speed_rpm)

    def build(self) -> tuple[PMSM, SpeedServo]:
        """Fresh, reset plant and servo.

        Returns
        -------
        (PMSM, SpeedServo)
        """
        plant = self.build_plant()
        ctrl = SpeedServo(self.servo, self.speed_controller_factory() if self.speed_controller_factory else None,
                          log_estimates=self.log_estimates)
        return plant, ctrl

    def with_(self, **changes: Any) -> "Scenario":
        """Copy with fields replaced.

        Parameters
        ----------
        **changes
            Field names and new values.

        Returns
        -------
        Scenario
        """
        return replace(self, **changes)


def run_scenario(scenario: Scenario) -> Trace:
    """Run one scenario from reset plant and controller.

    Parameters
    ----------
    scenario : Scenario
        The run.

    Returns
    -------
    Trace
        The run's trace (``meta["name"]`` = ``scenario.name``).
    """
    plant, ctrl = scenario.build()
    return simulate(plant, ctrl, scenario.speed_ref_rpm, scenario.duration_s, changes=scenario.changes,
                    log_every=scenario.log_every, meta={"name": scenario.name})

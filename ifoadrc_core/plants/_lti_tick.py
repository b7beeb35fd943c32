"""Per-tick LTI plant ``b/(s^m + ...)`` and its measurement and command records (Section V loop).

Same protocol as the PMSM, so the engine and the ROS nodes host either (the controller is
``ifoadrc_core.controllers.ADRCServo``)::

    m = plant.measure()                 # LTIMeasurement(t_s, y)
    c = controller.step(m, r)           # ActuatorCommand(u)
    plant.step(c)                       # ZOH u over one ts (eq_53_ exact)

``plant.step(None)`` applies u = 0 (the safe command of the LTI plant).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from ._lti import LTIPlant, LTIPlantParams

__all__ = ["LTIMeasurement", "ActuatorCommand", "LTIPlantTick"]


@dataclass(slots=True)
class LTIMeasurement:
    """Measured output y_k at t_s (units of y)."""

    t_s: float
    y: float


@dataclass(slots=True)
class ActuatorCommand:
    """Actuator command u_k (units of u)."""

    u: float


class LTIPlantTick:
    """``LTIPlant`` with the per-tick protocol: ``reset()``, ``measure()``, ``step(command)``.

    Parameters
    ----------
    plant : an ``LTIPlant`` (the Section V plant: ``ifoadrc_core.presets.section5_plant()``).
    disturbance : d(t) added as ``LTIPlant.step``'s ``d`` argument (a number or function of time,
        settable later with ``reconfigure(disturbance=...)``), on the plant's disturbance side.
    """

    LOG_FIELDS = ("y_true", "u_applied", "disturbance")

    def __init__(self, plant: LTIPlant, disturbance: float | Callable[[float], float] = 0.0) -> None:
        self.plant = plant
        self.ts_s = self.plant.params.ts_s
        self._set_d(disturbance)
        self._d_next = 1 if self.plant.params.disturbance_side == "output" else 0
        self.reset()

    def _set_d(self, d: float | Callable[[float], float]) -> None:
        if callable(d):
            self._d_fn, self._d_const = d, 0.0
        else:
            value = float(d)
            if not math.isfinite(value):
                raise ValueError(f"disturbance={d!r} is out of range: it must be a finite number or a function of time")
            self._d_fn, self._d_const = None, value

    @classmethod
    def from_params(cls, params: LTIPlantParams, disturbance: float | Callable[[float], float] = 0.0) -> "LTIPlantTick":
        """A fresh ``LTIPlant(params)`` with the per-tick protocol.

        Parameters
        ----------
        params : LTIPlantParams
            The plant.
        disturbance : float or callable
            d(t) (see the class parameters).

        Returns
        -------
        LTIPlantTick
        """
        return cls(LTIPlant(params), disturbance)

    def reset(self) -> None:
        """Plant at its initial state, tick counter 0."""
        self.plant.reset()
        self._k = 0
        self._u = 0.0

    @property
    def tick(self) -> int:
        """Samples stepped since :meth:`reset`."""
        return self._k

    @property
    def t_s(self) -> float:
        """Time of the current sample (s)."""
        return self._k * self.ts_s

    def reconfigure(self, **changes: Any) -> None:
        """``disturbance=`` (number or function of time); other keys are not live parameters."""
        unknown = sorted(set(changes) - {"disturbance"})
        if unknown:
            raise ValueError(f"unknown LTI plant parameter(s) {unknown}: only 'disturbance' can change at run time")
        self._set_d(changes["disturbance"])

    def measure(self) -> LTIMeasurement:
        """The measurement y_k of the current sample (with an output disturbance if configured)."""
        return LTIMeasurement(self._k * self.ts_s, self.plant.output)

    def step(self, command: ActuatorCommand | None) -> None:
        """Advance one sample with u held (ZOH, ``eq_53_`` exact).

        Parameters
        ----------
        command : ActuatorCommand or None
            u_k; ``None`` applies u = 0 (the safe command).
        """
        u = 0.0 if command is None else command.u
        fn = self._d_fn
        # input side: d_k held with u_k; output side: d is the output disturbance of sample k+1
        d = fn((self._k + self._d_next) * self.ts_s) if fn is not None else self._d_const
        self._u = u
        self.plant.step(u, d)
        self._k += 1

    def log_row(self) -> tuple[float, float, float]:
        """The trace row: the values of ``LOG_FIELDS`` (true y, applied u, disturbance) at this sample."""
        fn = self._d_fn
        d = fn(self._k * self.ts_s) if fn is not None else self._d_const
        return (self.plant.state[0], self._u, d)

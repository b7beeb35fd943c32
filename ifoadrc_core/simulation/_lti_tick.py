"""Per-tick objects of the Section V loop: LTI plant b/(s^m + ...) and an ADRC directly on y.

Same protocol as the PMSM pair, so the engine and the ROS nodes host either::

    m = plant.measure()                 # LTIMeasurement(t_s, y)
    c = controller.step(m, r)           # ActuatorCommand(u)
    plant.step(c)                       # ZOH u over one ts (eq_53_ exact)

``plant.step(None)`` applies u = 0 (the safe command of the LTI plant).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from ..controllers import ADRCConfig, ADRCController
from ..plants import LTIPlant, LTIPlantParams

__all__ = ["LTIMeasurement", "ActuatorCommand", "LTIPlantTick", "ADRCServo"]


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
    plant : an ``LTIPlant`` (default ``LTIPlant.section5()``: b = 383.635, a_o = 26.08, 8 kHz).
    disturbance : d(t) added as ``LTIPlant.step``'s ``d`` argument (a number or function of time,
        settable later with ``reconfigure(disturbance=...)``), on the plant's disturbance side.
    """

    LOG_FIELDS = ("y_true", "u_applied", "disturbance")

    def __init__(self, plant: LTIPlant | None = None, disturbance: float | Callable[[float], float] = 0.0) -> None:
        self.plant = plant if plant is not None else LTIPlant.section5()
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
        return cls(LTIPlant(params), disturbance)

    def reset(self) -> None:
        self.plant.reset()
        self._k = 0
        self._u = 0.0

    @property
    def tick(self) -> int:
        return self._k

    @property
    def t_s(self) -> float:
        return self._k * self.ts_s

    def reconfigure(self, **changes: Any) -> None:
        """``disturbance=`` (number or function of time); other keys are not live parameters."""
        unknown = sorted(set(changes) - {"disturbance"})
        if unknown:
            raise ValueError(f"unknown LTI plant parameter(s) {unknown}: only 'disturbance' can change at run time")
        self._set_d(changes["disturbance"])

    def measure(self) -> LTIMeasurement:
        return LTIMeasurement(self._k * self.ts_s, self.plant.output)

    def step(self, command: ActuatorCommand | None) -> None:
        u = 0.0 if command is None else command.u
        fn = self._d_fn
        # input side: d_k held with u_k; output side: d is the output disturbance of sample k+1
        d = fn((self._k + self._d_next) * self.ts_s) if fn is not None else self._d_const
        self._u = u
        self.plant.step(u, d)
        self._k += 1

    def log_row(self) -> tuple[float, float, float]:
        fn = self._d_fn
        d = fn(self._k * self.ts_s) if fn is not None else self._d_const
        return (self.plant.state[0], self._u, d)


class ADRCServo:
    """ADRC directly on the measured y: ``step(measurement, r) -> ActuatorCommand``.

    Parameters
    ----------
    controller : an ``ADRCController`` or an ``ADRCConfig`` to build one.
    """

    LOG_FIELDS = ("u", "z1", "f_hat", "q_hat", "u0")

    def __init__(self, controller: ADRCController | ADRCConfig) -> None:
        self.controller = controller if isinstance(controller, ADRCController) else ADRCController(controller)
        self._pending: dict[str, Any] = {}
        self.log_estimates = True
        self.reset()

    def reset(self) -> None:
        self.controller.reset()
        self._k = 0
        self._u = 0.0

    def reconfigure(self, **changes: Any) -> None:
        self.controller.reconfigure(**changes)

    def schedule(self, **changes: Any) -> None:
        """Changes applied at the start of the next :meth:`step`."""
        self._pending.update(changes)

    def step(self, m: LTIMeasurement, r: float) -> ActuatorCommand:
        if self._pending:
            pending, self._pending = self._pending, {}
            self.reconfigure(**pending)
        self._u = self.controller.step(r, m.y)
        self._k += 1
        return ActuatorCommand(self._u)

    @property
    def estimates(self) -> dict[str, Any]:
        return self.controller.estimates

    @property
    def diagnostics(self) -> dict[str, Any]:
        return {"tick": self._k, "u": self._u}

    def log_row(self) -> tuple[float, ...]:
        if not self.log_estimates:
            return (self._u, math.nan, math.nan, math.nan, math.nan)
        return (self._u,) + self.controller.signals()

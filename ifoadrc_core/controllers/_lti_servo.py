"""Per-tick ADRC directly on the measured y of an LTI plant (the Section V loop).

Same protocol as ``SpeedServo``, so the engine and the ROS nodes host either::

    m = plant.measure()                 # LTIMeasurement(t_s, y)
    c = controller.step(m, r)           # ActuatorCommand(u)
    plant.step(c)
"""
from __future__ import annotations

import math
from typing import Any

from ..plants import ActuatorCommand, LTIMeasurement
from ._adrc import ADRCController
from ._adrc_config import ADRCConfig

__all__ = ["ADRCServo"]


class ADRCServo:
    """ADRC directly on the measured y: ``step(measurement, r) -> ActuatorCommand``.

    Parameters
    ----------
    controller : ADRCController or ADRCConfig
        The controller, or the configuration to build one.
    """

    LOG_FIELDS = ("u", "z1", "f_hat", "q_hat", "u0")

    def __init__(self, controller: ADRCController | ADRCConfig) -> None:
        self.controller = controller if isinstance(controller, ADRCController) else ADRCController(controller)
        self._pending: dict[str, Any] = {}
        self.log_estimates = True
        self.reset()

    def reset(self) -> None:
        """Controller at rest, tick counter 0."""
        self.controller.reset()
        self._k = 0
        self._u = 0.0

    def reconfigure(self, **changes: Any) -> None:
        """Apply ``ADRCController.reconfigure(**changes)`` now (bumpless)."""
        self.controller.reconfigure(**changes)

    def schedule(self, **changes: Any) -> None:
        """Changes applied at the start of the next :meth:`step`."""
        self._pending.update(changes)

    def step(self, m: LTIMeasurement, r: float) -> ActuatorCommand:
        """One sample: pending changes, then ``u = controller.step(r, y)``.

        Parameters
        ----------
        m : LTIMeasurement
            Measured y of this sample.
        r : float
            Reference (units of y).

        Returns
        -------
        ActuatorCommand
            The (limited) control u.
        """
        if self._pending:
            pending, self._pending = self._pending, {}
            self.reconfigure(**pending)
        self._u = self.controller.step(r, m.y)
        self._k += 1
        return ActuatorCommand(self._u)

    @property
    def estimates(self) -> dict[str, Any]:
        """The controller's ``estimates``."""
        return self.controller.estimates

    @property
    def diagnostics(self) -> dict[str, Any]:
        """Tick counter and last u (for a diagnostics topic)."""
        return {"tick": self._k, "u": self._u}

    def log_row(self) -> tuple[float, ...]:
        """The trace row after the last step: the values of ``LOG_FIELDS`` (NaN estimates when
        ``log_estimates`` is off)."""
        if not self.log_estimates:
            return (self._u, math.nan, math.nan, math.nan, math.nan)
        return (self._u,) + self.controller.signals()

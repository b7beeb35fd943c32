"""Multi-rate closed-loop engine: scenarios, traces and batch runs of the per-tick objects the ROS
nodes host.

Tick (62.5 us at 16 kHz) sequence, the same in-process and across ROS processes::

    m = plant.measure(); c = controller.step(m, reference(t)); plant.step(c)

* PMSM: plant ``ifoadrc_core.plants.PMSM`` (``measure() -> PMSMMeasurement``,
  ``step(VoltageCommand | CurrentCommand | None)``), controller ``ifoadrc_core.controllers.SpeedServo``
  (speed loop every ``ServoConfig.divider``-th tick, dq PI current loop every tick).
* Section V: plant ``ifoadrc_core.plants.LTIPlantTick`` (``measure() -> LTIMeasurement``,
  ``step(ActuatorCommand | None)``), controller ``ifoadrc_core.controllers.ADRCServo`` (ADRC on y).
* :func:`simulate` runs any such pair; :class:`Scenario` / :func:`run_scenario` /
  :func:`run_batch` build fresh PMSM runs; profiles (:class:`Step`, :class:`Ramp`,
  :class:`Piecewise`) describe references and loads; :class:`ScheduledChange` changes
  parameters at given times.
* :func:`identify_speed_loop_plant` fits G(s) of `eq_45` to the simulator's frequency response.
"""
from ._batch import run_batch
from ._engine import ScheduledChange, Trace, simulate
from ._identify import PlantFit, fit_second_order, identify_speed_loop_plant
from ._profiles import Constant, Piecewise, ProfileLike, Ramp, Step, Sum, as_profile
from ._scenario import Scenario, run_scenario
from ._vectorized import run_batch_vectorized, vectorizable

__all__ = [
    "simulate", "Trace", "ScheduledChange",
    "Scenario", "run_scenario", "run_batch", "run_batch_vectorized", "vectorizable",
    "Constant", "Step", "Ramp", "Piecewise", "Sum", "ProfileLike", "as_profile",
    "PlantFit", "identify_speed_loop_plant", "fit_second_order",
]

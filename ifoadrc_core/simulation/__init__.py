"""Multi-rate closed-loop engine (issue 4): the per-tick objects the ROS nodes host, scenarios,
traces and batch runs.

Tick (62.5 µs) sequence, the same in-process and across ROS processes::

    m = plant.measure(); c = controller.step(m, reference(t)); plant.step(c)

* PMSM: plant ``ifoadrc_core.plants.PMSM`` (``measure() -> PMSMMeasurement``,
  ``step(VoltageCommand | CurrentCommand | None)``), controller :class:`SpeedServo`
  (speed loop every ``ServoConfig.divider``-th tick, dq PI current loop every tick).
* Section V: plant :class:`LTIPlantTick` (``LTIPlant`` b/(s^m + ...), ``measure() ->
  LTIMeasurement``, ``step(ActuatorCommand | None)``), controller :class:`ADRCServo` (ADRC on y).
* :func:`simulate` runs any such pair; :class:`Scenario` / :func:`run_scenario` /
  :func:`run_batch` build fresh PMSM runs; profiles (:class:`Step`, :class:`Ramp`,
  :class:`Piecewise`) describe references and loads; :class:`ScheduledChange` changes
  parameters at given times.
* :func:`identify_speed_loop_plant` fits G(s) of `eq_45` to the simulator's frequency response.
"""
from ._engine import ScheduledChange, Trace, simulate
from ._paper import SECTION6, section6_adrc_config, section6_scenario, section6_servo_config
from ._lti_tick import ActuatorCommand, ADRCServo, LTIMeasurement, LTIPlantTick
from ._identify import PlantFit, fit_second_order, identify_speed_loop_plant
from ._profiles import Constant, Piecewise, Ramp, Step, Sum, as_profile
from ._batch import run_batch
from ._scenario import Scenario, run_scenario
from ._servo import ServoConfig, SpeedServo, check_rates
from ._vectorized import run_batch_vectorized, vectorizable

__all__ = [
    "simulate", "Trace", "ScheduledChange",
    "Scenario", "run_scenario", "run_batch", "run_batch_vectorized", "vectorizable",
    "ServoConfig", "SpeedServo", "check_rates",
    "Constant", "Step", "Ramp", "Piecewise", "Sum", "as_profile",
    "LTIPlantTick", "ADRCServo", "LTIMeasurement", "ActuatorCommand",
    "SECTION6", "section6_adrc_config", "section6_servo_config", "section6_scenario",
    "PlantFit", "identify_speed_loop_plant", "fit_second_order",
]

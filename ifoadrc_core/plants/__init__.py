"""Plants: the LTI plant of Section V, the PMSM of Section VI (`eq_100`, `eq_101`) and the motor catalogue."""
from ._lti import BatchLTIPlant, LTIPlant, LTIPlantParams, zoh_matrices
from ._lti_tick import ActuatorCommand, LTIMeasurement, LTIPlantTick
from ._motors import (KV_RPM_PER_RAD_S, MOTOR_60ST_M00630C, MOTOR_SOURCES, SpeedLoopScaling, load_motor_yaml,
                      speed_loop_b0, speed_loop_plant)
from ._pmsm import PMSM, RPM_PER_RAD_S, CurrentCommand, PMSMMeasurement, PMSMParams, SensorParams, VoltageCommand
from ._pmsm_integration import etd2_advance, etd_tables, rk4_advance

__all__ = ["LTIPlant", "LTIPlantParams", "BatchLTIPlant", "zoh_matrices", "LTIPlantTick", "LTIMeasurement",
           "ActuatorCommand", "PMSM", "PMSMParams", "SensorParams",
           "PMSMMeasurement", "VoltageCommand", "CurrentCommand", "RPM_PER_RAD_S",
           "MOTOR_60ST_M00630C", "MOTOR_SOURCES", "KV_RPM_PER_RAD_S", "SpeedLoopScaling", "speed_loop_plant", "speed_loop_b0", "load_motor_yaml",
           "etd_tables", "etd2_advance", "rk4_advance"]

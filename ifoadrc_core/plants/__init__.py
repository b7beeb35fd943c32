"""Plants: the LTI plant of Section V and the PMSM of Section VI (`eq_100`, `eq_101`)."""
from ._lti import BatchLTIPlant, LTIPlant, LTIPlantParams, zoh_matrices
from ._pmsm import PMSM, CurrentCommand, PMSMMeasurement, PMSMParams, SensorParams, VoltageCommand

__all__ = ["LTIPlant", "LTIPlantParams", "BatchLTIPlant", "zoh_matrices", "PMSM", "PMSMParams", "SensorParams", "PMSMMeasurement", "VoltageCommand", "CurrentCommand"]

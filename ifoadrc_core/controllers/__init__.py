"""Controllers: ADRC laws (IO/FO/IFO, `eq_8_`, `eq_12`, `eq_13`), the PMSM current-loop PI and the
per-tick servo objects the engine and the ROS controller node run (``SpeedServo`` for the PMSM,
``ADRCServo`` for the LTI plant)."""
from ._adrc import ADRCController, controller_network
from ._adrc_config import ADRCConfig, pd_gains
from ._batch import BatchADRC
from ._current_loop import CurrentController, CurrentLoopConfig, current_loop_bandwidth, current_loop_response
from ._lti_servo import ADRCServo
from ._servo import ServoConfig, SpeedServo, check_rates

__all__ = ["ADRCConfig", "ADRCController", "BatchADRC", "pd_gains", "controller_network",
           "CurrentController", "CurrentLoopConfig", "current_loop_response", "current_loop_bandwidth",
           "ServoConfig", "SpeedServo", "check_rates", "ADRCServo"]

"""Controllers: ADRC laws (IO/FO/IFO, `eq_8_`, `eq_12`, `eq_13`) and the PMSM current-loop PI."""
from ._adrc import ADRCController, controller_network
from ._adrc_config import ADRCConfig, pd_gains
from ._batch import BatchADRC
from ._current_loop import CurrentController, CurrentLoopConfig, current_loop_bandwidth, current_loop_response

__all__ = ["ADRCConfig", "ADRCController", "BatchADRC", "pd_gains", "controller_network",
           "CurrentController", "CurrentLoopConfig", "current_loop_response", "current_loop_bandwidth"]

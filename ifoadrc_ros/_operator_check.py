"""The controller node's operator-accuracy check (rclpy-free).

On start and after every accepted parameter set the node relates each fractional operator of
its FO/IFO-ESO to the loop it serves (``ifoadrc_core.analysis.loop_operator_accuracy`` against the
nominal plant of ``controller_params.nominal_plant``). An error at the crossover omega_c above
``CROSSOVER_TOLERANCE_DB`` dB or ``CROSSOVER_TOLERANCE_DEG`` deg does not reject the set (the
stability guard alone decides that): the node logs one WARN and its ``/diagnostics`` status
``<node>: operator accuracy`` turns to WARN with the numbers. Results are cached per
configuration, so re-applying a known set costs nothing; nothing of this runs per sample.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Mapping

from threadpoolctl import threadpool_limits

from ifoadrc_core.analysis import (CROSSOVER_TOLERANCE_DB, CROSSOVER_TOLERANCE_DEG, LoopOperatorAccuracy,
                                   loop_operator_accuracy)
from ifoadrc_core.controllers import ADRCConfig

from .controller_params import nominal_plant

__all__ = ["OperatorCheck", "operator_check"]


@dataclass(frozen=True)
class OperatorCheck:
    """Outcome of the check for one configuration.

    Parameters
    ----------
    label : str
        The controller (``ifo-adrc K=1``).
    result : LoopOperatorAccuracy or None
        The accuracy report; None when it could not be evaluated.
    warning : str
        One line for the WARN log and the diagnostic message ("" when every operator is within
        the tolerance).
    """

    label: str
    result: LoopOperatorAccuracy | None
    warning: str

    def values(self) -> dict[str, str]:
        """Diagnostic key/values: omega_c, the discretization, the tolerance and per operator its errors.

        Returns
        -------
        dict of str to str
        """
        res = self.result
        if res is None:
            return {"controller": self.label}
        out = {"controller": self.label, "discretization": res.discretization,
               "omega_c_rad_s": f"{res.omega_c_rad_s:.4g}",
               "tolerance_at_omega_c": f"{CROSSOVER_TOLERANCE_DB:g} dB / {CROSSOVER_TOLERANCE_DEG:g} deg",
               "band_rad_s": f"{res.band_rad_s[0]:.4g}..{res.band_rad_s[1]:.6g}"}
        if not res.operators:
            out["operators"] = "none (integer operators only)"
        for op in res.operators:
            out.update({f"{op.name}.r": f"{op.r:g}", f"{op.name}.mag_error_db": f"{op.mag_error_db:+.3f}",
                        f"{op.name}.phase_error_deg": f"{op.phase_error_deg:+.2f}",
                        f"{op.name}.worst_mag_error_db": f"{op.worst_mag_error_db:.3f}",
                        f"{op.name}.worst_phase_error_deg": f"{op.worst_phase_error_deg:.2f}",
                        f"{op.name}.dc_gain": f"{op.dc_gain:.4g}"})
        return out


@functools.lru_cache(maxsize=64)
def _check(adrc: ADRCConfig, b: float, a: tuple[float, float], label: str) -> OperatorCheck:
    try:
        with threadpool_limits(limits=1, user_api="blas"):  # small solves: threaded BLAS only contends
            res = loop_operator_accuracy(adrc, b, a)
    except ValueError as exc:
        return OperatorCheck(label, None, f"operator accuracy of {label} not evaluated: {exc}")
    bad = res.flagged()
    if not bad:
        return OperatorCheck(label, res, "")
    errs = "; ".join(f"{op.label} {op.mag_error_db:+.2f} dB / {op.phase_error_deg:+.2f} deg" for op in bad)
    return OperatorCheck(label, res, (
        f"operator accuracy: {label} with s^r by {res.discretization}: error against (j w)^r at the nominal "
        f"loop's crossover omega_c = {res.omega_c_rad_s:.2f} rad/s: {errs} (tolerance {CROSSOVER_TOLERANCE_DB:g} dB "
        f"/ {CROSSOVER_TOLERANCE_DEG:g} deg); accepted, but the loop does not realize the designed controller "
        f"(see `ifoadrc accuracy`)"))


def operator_check(v: Mapping[str, Any], cfg: Any) -> OperatorCheck:
    """The operator-accuracy check of a node configuration (cached per configuration).

    Parameters
    ----------
    v : mapping of str to Any
        Controller parameter values (the nominal plant).
    cfg : ServoConfig or ADRCConfig
        ``controller_params.controller_config(v)``.

    Returns
    -------
    OperatorCheck
    """
    b, a, adrc, label, _ = nominal_plant(v, cfg)
    return _check(adrc, b, a, label)

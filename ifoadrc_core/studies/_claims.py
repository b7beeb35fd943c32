"""Claims of the paper checked on step tables: the pieces the Section V and VI ``claims`` share.

A claim is a dict ``{"claim", "run", "holds", "numbers"}`` (plus ``gain_scale`` when it is
evaluated at one K): ``run`` names the table it was decided on (``continuous`` = the exactly
fractional loop, or a discretization), ``holds`` is computed from ``numbers``' values.
"""
from __future__ import annotations

from typing import Any, Sequence

from ..validation import ALGORITHMS

__all__ = ["row_at", "seconds", "settling_claim", "fluctuation_claim", "claims_markdown"]


def row_at(rows: Sequence[dict[str, Any]], algorithm: str, gain_scale: float) -> dict[str, Any]:
    """The row of ``algorithm`` at gain scale K in a step table."""
    return next(r for r in rows if r["algorithm"] == algorithm and r["gain_scale"] == gain_scale)


def seconds(t_s: float | None) -> str:
    """A settling time for a claim's numbers: ``0.1234 s`` or ``never``."""
    return "never" if t_s is None else f"{t_s:.4f} s"


def settling_claim(rows: Sequence[dict[str, Any]], run: str, gain_scale: float = 1.0,
                   claim: str = "IFO-ADRC settles (2 %) faster than IO- and FO-ADRC") -> dict[str, Any]:
    """IFO's 2 % settling time is the shortest at K; a "never" settling time loses.

    Parameters
    ----------
    rows : sequence of dict
        Step table (``settling_time_s`` None when the response never stays in the 2 % band).
    run : str
        Name of the table.
    gain_scale : float
        K.
    claim : str
        Wording of the claim.

    Returns
    -------
    dict
        ``{"claim", "run", "gain_scale", "holds", "numbers"}``.
    """
    ts = {a: row_at(rows, a, gain_scale)["settling_time_s"] for a in ALGORITHMS}
    holds = ts["ifo"] is not None and all(ts[a] is None or ts["ifo"] < ts[a] for a in ("io", "fo"))
    return {"claim": claim, "run": run, "gain_scale": gain_scale, "holds": bool(holds),
            "numbers": ", ".join(f"{a.upper()} {seconds(v)}" for a, v in ts.items())}


def fluctuation_claim(fluctuation: dict[str, float], run: str,
                      claim: str = "IFO-ADRC has the smallest overshoot fluctuation (robust to K)") -> dict[str, Any]:
    """IFO's overshoot fluctuation (max M_K - min M_K over K, ``metrics.overshoot_fluctuation``)
    is strictly the smallest.

    Parameters
    ----------
    fluctuation : dict[str, float]
        Per algorithm.
    run : str
        Name of the table.
    claim : str
        Wording of the claim.

    Returns
    -------
    dict
        ``{"claim", "run", "holds", "numbers"}``.
    """
    fl = fluctuation
    return {"claim": claim, "run": run, "holds": bool(fl["ifo"] < min(fl["io"], fl["fo"])),
            "numbers": ", ".join(f"{a.upper()} {fl[a]:.4f}" for a in ALGORITHMS)}


def claims_markdown(claims: Sequence[dict[str, Any]]) -> str:
    """A Markdown table ``Claim | Run | Holds | Numbers`` (``**no**`` where a claim fails; a ``|``
    inside a cell is escaped)."""
    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    lines = ["| Claim | Run | Holds | Numbers |", "|:---|:---|:---|:---|"]
    for c in claims:
        lines.append(f"| {cell(c['claim'])} | {c.get('run', '-')} | {'yes' if c['holds'] else '**no**'} | "
                     f"{cell(c['numbers'])} |")
    return "\n".join(lines) + "\n"

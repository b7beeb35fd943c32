"""``ifoadrc sweep SPEC.yaml --out DIR``: robustness maps of IO/FO/IFO-ADRC over many scenarios.

Runs the sweep file (``ifoadrc_core.sweeps``: format, scenarios, per-scenario checks) locally
(``--processes N``, default 2) or on a Dask cluster (``--scheduler ADDRESS``); a sweep killed and
started again with the same command continues with the chunks already in ``DIR/chunks``. Writes
to DIR: ``results.parquet`` (one row per scenario), ``results.json`` (the spec, the run and the
summary), ``summary.md`` (robustness per algorithm) and ``map_<x>__<y>.png`` per pair of axes.

Maps: one row of panels per quantity (stability class, overshoot, 5 % settling), one panel per
algorithm, shared colour scales per row; the black line is the eigenvalue boundary (spectral
radius 1 of the linearized discrete loop). Grid sweeps show the other axes at their nominal
values; random sweeps show the worst case over the samples in each 2-D bin (largest overshoot,
longest settling, worst class, largest spectral radius). Stability class: 0 well-behaved, 1
bounded but not well-behaved (slow, steady-state error or saturated tail), 2 diverged (not
finite, tail error above the step, or a limit cycle at the current limits); the overshoot and
settling panels grey out the cells where a scenario diverged (black: never settles).
"""
from __future__ import annotations

import json
import math
import os
import sys
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..sweeps import (MAX_SCENARIOS, SweepRun, SweepRunError, SweepSpec, SweepSpecError, arrow, load_sweep,
                      read_results, run_sweep)
from ..validation import OptionParser, number_option, path_option, usage_error
from ._common import LABEL, json_ready, pyplot

__all__ = ["main", "summarize", "map_cells", "write_maps", "render_summary", "write_outputs"]

PROG = "ifoadrc sweep"
#: Colour-scale caps of the maps (values above are drawn in the "over" colour).
OVERSHOOT_CAP_PCT = 100.0


def _stability_class(r: dict[str, Any]) -> int:
    return 2 if r["diverged"] else (0 if r["well_behaved"] else 1)


def _share(rows: Sequence[dict[str, Any]], key: str) -> float:
    return float(np.mean([bool(r[key]) for r in rows])) if rows else math.nan


def summarize(spec: SweepSpec, rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Robustness per algorithm: shares of the swept box (every scenario weighs the same).

    Parameters
    ----------
    spec : SweepSpec
    rows : sequence of dict
        The results rows.

    Returns
    -------
    dict
        ``algorithm -> {scenarios, eig_stable, well_behaved, diverged, meets_requirement,
        agreement, disagreements, overshoot_pct_median, settling_time_5pct_s_median}`` where
        ``agreement`` is the share of scenarios whose eigenvalue verdict equals the simulated
        one (eig-stable and not diverged, or eig-unstable and diverged).
    """
    out: dict[str, Any] = {}
    for alg in spec.algorithms:
        rs = [r for r in rows if r["algorithm"] == alg]
        agree = [bool(r["eig_stable"]) != bool(r["diverged"]) for r in rs]
        wb = [r for r in rs if r["well_behaved"]]
        ov = [r["overshoot_pct"] for r in wb if r["overshoot_pct"] is not None]
        st = [r["settling_time_5pct_s"] for r in wb if r["settling_time_5pct_s"] is not None]
        out[alg] = {"scenarios": len(rs), "eig_stable": _share(rs, "eig_stable"),
                    "well_behaved": _share(rs, "well_behaved"), "diverged": _share(rs, "diverged"),
                    "meets_requirement": _share(rs, "meets_requirement"),
                    "agreement": float(np.mean(agree)) if agree else math.nan,
                    "disagreements": int(len(agree) - sum(agree)),
                    "overshoot_pct_median": float(np.median(ov)) if ov else None,
                    "settling_time_5pct_s_median": float(np.median(st)) if st else None}
    return out


def render_summary(spec: SweepSpec, summary: dict[str, Any], run: SweepRun | None) -> str:
    """``summary.md``: the sweep, its requirement and the table of :func:`summarize`."""
    q = spec.requirement
    mode = f"{spec.samples} seeded random samples (seed {spec.seed})" if spec.random else "a full grid"
    lines = [f"# Sweep `{spec.name}`", "", spec.description, "",
             f"Preset {spec.preset}, discretization {spec.discretization} (unless an axis), {mode}: "
             f"{spec.scenarios} scenarios ({spec.points} points x {len(spec.algorithms)} algorithms), "
             f"step {spec.run.step:g} over {spec.run.duration_s:g} s.", "",
             "Axes: " + ", ".join(
                 f"`{a.name}` " + (f"{list(a.values)}" if a.values else
                                   f"[{a.range[0]:g}, {a.range[1]:g}]{' log' if a.log else ''}")
                 + f" (nominal {a.nominal})" for a in spec.axes) + ".", "",
             f"Well-behaved: finite, max |r - y|/|step| over the last {100 * spec.run.tail_fraction:g} % <= "
             f"{spec.run.tail_error_max:g}, no command at its limit there. Requirement: eigenvalue-stable, "
             f"well-behaved, overshoot <= {q.overshoot_pct_max:g} %, 5 % settling <= "
             f"{q.settling_time_5pct_s_max:g} s. Shares are of the swept box (every scenario weighs the same).", "",
             "| algorithm | scenarios | eig-stable | well-behaved | diverged | meets requirement | eig vs sim "
             "agreement | median overshoot % (well-behaved) | median 5 % settling s |",
             "|---|---|---|---|---|---|---|---|---|"]
    f = lambda x, p=1: "-" if x is None or (isinstance(x, float) and math.isnan(x)) else f"{x:.{p}f}"  # noqa: E731
    for alg, s in summary.items():
        lines.append(f"| {LABEL[alg]} | {s['scenarios']} | {f(100 * s['eig_stable'])} % | "
                     f"{f(100 * s['well_behaved'])} % | {f(100 * s['diverged'])} % | "
                     f"**{f(100 * s['meets_requirement'])} %** | {f(100 * s['agreement'])} % "
                     f"({s['disagreements']} differ) | {f(s['overshoot_pct_median'])} | "
                     f"{f(s['settling_time_5pct_s_median'], 3)} |")
    if run is not None:
        lines += ["", f"Run: {run.backend}; {run.chunks_run} chunks run, {run.chunks_reused} kept from before; "
                      f"{run.wall_s:.1f} s wall."]
    return "\n".join(lines) + "\n"


def _axis_cells(spec: SweepSpec, name: str) -> tuple[list[str], Any]:
    """Tick labels and a function value -> cell index of one map axis."""
    a = spec.axis(name)
    if a.values:
        vals = list(a.values)
        return [str(v) if a.categorical else f"{v:g}" for v in vals], (lambda v: vals.index(v))
    lo, hi = a.range
    n = spec.bins
    if a.log:
        edges = np.geomspace(lo, hi, n + 1)
        centers = np.sqrt(edges[:-1] * edges[1:])
    else:
        edges = np.linspace(lo, hi, n + 1)
        centers = 0.5 * (edges[:-1] + edges[1:])
    return [f"{c:.3g}" for c in centers], (lambda v: int(min(n - 1, max(0, np.searchsorted(edges, v) - 1))))


def map_cells(spec: SweepSpec, rows: Sequence[dict[str, Any]], x: str, y: str) -> dict[str, Any]:
    """The 2-D cells of one map (see the module docstring).

    Parameters
    ----------
    spec : SweepSpec
    rows : sequence of dict
    x, y : str
        Axis names.

    Returns
    -------
    dict
        ``xlabels``, ``ylabels`` and, per algorithm, arrays (ny, nx) ``stability``, ``overshoot_pct``,
        ``settling_time_5pct_s`` (inf: never settles), ``spectral_radius`` and ``diverged`` (1 where
        a scenario of the cell diverged); NaN where no scenario falls.
    """
    xl, xi = _axis_cells(spec, x)
    yl, yi = _axis_cells(spec, y)
    others = [a for a in spec.axes if a.name not in (x, y)]
    out: dict[str, Any] = {"xlabels": xl, "ylabels": yl}
    keys = ("stability", "overshoot_pct", "settling_time_5pct_s", "spectral_radius", "diverged")
    for alg in spec.algorithms:
        cells = {k: np.full((len(yl), len(xl)), np.nan) for k in keys}
        for r in rows:
            if r["algorithm"] != alg:
                continue
            if not spec.random and any(r[a.name] != a.nominal for a in others):
                continue
            j, i = yi(r[y]), xi(r[x])
            settle = r["settling_time_5pct_s"]
            vals = {"stability": _stability_class(r),
                    "overshoot_pct": math.inf if r["overshoot_pct"] is None else r["overshoot_pct"],
                    "settling_time_5pct_s": math.inf if settle is None else settle,
                    "spectral_radius": r["spectral_radius"], "diverged": float(r["diverged"])}
            for k in keys:  # the worst case per cell (grids: one scenario per cell)
                old = cells[k][j, i]
                cells[k][j, i] = vals[k] if np.isnan(old) else max(old, vals[k])
        out[alg] = cells
    return out


def write_maps(spec: SweepSpec, rows: Sequence[dict[str, Any]], out: Path) -> list[str]:
    """One PNG per pair of ``spec.maps`` (see the module docstring); returns the file names."""
    plt = pyplot()
    from matplotlib.colors import BoundaryNorm, ListedColormap  # matplotlib: optional, figures only

    files = []
    algs = spec.algorithms
    for x, y in spec.maps:
        cells = map_cells(spec, rows, x, y)
        nx, ny = len(cells["xlabels"]), len(cells["ylabels"])
        fig, axes = plt.subplots(3, len(algs), figsize=(3.6 * len(algs) + 1.2, 8.4), squeeze=False,
                                 constrained_layout=True)
        settle_all = [v for a in algs for v in cells[a]["settling_time_5pct_s"].ravel() if np.isfinite(v)]
        over_all = [v for a in algs for v in cells[a]["overshoot_pct"].ravel() if np.isfinite(v)]
        scales = {
            "stability": (ListedColormap(["#2ca02c", "#ffbf00", "#d62728"]), BoundaryNorm([-0.5, 0.5, 1.5, 2.5], 3)),
            "overshoot_pct": (None, (0.0, min(OVERSHOOT_CAP_PCT, max(over_all, default=1.0)) or 1.0)),
            "settling_time_5pct_s": (None, (0.0, max(settle_all, default=spec.run.duration_s))),
        }
        titles = {"stability": "stability (0 ok, 1 bounded, 2 diverged)",
                  "overshoot_pct": "overshoot % (grey: diverged)",
                  "settling_time_5pct_s": "5 % settling s (black: never, grey: diverged)"}
        for row, key in enumerate(("stability", "overshoot_pct", "settling_time_5pct_s")):
            mesh = None
            for col, alg in enumerate(algs):
                ax = axes[row][col]
                z = np.ma.masked_invalid(np.where(np.isinf(cells[alg][key]), 1e300, cells[alg][key]))
                if key == "stability":
                    cmap, norm = scales[key]
                    mesh = ax.pcolormesh(np.arange(nx + 1) - 0.5, np.arange(ny + 1) - 0.5, z, cmap=cmap, norm=norm)
                else:
                    cmap = plt.get_cmap("viridis").with_extremes(over="black", bad="white")
                    vmin, vmax = scales[key][1]
                    mesh = ax.pcolormesh(np.arange(nx + 1) - 0.5, np.arange(ny + 1) - 0.5, z, cmap=cmap, vmin=vmin,
                                         vmax=vmax)
                    div = np.ma.masked_where(~(cells[alg]["diverged"] == 1.0), np.ones((ny, nx)))
                    ax.pcolormesh(np.arange(nx + 1) - 0.5, np.arange(ny + 1) - 0.5, div,
                                  cmap=ListedColormap(["0.65"]), vmin=0.0, vmax=2.0)
                rho = np.ma.masked_invalid(cells[alg]["spectral_radius"])
                if nx > 1 and ny > 1 and rho.count() and np.nanmin(rho.filled(np.nan)) < 1.0 < np.nanmax(
                        rho.filled(np.nan)):
                    ax.contour(np.arange(nx), np.arange(ny), rho, levels=[1.0], colors="k", linewidths=2.0)
                ax.set_xticks(range(nx), cells["xlabels"], rotation=60 if nx > 6 else 0, fontsize=7)
                ax.set_yticks(range(ny), cells["ylabels"], fontsize=7)
                ax.set_xlabel(x)
                if col == 0:
                    ax.set_ylabel(y)
                ax.set_title(f"{LABEL[alg]}: {titles[key]}", fontsize=8)
            fig.colorbar(mesh, ax=list(axes[row]), extend="neither" if key == "stability" else "max", shrink=0.8,
                         ticks=[0, 1, 2] if key == "stability" else None)
        mode = f"worst case per bin of {spec.samples} samples" if spec.random else "other axes at nominal"
        fig.suptitle(f"{spec.name}: {y} vs {x} ({mode}); black line: eigenvalue boundary", fontsize=9)
        name = f"map_{x}__{y}.png"
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        files.append(name)
    return files


def write_outputs(spec: SweepSpec, out: Path, run: SweepRun | None, maps: bool = True) -> dict[str, Any]:
    """``results.parquet``, ``results.json``, ``summary.md`` and the maps from ``out/chunks``.

    Returns
    -------
    dict
        The ``results.json`` document.
    """
    _, pq = arrow()
    table = read_results(spec, out)
    pq.write_table(table, out / "results.parquet")
    rows = table.to_pylist()
    summary = summarize(spec, rows)
    files = write_maps(spec, rows, out) if maps else []
    doc = {"spec": spec.as_dict(), "fingerprint": spec.fingerprint(), "scenarios": spec.scenarios,
           "summary": summary, "maps": files,
           "run": None if run is None else {"backend": run.backend, "chunks_run": run.chunks_run,
                                            "chunks_reused": run.chunks_reused, "wall_s": run.wall_s,
                                            "compute_s": run.compute_s}}
    (out / "results.json").write_text(json.dumps(json_ready(doc), indent=1))
    (out / "summary.md").write_text(render_summary(spec, summary, run))
    return doc


def main(argv: list[str]) -> int:
    """``ifoadrc sweep SPEC.yaml --out DIR [--scheduler ADDRESS] [--processes N]``; exit 2 on bad input."""
    ap = OptionParser(prog=PROG, description="Robustness maps of IO/FO/IFO-ADRC over many closed-loop scenarios, "
                                             "locally or on a Dask cluster (docs/sweeps.md).")
    ap.add_argument("spec", metavar="SPEC.yaml", help="the sweep file (see docs/sweeps.md)")
    ap.add_argument("--out", type=path_option("--out", "dir"), required=True, metavar="DIR",
                    help="output directory (chunks kept there: the same command resumes)")
    ap.add_argument("--scheduler", default=None, metavar="ADDRESS",
                    help="run on this Dask distributed scheduler (tcp://host:port) instead of locally")
    ap.add_argument("--processes", type=number_option("--processes", "an integer in 1..256", lambda v: 1 <= v <= 256,
                                                      integer=True),
                    default=min(2, os.cpu_count() or 1), metavar="N", help="local worker processes (default: 2)")
    ap.add_argument("--max-scenarios", type=number_option("--max-scenarios", "an integer >= 1", lambda v: v >= 1,
                                                          integer=True),
                    default=MAX_SCENARIOS, metavar="N", help=f"refuse larger sweeps (default: {MAX_SCENARIOS})")
    ap.add_argument("--restart", action="store_true", help="discard the chunks already in DIR")
    ap.add_argument("--no-maps", action="store_true", help="do not write the PNG maps")
    ap.add_argument("--quiet", action="store_true", help="no progress line")
    args = ap.parse_args(argv)
    if args.scheduler is not None and not args.scheduler.strip():
        return usage_error(PROG, "--scheduler='' is not allowed: give the scheduler address (tcp://host:port)")
    try:
        spec = load_sweep(args.spec, args.max_scenarios)
        run = run_sweep(spec, args.out, processes=args.processes, scheduler=args.scheduler, restart=args.restart,
                        progress=not args.quiet)
        doc = write_outputs(spec, Path(args.out), run, maps=not args.no_maps)
    except (SweepSpecError, SweepRunError) as exc:
        return usage_error(PROG, exc)
    for alg, s in doc["summary"].items():
        print(f"{LABEL[alg]}: meets the requirement in {100 * s['meets_requirement']:.1f} % of the box, "
              f"eig-stable {100 * s['eig_stable']:.1f} %, diverged {100 * s['diverged']:.1f} %")
    print(f"{PROG}: wrote {args.out} ({spec.scenarios} scenarios, {run.wall_s:.1f} s)", file=sys.stderr)
    return 0

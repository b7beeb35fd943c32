"""The ``compare`` columns of an experiment: the continuous design and in-process variants.

For every run of a protocol (algorithm x K) the experiment shows side by side what the stack
measured and, when the protocol asks for them (``compare`` in ``ifoadrc_ros.protocol``):

* ``continuous``: the continuous-time design, i.e. the same controller with exactly fractional
  operators closed around the controller's nominal plant (PMSM: the speed loop `eq_45` with the
  ideal current loop and no current limit; LTI: ``b/(s^2 + a_1 s + a_0)``), stepped by the
  project's Laplace inversion (``analysis.step_response``) over the same record;
* one in-process column per ``compare.in_process`` entry: the protocol's twin runs with those
  controller parameters (e.g. ``preset: paper``, the paper's IRID observer).

Free of rclpy (the experiment's ``--in-process`` mode uses it too).
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from ifoadrc_core import analysis as A
from ifoadrc_core.metrics import overshoot_fluctuation, step_metrics, step_row
from ifoadrc_core.plants import speed_loop_b0, speed_loop_plant
from ifoadrc_core.scoring import Scores, score_run
from ifoadrc_core.studies._common import pyplot
from ifoadrc_ros.protocol import CompareSpec, Protocol, RunSpec, Variant

from ._experiment_twin import controller_start_values, twin_run
from .controller_params import _scaling, nominal_motor

__all__ = ["continuous_loop", "continuous_trace", "variant_protocol", "variant_scores", "columns_from_scores",
           "comparison_tables", "plot_comparison", "CONTINUOUS", "summary_sentences"]

#: label of the continuous-design column
CONTINUOUS = "continuous"


def continuous_loop(protocol: Protocol, run: RunSpec) -> A.ADRCLoop:
    """The continuous-time closed loop of one run (exact fractional operators).

    Parameters
    ----------
    protocol : Protocol
    run : RunSpec

    Returns
    -------
    analysis.ADRCLoop
        The run's controller (``algorithm``, K, gains, ``omega_o``, ``gamma``, ``b0``) on the
        controller's nominal plant.
    """
    v = {**controller_start_values(protocol), **run.live_parameters()}
    alg, k = run.algorithm, float(v["gain_scale"])
    if protocol.plant == "lti":
        a0, a1 = (float(x) for x in v["lti.a"])
        b = float(v["lti.b"])
        b0 = float(v["b0"]) or b
    else:
        motor, scaling = nominal_motor(v), _scaling(v)
        num, den = speed_loop_plant(motor, scaling, v["iq_unit"])
        a0, a1, b = float(den[2]), float(den[1]), float(num[0])
        b0 = float(v["b0"]) or speed_loop_b0(motor, scaling, v["iq_unit"])
    kp = k * float(v[f"{alg}.kp"])
    if alg == "io":
        return A.ADRCLoop("io", (a0, a1), b, b0, float(v["omega_o"]), kp=kp, kd=(kp * float(v["io.kd"]),))
    return A.ADRCLoop(alg, (a0, a1), b, b0, float(v["omega_o"]), float(v["gamma"]), kp=kp)


def continuous_trace(protocol: Protocol, run: RunSpec) -> tuple[np.ndarray, np.ndarray]:
    """The continuous design's response to the protocol's reference step (``compare.continuous``).

    Parameters
    ----------
    protocol : Protocol
        One reference step from rest, no load (checked by the protocol parser).
    run : RunSpec

    Returns
    -------
    (t_s, y) : tuple of ndarray
        Simulation time (s, from the step on) and the output in the reference's unit.
    """
    step = protocol.reference.steps[0]
    t, y = A.step_response(continuous_loop(protocol, run), protocol.duration_s - step.t_s)
    return t + step.t_s, y * step.value


def variant_protocol(protocol: Protocol, variant: Variant) -> Protocol:
    """The protocol with the controller entries of an in-process column (and no ``compare``)."""
    return replace(protocol, controller={**protocol.controller, **variant.controller}, compare=CompareSpec())


def variant_scores(protocol: Protocol, runs: list[RunSpec], variant: Variant,
                   status: Callable[[str], None] = lambda s: None) -> tuple[Scores, dict[str, str]]:
    """The twin runs of ``runs`` with the variant's controller parameters, scored.

    Returns
    -------
    (Scores, dict)
        The scores and ``{source: run name}``.
    """
    proto = variant_protocol(protocol, variant)
    controller_start_values(proto)  # a bad parameter fails before any run (ValueError naming the field)
    scores, names = Scores(), {}
    for run in runs:
        status(f"in-process {variant.label}")
        r = twin_run(proto, run)
        scores.extend(score_run(r))
        names[r.source] = run.name
    return scores, names


def columns_from_scores(scores: Scores, names: dict[str, str]) -> tuple[dict[str, dict], dict[str, tuple]]:
    """Rows and traces of one column, by run name.

    Returns
    -------
    (rows, traces) : tuple of dict
        ``{run: score row}`` (the first step of the run) and ``{run: (t_s, output)}``.
    """
    rows: dict[str, dict] = {}
    for r in scores.rows():
        rows.setdefault(names.get(r["source"], r["source"]), r)
    traces = {names.get(r.source, r.source): (np.asarray(r.t_s), np.asarray(r.output)) for r in scores.runs}
    return rows, traces


def continuous_column(protocol: Protocol, runs: list[RunSpec],
                      status: Callable[[str], None] = lambda s: None) -> tuple[dict[str, dict], dict[str, tuple]]:
    """Rows and traces of the continuous design, by run name (same metrics as the scores)."""
    step = protocol.reference.steps[0]
    rows, traces = {}, {}
    for run in runs:
        status("continuous design")
        t, y = continuous_trace(protocol, run)
        m = step_metrics(t, y / step.value, reference=1.0, t_step_s=step.t_s, y0=0.0)  # per unit, as the scores
        rows[run.name] = step_row(run.algorithm, run.gain_scale, m)
        traces[run.name] = (t, y)
    return rows, traces


def comparison_tables(runs: list[RunSpec], columns: dict[str, dict[str, dict]]) -> tuple[str, dict[str, Any]]:
    """Markdown tables of the columns side by side and their overshoot fluctuations.

    Parameters
    ----------
    runs : list of RunSpec
    columns : dict
        ``{label: {run name: row}}`` in display order.

    Returns
    -------
    (markdown, data) : tuple
        The tables and ``{"rows": [...], "overshoot_fluctuation": {label: {alg: value}}}``.
    """
    labels = list(columns)
    metrics = (("overshoot_pct", "overshoot (%)", ".2f"), ("settling_time_s", "t_s 2% (s)", ".4f"),
               ("steady_state_error", "ss error", ".4f"))
    head = ["Algorithm", "K"] + [f"{name}: {lab}" for _, name, _ in metrics for lab in labels]
    lines = ["| " + " | ".join(head) + " |", "|:---|---:|" + "---:|" * (len(head) - 2)]
    data_rows = []
    for run in runs:
        cells = [f"{run.algorithm.upper()}-ADRC", f"{run.gain_scale:g}"]
        entry: dict[str, Any] = {"run": run.name, "algorithm": run.algorithm, "gain_scale": run.gain_scale}
        for key, _, fmt in metrics:
            for lab in labels:
                v = columns[lab].get(run.name, {}).get(key)
                cells.append("never" if v is None and key == "settling_time_s" and run.name in columns[lab]
                             else "-" if v is None else format(v, fmt))
                entry[f"{key}:{lab}"] = v
        lines.append("| " + " | ".join(cells) + " |")
        data_rows.append(entry)
    fl: dict[str, dict[str, float]] = {}
    for lab in labels:
        fl[lab] = {}
        for alg in dict.fromkeys(r.algorithm for r in runs):
            peaks = [columns[lab][r.name]["peak"] for r in runs
                     if r.algorithm == alg and columns[lab].get(r.name, {}).get("peak") is not None]
            if peaks:
                fl[lab][alg] = overshoot_fluctuation(peaks, 1.0)
    algs = list(dict.fromkeys(r.algorithm for r in runs))
    flines = ["| Algorithm | " + " | ".join(labels) + " |", "|:---|" + "---:|" * len(labels)]
    for alg in algs:
        flines.append(f"| {alg.upper()}-ADRC | " + " | ".join(
            f"{fl[lab][alg]:.4f}" if alg in fl[lab] else "-" for lab in labels) + " |")
    md = ("Step metrics per algorithm and K, the columns side by side:\n\n" + "\n".join(lines)
          + "\n\nOvershoot fluctuation (max - min overshoot over K, per unit; the measure of the paper's table_1 "
            "and table_2):\n\n"
          + "\n".join(flines) + "\n")
    return md, {"rows": data_rows, "overshoot_fluctuation": fl}


def summary_sentences(labels: list[str], described: dict[str, str]) -> str:
    """Two sentences on what the comparison shows (``described``: label -> what the column is)."""
    cols = "; ".join(f"'{lab}' = {described[lab]}" for lab in labels if lab in described)
    first = f"Each row is one algorithm at one gain scale K and each column the same step response from: {cols}."
    if CONTINUOUS in labels:
        return (first + f" The closer a column is to '{CONTINUOUS}', the more faithfully that discretization "
                "realizes the designed controller; the overshoot fluctuation (max - min over K) is the paper's "
                "measure of robustness to the gain (table_1, table_2).")
    return first + " The overshoot fluctuation (max - min over K) is the paper's measure of robustness to the gain."


def plot_comparison(outdir: Path, runs: list[RunSpec], traces: dict[str, dict[str, tuple]], unit: str) -> list[Path]:
    """One figure per algorithm, ``compare_<alg>.png``: every K, every column overlaid.

    Parameters
    ----------
    outdir : Path
    runs : list of RunSpec
    traces : dict
        ``{label: {run name: (t_s, output)}}``.
    unit : str
        Unit of the output (axis label).

    Returns
    -------
    list of Path
    """
    plt = pyplot()
    styles = ["-", "--", ":", "-."]
    paths = []
    for alg in dict.fromkeys(r.algorithm for r in runs):
        fig, ax = plt.subplots(figsize=(7.5, 4.5))
        for j, run in enumerate(r for r in runs if r.algorithm == alg):
            color = f"C{j}"
            for i, (lab, tr) in enumerate(traces.items()):
                if run.name in tr:
                    t, y = tr[run.name]
                    ax.plot(t, y, styles[i % len(styles)], color=color, lw=1.2 if i else 1.6,
                            label=f"K={run.gain_scale:g} {lab}")
        ax.set_xlabel("t (s)")
        ax.set_ylabel(f"output ({unit})" if unit else "output")
        ax.set_title(f"{alg.upper()}-ADRC: " + " vs ".join(traces))
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, ncol=len(traces))
        p = outdir / f"compare_{alg}.png"
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        plt.close(fig)
        paths.append(p)
    return paths

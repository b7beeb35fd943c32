"""``ifoadrc experiment PROTOCOL --out DIR``: gain-variation runs on the ROS stack, recorded and scored.

Runs the protocol on the lockstep stack, records every run, scores the bags, and compares the
table with the in-process engine.

For each run of the protocol (every algorithm x every gain scale K, see
``ifoadrc_ros.protocol``) a fresh lockstep stack is started (plant, controller and recorder as
separate processes: the run starts from rest with plant and controller reset); the algorithm
and gains are set live through the controller's parameter services while the plant holds at
t = 0, load steps are applied by holding the plant at their times, and the bag is scored with
``ifoadrc_core.scoring`` (the code of ``ifoadrc score``). The same protocol also runs in-process
(``ifoadrc_core.simulation``, the twin of each run) and the two tables are compared.

DIR receives ``bags/<run>/`` (rosbag2 MCAP), ``logs/<run>/`` (node logs, startup parameters),
``table.md``/``.csv``, ``overshoot_fluctuation.md``/``.csv``, ``segments.csv``, ``results.json``
(``table`` and ``overshoot_fluctuation`` as in the studies, plus the protocol, per-run costs,
the in-process comparison, ``comparison_columns``), ``step_<n>_<alg>.png``, the same files prefixed
``in_process_`` for the twin, ``comparison.md`` and ``summary.md`` (what is printed). With a
``compare`` section (``ifoadrc_ros.protocol``; ``_experiment_compare``) the summary starts with the
columns side by side (continuous design, this run, in-process variants such as the paper's
observer), also in ``design_vs_realization.md``, and ``compare_<alg>.png`` overlays them.

``--in-process`` runs only the twin (no ROS graph; the Section V LTI protocol needs it because
the plant node hosts the PMSM only). Exit codes: 0 all runs scored and equal to the twin within
1e-6 (relative, see ``compare_rows``); 1 a run failed or differs (the rest is still written); 2 invalid protocol/usage.
"""
from __future__ import annotations

import argparse
import math
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

from ifoadrc_core.scoring import Scores, ScoringError, run_from_bag, score_run
from ifoadrc_core.studies.score import annotate_rows, markdown_tables, write_outputs
from ifoadrc_core.validation import OptionParser, cap_message, number_option, path_option
from ifoadrc_ros.protocol import MAX_RUNS, Protocol, ProtocolError, load_protocol

from . import _experiment_compare as C
from ._experiment_twin import controller_start_values, plant_start_values, twin_run
from .plant_params import PLANT_SPECS

__all__ = ["main", "checked_protocol", "compare_rows", "COMPARED"]

#: Metrics compared between the stack and the twin, with the floor of the relative difference
#: |a - b| / max(|b|, floor) (per-unit quantities against 1, % against 1 %, times against 1 ms).
COMPARED = {"overshoot_pct": 1.0, "settling_time_s": 1e-3, "settling_time_5pct_s": 1e-3, "rise_time_s": 1e-3,
            "peak": 1.0, "steady_state_error": 1.0, "iae": 1e-3, "itae": 1e-6}
_TOLERANCE = 1e-6


class _Progress:
    """One status line on a terminal (rewritten in place); periodic lines otherwise."""

    def __init__(self, total: int, stream=sys.stderr) -> None:
        self.total, self.stream = total, stream
        self.tty = hasattr(stream, "isatty") and stream.isatty()
        self.t0 = time.monotonic()
        self.done_wall: list[float] = []
        self.current = ""
        self._last_plain = 0.0
        self._width = 0

    def _eta(self) -> str:
        if not self.done_wall:
            return ""
        left = (self.total - len(self.done_wall)) * (sum(self.done_wall) / len(self.done_wall))
        return f", about {left:.0f} s left"

    def status(self, text: str) -> None:
        line = f"[experiment {min(len(self.done_wall) + 1, self.total)}/{self.total}] {self.current}: {text} " \
               f"({time.monotonic() - self.t0:.0f} s{self._eta()})"
        if self.tty:
            self.stream.write("\r" + line.ljust(self._width))
            self._width = len(line)
            self.stream.flush()
        elif time.monotonic() - self._last_plain > 10.0:
            self._last_plain = time.monotonic()
            print(line, file=self.stream, flush=True)

    def line(self, text: str) -> None:
        if self.tty and self._width:
            self.stream.write("\r" + " " * self._width + "\r")
            self._width = 0
        print(f"[experiment] {text}", file=self.stream, flush=True)


def compare_rows(ros: list[dict[str, Any]], twin: list[dict[str, Any]]) -> dict[str, Any]:
    """Compare the stack's score rows with the in-process twin's.

    Parameters
    ----------
    ros, twin : list of dict
        Score rows (one per run and step, with ``run`` and the :data:`COMPARED` metrics).

    Returns
    -------
    dict
        ``max_relative_difference`` per metric (``|a - b| / max(|b|, floor)``, floors in
        :data:`COMPARED`) over matching rows, ``mismatches`` (one line each; a ``None`` metric must
        be ``None`` on both sides) and the number of compared pairs. Equal: every difference <= 1e-6.
    """
    by_run = {r["run"]: r for r in twin}
    worst: dict[str, float] = {m: 0.0 for m in COMPARED}
    mismatches: list[str] = []
    pairs = 0
    for r in ros:
        t = by_run.get(r["run"])
        if t is None:
            mismatches.append(f"{r['run']}: no in-process row")
            continue
        pairs += 1
        for m in COMPARED:
            a, b = r.get(m), t.get(m)
            if (a is None) != (b is None):
                mismatches.append(f"{r['run']}: {m} is {a} on the stack and {b} in-process")
            elif a is not None:
                rel = abs(a - b) / max(abs(b), COMPARED[m])
                worst[m] = max(worst[m], rel if math.isfinite(rel) else math.inf)
        for key in ("algorithm", "gain_scale"):
            if r.get(key) != t.get(key):
                mismatches.append(f"{r['run']}: {key} is {r.get(key)} on the stack and {t.get(key)} in-process")
    return {"pairs": pairs, "max_relative_difference": worst, "mismatches": mismatches,
            "equal": not mismatches and all(v <= _TOLERANCE for v in worst.values()) and pairs > 0}


def _comparison_md(cmp: dict[str, Any]) -> str:
    lines = ["| Metric | max relative difference (stack vs in-process) |", "|:---|---:|"]
    lines += [f"| {m} | {v:.2e} |" for m, v in cmp["max_relative_difference"].items()]
    text = "\n".join(lines) + "\n"
    if cmp["mismatches"]:
        text += "\nMismatches:\n\n" + "\n".join(f"- {m}" for m in cmp["mismatches"]) + "\n"
    return text


def checked_protocol(path: Path, max_runs: int = MAX_RUNS, in_process: bool = False) -> Protocol:
    """The protocol file ``path`` checked as ``ifoadrc experiment`` does before it starts anything.

    Parameters
    ----------
    path : Path
        The protocol YAML.
    max_runs : int, optional
        ``--max-runs``.
    in_process : bool, optional
        ``--in-process`` (no plant node: its plant kinds are not checked).

    Returns
    -------
    Protocol
        ``ProtocolError`` (or a ``ValueError`` of a node parameter check): one line.
    """
    protocol = load_protocol(path, max_runs=max_runs)
    problem = _check_plant(protocol, in_process)
    if problem:
        raise ProtocolError(problem)
    if protocol.plant == "pmsm":
        controller_start_values(protocol)
        plant_start_values(protocol)
    for variant in protocol.compare.in_process:
        controller_start_values(C.variant_protocol(protocol, variant))
    return protocol


def _check_plant(protocol: Protocol, in_process: bool) -> str | None:
    if in_process:
        return None
    choices = next((s.choices for s in PLANT_SPECS if s.name == "plant"), ())
    if protocol.plant not in choices:
        return (f"{protocol.source}: plant={protocol.plant!r} is not hosted by the plant node (it offers: "
                f"{', '.join(choices)}); run this protocol with --in-process")
    return None


def build_parser() -> argparse.ArgumentParser:
    """The ``ifoadrc experiment`` argument parser."""
    p = OptionParser(prog="ifoadrc experiment", description=__doc__.splitlines()[0])
    p.add_argument("protocol", type=Path, help="protocol YAML (e.g. config/experiment_section6.yaml)")
    p.add_argument("--out", type=path_option("--out", "dir"), required=True,
                   help="output directory (bags, tables, plots, results.json)")
    p.add_argument("--in-process", action="store_true", help="run the protocol with the in-process engine only")
    p.add_argument("--only", action="append", default=[], metavar="RUN",
                   help="run only runs whose name contains RUN (repeatable; e.g. ifo_K1.4)")
    p.add_argument("--timeout", type=number_option("--timeout", "a finite number > 0 s", lambda v: v > 0),
                   default=30.0, help="seconds a stack gets to start (default 30)")
    p.add_argument("--retries", type=number_option("--retries", "an integer >= 0", lambda v: v >= 0, integer=True),
                   default=1, help="attempts more for a failed run (default 1)")
    p.add_argument("--max-runs", type=number_option("--max-runs", "an integer >= 1", lambda v: v >= 1, integer=True),
                   default=MAX_RUNS, help=f"most runs a protocol may have (default {MAX_RUNS}; more must be asked for)")
    p.add_argument("--no-figures", action="store_true", help="do not write PNG step responses")
    p.add_argument("--force", action="store_true",
                   help="replace the bags and logs of earlier runs of the same names in --out")
    return p


def main(argv: list[str]) -> int:
    """Run ``ifoadrc experiment``.

    Parameters
    ----------
    argv : list of str
        Arguments after ``experiment``.

    Returns
    -------
    int
        0 all runs scored and equal to the twin; 1 a run failed or differs; 2 invalid protocol or usage.
    """
    args = build_parser().parse_args(argv)
    try:
        protocol = checked_protocol(args.protocol, args.max_runs, args.in_process)
    except (ProtocolError, ValueError) as exc:
        print(cap_message(f"ifoadrc experiment: {exc}"), file=sys.stderr)
        return 2
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"ifoadrc experiment: {args.out}: cannot create the output directory: {exc.strerror}", file=sys.stderr)
        return 2
    runs = [r for r in protocol.runs() if not args.only or any(s in r.name for s in args.only)]
    if not runs:
        print(cap_message(f"ifoadrc experiment: --only {' '.join(args.only)} matches no run of {protocol.source} "
                          f"(runs: {', '.join(r.name for r in protocol.runs())})"), file=sys.stderr)
        return 2
    if args.force:
        for r in runs:
            _discard(args.out, r.name)
    if not args.in_process:
        taken = [r.name for r in runs if (args.out / "bags" / r.name).exists()]
        if taken:
            print(f"ifoadrc experiment: {args.out / 'bags' / taken[0]} exists already: choose a new --out directory "
                  f"or add --force to replace it", file=sys.stderr)
            return 2
    return _execute(protocol, runs, args)


def _execute(protocol: Protocol, runs: list, args: argparse.Namespace) -> int:

    out: Path = args.out
    progress = _Progress(len(runs))
    mode = "in-process engine" if args.in_process else "ROS lockstep stack (fresh stack per run)"
    progress.line(f"{protocol.name}: {len(runs)} runs of {protocol.duration_s:g} s simulated "
                  f"({protocol.ticks} plant steps at {protocol.rate_hz:g} Hz) on the {mode} -> {out}")
    failures: list[str] = []
    stack_scores, twin_scores = Scores(), Scores()
    names: dict[str, str] = {}
    costs: list[dict[str, Any]] = []
    session = None
    t_start = time.monotonic()
    try:
        if not args.in_process:
            from ._experiment_stack import RunFailed, StackSession  # rclpy: not for --in-process

            session = StackSession(timeout_s=args.timeout)
        for run in runs:
            progress.current = f"{run.name}"
            t_run = time.monotonic()
            progress.status("in-process twin")
            twin = twin_run(protocol, run)
            twin_scores.extend(score_run(twin))
            names[twin.source] = run.name
            if session is not None:
                for attempt in range(args.retries + 1):
                    try:
                        res = session.run(protocol, run, out, dict(os.environ), progress.status)
                        scored = score_run(run_from_bag(res.bag))
                        bad = _label_problem(scored, run)
                        if bad:
                            raise RunFailed(bad)
                        names[str(res.bag)] = run.name
                        stack_scores.extend(scored)
                        costs.append(dict(res.as_dict(), attempt=attempt + 1))
                        progress.line(f"{run.name}: startup {res.startup_s:.1f} s, run {res.run_s:.1f} s "
                                      f"({res.steps_per_s:.0f} steps/s), bag {res.bag}")
                        break
                    except (RunFailed, ScoringError, Exception) as exc:  # noqa: BLE001 - one line per run
                        msg = f"{run.name}: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}"
                        if attempt < args.retries:
                            progress.line(f"{msg}; retrying")
                            _discard(out, run.name)
                            continue
                        failures.append(msg)
                        progress.line(msg)
            progress.done_wall.append(time.monotonic() - t_run)
    except KeyboardInterrupt:
        progress.line("interrupted: writing what was scored")
        failures.append("interrupted")
    finally:
        if session is not None:
            session.close()
    main_scores = twin_scores if args.in_process else stack_scores
    compare_text, compare_data = _compare(protocol, runs, out, main_scores, names, args, progress)
    wall = time.monotonic() - t_start
    annotate = {src: {"run": name} for src, name in names.items()}
    twin_res = write_outputs(out, twin_scores, figures=not args.no_figures, stem="in_process",
                             extra={"protocol": protocol.as_dict(), "mode": "in-process"}, annotate=annotate)
    text = [f"# {protocol.name}\n", protocol.description + "\n" if protocol.description else "",
            f"Runs: {len(runs)} x {protocol.duration_s:g} s simulated at {protocol.rate_hz:g} Hz; "
            f"reference {protocol.reference.initial:g} -> "
            + ", ".join(f"{s.value:g} at {s.t_s:g} s" for s in protocol.reference.steps)
            + f" {protocol.reference_unit}; wall time {wall:.1f} s.\n"]
    if compare_text:
        text.append("## Design vs realization\n\n" + compare_text)
    extra: dict[str, Any] = {"protocol": protocol.as_dict(), "wall_time_s": wall, "failures": failures}
    if compare_data:
        extra["comparison_columns"] = compare_data
    if args.in_process:
        text.append(markdown_tables(twin_scores, "In-process engine"))
        extra["mode"] = "in-process"
        write_outputs(out, twin_scores, figures=False, extra=extra, annotate=annotate)
        code = 1 if failures else 0
    else:
        rows = annotate_rows(stack_scores.rows(), annotate)
        cmp = compare_rows(rows, twin_res["table"])
        extra.update({"mode": "ros-lockstep", "reset": "fresh stack per run", "runs": costs,
                      "comparison_with_in_process": cmp, "cost": _cost_summary(costs)})
        res = write_outputs(out, stack_scores, figures=not args.no_figures, extra=extra, annotate=annotate)
        (out / "comparison.md").write_text(_comparison_md(cmp))
        text.append(markdown_tables(stack_scores, "ROS stack (recorded bags, scored offline)"))
        text.append(markdown_tables(twin_scores, "In-process engine, same protocol"))
        text.append("### Stack vs in-process\n\n" + _comparison_md(cmp))
        c = res["cost"]
        if c:
            text.append(f"Cost per run (fresh stack): startup {c['startup_s_median']:.1f} s, run "
                        f"{c['run_s_median']:.1f} s at {c['steps_per_s_median']:.0f} steps/s (medians).\n")
        code = 1 if failures or not cmp["equal"] else 0
    summary = "\n".join(t for t in text if t)
    (out / "summary.md").write_text(summary)
    print(summary)
    progress.line(f"done in {wall:.1f} s -> {out}" + (f" ({len(failures)} failed)" if failures else ""))
    return code


def _describe(protocol: Protocol, controller: dict[str, Any]) -> str:
    """A few words on a column's controller: its preset and the parameters it changes."""
    preset = controller.get("preset", protocol.controller.get("preset", "accurate"))
    paper = "order 7, faithful, as in Section V" if protocol.plant == "lti" else "order 5, faithful, as in Section VI"
    what = {"accurate": "the accurate observer (Oustaloup 7, integral; the default)",
            "paper": f"the paper's IRID observer ({paper})"}.get(preset, f"preset {preset}")
    others = ", ".join(f"{k}={v}" for k, v in controller.items() if k != "preset")
    return what + (f" and {others}" if others else "")


def _compare(protocol: Protocol, runs: list, out: Path, main_scores: Scores, names: dict[str, str],
             args: argparse.Namespace, progress: _Progress) -> tuple[str, dict[str, Any]]:
    """The ``compare`` columns beside the main one: tables, figures, two sentences (empty without ``compare``)."""
    if not protocol.compare:
        return "", {}
    main_label = "in_process" if args.in_process else "stack"
    columns: dict[str, dict] = {}
    traces: dict[str, dict] = {}
    described: dict[str, str] = {}
    t0 = time.monotonic()
    if protocol.compare.continuous:
        progress.current = "compare"
        columns[C.CONTINUOUS], traces[C.CONTINUOUS] = C.continuous_column(protocol, runs, progress.status)
        described[C.CONTINUOUS] = "the continuous-time design (exact fractional operators" + (
            ", the continuous plant)" if protocol.plant == "lti" else ", ideal current loop, no current limit)")
    columns[main_label], traces[main_label] = C.columns_from_scores(main_scores, names)
    described[main_label] = ("the ROS lockstep stack" if main_label == "stack" else "the in-process engine") \
        + " with " + _describe(protocol, {})
    for v in protocol.compare.in_process:
        scores, vnames = C.variant_scores(protocol, runs, v, progress.status)
        columns[v.label], traces[v.label] = C.columns_from_scores(scores, vnames)
        described[v.label] = "the in-process engine with " + _describe(protocol, dict(v.controller))
    md, data = C.comparison_tables(runs, columns)
    sentences = C.summary_sentences(list(columns), described)
    figures = [] if args.no_figures else C.plot_comparison(out, runs, traces, protocol.reference_unit)
    text = sentences + "\n\n" + md + "".join(f"\nFigure: {p.name}" for p in figures) + ("\n" if figures else "")
    (out / "design_vs_realization.md").write_text(text)
    data.update({"columns": list(columns), "described": described, "summary": sentences,
                 "wall_time_s": time.monotonic() - t0})
    return text, data


def _cost_summary(costs: list[dict[str, Any]]) -> dict[str, float]:
    if not costs:
        return {}
    med = lambda key: sorted(c[key] for c in costs)[len(costs) // 2]
    return {"startup_s_median": med("startup_s"), "run_s_median": med("run_s"),
            "steps_per_s_median": med("steps_per_s"), "startup_s_total": sum(c["startup_s"] for c in costs),
            "run_s_total": sum(c["run_s"] for c in costs)}


def _label_problem(scores, run) -> str | None:
    steps = scores.scored
    if not steps:
        return "the bag holds no step response"
    for s in steps:
        lab = s.segment.label
        if lab.algorithm != run.algorithm or lab.gain_scale != run.gain_scale:
            return (f"the bag labels its step response {lab.algorithm} K={lab.gain_scale}, the run set "
                    f"{run.algorithm} K={run.gain_scale:g}")
    return None


def _discard(out: Path, name: str) -> None:

    for sub in ("bags", "logs"):
        shutil.rmtree(out / sub / name, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

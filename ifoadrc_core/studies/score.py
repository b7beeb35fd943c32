"""``ifoadrc score BAG... [--out DIR]``: step-response tables from recorded bags (no ROS needed).

Each bag is split into segments at reference steps and parameter changes
(``ifoadrc_core.scoring``); every step response is labelled with its algorithm and gains and
scored (overshoot %, settling 2 %/5 %, rise 10-90 %, peak M_K, steady-state error, IAE, ITAE,
per unit of the step); gain groups (same algorithm, step and settings, different gains) get
their overshoot fluctuation. Prints the Markdown table in the layout of the paper's
``table_1``/``table_2`` and the fluctuation table. With ``--out DIR`` it writes
``table.md``/``table.csv`` (scored step responses), ``segments.csv`` (every segment),
``overshoot_fluctuation.md``/``.csv``, ``results.json`` (``table`` and ``overshoot_fluctuation``
as in the studies' results, plus ``overshoot_fluctuation_groups``, ``segments``, ``sources``)
and ``step_<n>_<algorithm>.png`` (the step responses of each gain group).

A bag that cannot be read (missing, empty, truncated beyond repair, corrupt, without the
measurement topic) is reported in one line naming the file and the problem; the other bags are
still scored and written; the exit code is then 1 (also when a bag was read only in part).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any, Sequence

from ..bags import BagError
from ..metrics import FLUCTUATION_COLUMNS, STEP_COLUMNS, Column, render_csv, render_markdown
from ..scoring import Scores, ScoringError, run_from_bag, score_run
from ..validation import OptionParser, cap_message, path_option
from ._common import LABEL, json_ready, pyplot

__all__ = ["main", "write_outputs", "markdown_tables", "score_bags", "results_dict", "annotate_rows",
           "plot_groups", "TABLE_COLUMNS"]

#: The printed table: the paper's table_1/table_2 columns, then IAE and ITAE.
TABLE_COLUMNS: tuple[Column, ...] = STEP_COLUMNS + (Column("iae", "IAE (s)", ".4g"), Column("itae", "ITAE (s^2)", ".4g"))

_CSV_EXTRA = ("peak_time_s", "final_value", "source", "segment", "kind", "t_start_s", "t_end_s", "samples",
              "unit", "kp", "kd_s")


def _csv_columns(rows: Sequence[dict[str, Any]], base: Sequence[Column]) -> tuple[Column, ...]:
    keys = [c.key for c in base]
    extra = [k for k in _CSV_EXTRA if k not in keys]
    extra += sorted({k for r in rows for k in r if k not in keys and k not in extra and k not in ("changed",)})
    return tuple(base) + tuple(Column(k, k) for k in extra)


def _display(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    return [dict(r, algorithm=LABEL.get(r["algorithm"], r["algorithm"])) for r in rows]


def _fl_rows(fluct: dict[str, float]) -> list[dict[str, Any]]:
    out = []
    for key, value in fluct.items():
        alg, _, n = key.partition("#")
        name = LABEL.get(alg, alg) + (f" #{n}" if n else "")
        out.append({"algorithm": name, "overshoot_fluctuation": value})
    return out


def markdown_tables(scores, title: str = "") -> str:
    """The step-response table and the overshoot-fluctuation table as Markdown.

    Parameters
    ----------
    scores : Scores
    title : str
        Heading (``### title``) above the tables; none when empty.

    Returns
    -------
    str
    """
    rows = scores.rows()
    parts = []
    if title:
        parts.append(f"### {title}\n")
    if rows:
        parts.append(render_markdown(_display(rows), TABLE_COLUMNS))
        fl = scores.fluctuation()
        parts.append("Overshoot fluctuation (max M_K - min M_K) / reference per gain group:\n")
        parts.append(render_markdown(_fl_rows(fl), FLUCTUATION_COLUMNS))
    else:
        parts.append("(no step response was scored)\n")
    return "\n".join(parts)


def annotate_rows(rows: list[dict[str, Any]], annotate: dict[str, dict] | None) -> list[dict[str, Any]]:
    """Merge ``annotate[row["source"]]`` into each row (in place).

    Parameters
    ----------
    rows : list of dict
        Table rows with a ``source``.
    annotate : dict[str, dict] or None
        Extra fields per source.

    Returns
    -------
    list of dict
        ``rows``.
    """
    if annotate:
        for r in rows:
            r.update(annotate.get(r.get("source"), {}))
    return rows


def results_dict(scores, annotate: dict[str, dict] | None = None) -> dict[str, Any]:
    """``results.json`` content of a :class:`~ifoadrc_core.scoring.Scores`.

    Parameters
    ----------
    scores : Scores
    annotate : dict[str, dict] or None
        Extra fields per source, merged into its rows.

    Returns
    -------
    dict[str, Any]
        ``table``, ``overshoot_fluctuation``, ``overshoot_fluctuation_groups``, ``segments``,
        ``sources``.
    """
    return {"table": annotate_rows(scores.rows(), annotate), "overshoot_fluctuation": scores.fluctuation(),
            "overshoot_fluctuation_groups": [g.as_dict() for g in scores.groups()],
            "segments": annotate_rows([s.row() for s in scores.segments], annotate),
            "sources": [{"source": r.source, "samples": len(r), "unit": r.unit, "output": r.output_name,
                         "problems": list(r.problems)} for r in scores.runs]}


def _slug(text: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "._-" else "_" for ch in text).strip("_")


def plot_groups(outdir: Path, scores, prefix: str = "step") -> list[Path]:
    """One PNG per gain group: its step responses over the time since the step, the final
    reference and its ±2 % band.

    Parameters
    ----------
    outdir : Path
        Existing output directory.
    scores : Scores
    prefix : str
        File names ``<prefix>_<n>_<algorithm>.png``.

    Returns
    -------
    list of Path
        The files written.
    """
    plt = pyplot()
    runs = {r.source: r for r in scores.runs}
    paths = []
    for n, g in enumerate(scores.groups(), start=1):
        fig, ax = plt.subplots(figsize=(7.5, 4.0))
        t_end = 0.0
        for m in g.members:
            run, s = runs[m.source], m.segment
            t = run.t_s[s.start:s.stop] - run.t_s[s.start]
            t_end = max(t_end, float(t[-1]))
            k = s.label.gain_scale
            tag = Path(m.source).name
            ax.plot(t, run.output[s.start:s.stop], lw=1.2, label=f"K = {k:g}" + (f" ({tag})" if tag else "")
                    if k is not None else tag)
        a = g.step_to - g.step_from
        ax.plot([0, t_end], [g.step_to] * 2, color="0.3", lw=0.8, ls="--", label="reference")
        ax.fill_between([0, t_end], g.step_to - 0.02 * abs(a), g.step_to + 0.02 * abs(a), color="0.85", lw=0,
                        label="±2 %")
        ax.set_xlabel("time since the step (s)")
        ax.set_ylabel(f"{runs[g.members[0].source].output_name} ({g.unit})" if g.unit else "y")
        ax.set_title(f"{LABEL.get(g.algorithm, g.algorithm)}: step {g.step_from:g} -> {g.step_to:g} {g.unit}, "
                     f"fluctuation {g.overshoot_fluctuation:.4f}")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
        fig.tight_layout()
        path = outdir / f"{prefix}_{n}_{_slug(g.algorithm)}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def write_outputs(outdir: Path, scores, *, figures: bool = True, stem: str = "", extra: dict | None = None,
                  annotate: dict[str, dict] | None = None) -> dict:
    """Write the tables, ``results.json`` (merged with ``extra``) and figures.

    Parameters
    ----------
    outdir : Path
        Output directory (created).
    scores : Scores
    figures : bool
        Also write the step-response PNGs.
    stem : str
        Prefix of the file names (``""``: ``table.md``, ``results.json``, ...;
        ``"in_process"``: ``in_process_table.md``, ..., ``in_process_results.json``).
    extra : dict or None
        Merged into results.json.
    annotate : dict[str, dict] or None
        Extra row fields per source (e.g. the experiment's run name).

    Returns
    -------
    dict
        The results.json content.
    """
    outdir.mkdir(parents=True, exist_ok=True)
    pre = f"{stem}_" if stem else ""
    rows = annotate_rows(scores.rows(), annotate)
    (outdir / f"{pre}table.md").write_text(render_markdown(_display(rows), TABLE_COLUMNS))
    (outdir / f"{pre}table.csv").write_text(render_csv(rows, _csv_columns(rows, TABLE_COLUMNS)))
    seg_rows = annotate_rows([s.row() for s in scores.segments], annotate)
    seg_cols = _csv_columns(seg_rows, (Column("algorithm", "algorithm", ""), Column("gain_scale", "K")))
    (outdir / f"{pre}segments.csv").write_text(render_csv(seg_rows, seg_cols))
    fl = _fl_rows(scores.fluctuation())
    (outdir / f"{pre}overshoot_fluctuation.md").write_text(render_markdown(fl, FLUCTUATION_COLUMNS))
    (outdir / f"{pre}overshoot_fluctuation.csv").write_text(render_csv(fl, FLUCTUATION_COLUMNS))
    res = results_dict(scores, annotate)
    if figures and scores.scored:
        res["figures"] = [p.name for p in plot_groups(outdir, scores, prefix=f"{pre}step")]
    res.update(extra or {})
    res = json_ready(res)
    (outdir / f"{pre}results.json").write_text(json.dumps(res, indent=1))
    return res


def score_bags(paths: Sequence[str], namespace: str | None = None, report=print):
    """Score every bag.

    Parameters
    ----------
    paths : sequence of str
        Bag directories or ``.mcap`` files.
    namespace : str or None
        Namespace of the stack's topics; default: the one in each bag.
    report : callable
        Called with each one-line failure message as it happens.

    Returns
    -------
    scores : Scores
        Every bag that could be read, the bags read in part included.
    failures : list of str
        One line per problem.
    """
    scores, failures = Scores(), []
    for path in paths:
        try:
            run = run_from_bag(path, namespace=namespace)
        except (BagError, ScoringError) as exc:
            failures.append(str(exc))
            report(str(exc))
            continue
        except (OSError, ValueError) as exc:  # e.g. unreadable file, inconsistent columns
            msg = f"{path}: cannot be scored: {exc}"
            failures.append(msg)
            report(msg)
            continue
        for p in run.problems:
            failures.append(p)
            report(p)
        part = score_run(run)
        if not part.scored:
            msg = f"{path}: no step response found (segments: {', '.join(s.segment.kind for s in part.segments)})"
            failures.append(msg)
            report(msg)
        scores.extend(part)
    return scores, failures


def main(argv: list[str]) -> int:
    """``ifoadrc score BAG... [--out DIR]``; returns 1 when a bag failed or was read in part."""
    ap = OptionParser(prog="ifoadrc score", description=__doc__.splitlines()[0])
    ap.add_argument("bags", nargs="+", metavar="BAG", help="bag directories (or .mcap files)")
    ap.add_argument("--out", type=path_option("--out", "dir"), default=None, help="write tables, results.json and figures to DIR")
    ap.add_argument("--namespace", default=None, help="namespace of the stack's topics (default: the one in the bag)")
    ap.add_argument("--no-figures", action="store_true", help="do not write the PNG step responses")
    args = ap.parse_args(argv)
    scores, failures = score_bags(args.bags, args.namespace,
                                  report=lambda msg: print(cap_message(f"ifoadrc score: {msg}"), file=sys.stderr))
    if scores.runs:
        print(markdown_tables(scores, f"Step responses ({len(scores.scored)} scored, "
                                      f"{len(scores.runs)} bag(s))"))
    if args.out is not None and scores.runs:
        write_outputs(args.out, scores, figures=not args.no_figures, extra={"problems": failures})
        print(f"ifoadrc score: wrote {args.out}", file=sys.stderr)
    return 1 if failures else 0

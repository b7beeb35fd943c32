"""Step metrics of segments, table rows, gain groups and their overshoot fluctuation.

Every step-response segment is scored with :func:`ifoadrc_core.metrics.step_metrics` on the
output normalized by its step, ``x(t) = (y(t) - r_0) / (r_1 - r_0)`` against the unit reference
(the form of the paper's tables and of the studies: the peak M_K, the steady-state error, IAE and
ITAE are per unit of the step; ``peak_<unit>`` etc. give them in the run's unit). A *gain group*
is the set of step responses with the same algorithm, the same step (r_0 -> r_1) and the same
closed-loop settings apart from the gains (``Label.settings``, compared on the parameters both
sides know), so its members differ only in K or in the auxiliary-law gains; its overshoot fluctuation is ``(max M_K - min M_K) / 1`` (`Section V`,
``metrics.overshoot_fluctuation``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import numpy as np

from ..metrics import StepMetrics, overshoot_fluctuation, step_metrics, step_row
from ._run import ALGORITHMS, Run
from ._segments import Segment, split_segments

__all__ = ["SegmentScore", "GainGroup", "Scores", "score_run", "score_runs", "gain_groups"]


@dataclass(frozen=True)
class SegmentScore:
    """A segment with its metrics.

    Parameters
    ----------
    source : str
        The run it belongs to.
    segment : Segment
    metrics : StepMetrics or None
        Metrics on the output normalized by the step; None when not scored.
    reason : str or None
        Why it is not scored.
    unit, unit_tag : str
        Unit of the run and its tag in row names.
    """

    source: str
    segment: Segment
    metrics: StepMetrics | None
    reason: str | None
    unit: str = "r/min"
    unit_tag: str = "rpm"

    def row(self) -> dict[str, Any]:
        """Table row: the studies' ``table`` fields first, then the segment's details.

        Returns
        -------
        dict[str, Any]
            ``step_row`` fields (per unit of the step), then ``peak_<unit>``,
            ``steady_state_error_<unit>``, IAE and ITAE in the run's unit and the segment.
        """
        s, lab = self.segment, self.segment.label
        extra: dict[str, Any] = {
            "source": self.source, "segment": s.index, "kind": s.kind, "t_start_s": s.t_start_s,
            "t_end_s": s.t_end_s, "samples": s.samples, f"step_from_{self.unit_tag}": s.step_from,
            f"step_to_{self.unit_tag}": s.step_to, "unit": self.unit, "kp": lab.kp, "kd_s": lab.kd_s,
            "changed": list(s.changed)}
        if self.metrics is None:
            return {"algorithm": lab.algorithm, "gain_scale": lab.gain_scale, "scored": False,
                    "reason": self.reason, **extra}
        m, a = self.metrics, s.step_to - s.step_from
        extra.update({f"peak_{self.unit_tag}": s.step_from + m.peak * a,
                      f"steady_state_error_{self.unit_tag}": m.steady_state_error * a,
                      f"iae_{self.unit_tag}_s": m.iae * abs(a), f"itae_{self.unit_tag}_s2": m.itae * abs(a)})
        k = math.nan if lab.gain_scale is None else lab.gain_scale
        return step_row(lab.algorithm, k, m, scored=True, **extra)


@dataclass(frozen=True)
class GainGroup:
    """Step responses that differ only in their gains (see the module docstring).

    Parameters
    ----------
    algorithm : str
    step_from, step_to : float
        The step r_0 -> r_1 (run unit).
    settings : tuple of (str, Any)
        The closed-loop settings all members share.
    members : tuple of SegmentScore
        Sorted by gain scale.
    unit : str
    """

    algorithm: str
    step_from: float
    step_to: float
    settings: tuple[tuple[str, Any], ...]
    members: tuple[SegmentScore, ...]
    unit: str = "r/min"

    @property
    def overshoot_fluctuation(self) -> float:
        """``(max M_K - min M_K) / 1`` over the members (per unit of the step)."""
        return overshoot_fluctuation([m.metrics.peak for m in self.members], 1.0)

    @property
    def gain_scales(self) -> list[float | None]:
        """Gain scale K of each member."""
        return [m.segment.label.gain_scale for m in self.members]

    @property
    def name(self) -> str:
        """``"<algorithm> <r_0> -> <r_1> <unit>"``."""
        return f"{self.algorithm} {self.step_from:g} -> {self.step_to:g} {self.unit}"

    def as_dict(self) -> dict[str, Any]:
        """The group as plain data (``overshoot_fluctuation_groups`` of results.json)."""
        return {"algorithm": self.algorithm, "step_from": self.step_from, "step_to": self.step_to,
                "unit": self.unit, "gain_scales": self.gain_scales,
                "peaks": [m.metrics.peak for m in self.members],
                "members": [{"source": m.source, "segment": m.segment.index} for m in self.members],
                "overshoot_fluctuation": self.overshoot_fluctuation,
                "settings": {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.settings}}


def _compatible(a: tuple[tuple[str, Any], ...], b: tuple[tuple[str, Any], ...]) -> bool:
    """Settings that agree on every parameter both of them know."""
    da, db = dict(a), dict(b)
    return all(da[k] == db[k] for k in da.keys() & db.keys())


def gain_groups(scores: Iterable[SegmentScore]) -> list[GainGroup]:
    """Group the scored step responses (order: algorithm as in io, fo, ifo; then first seen).

    Members share algorithm, step and unit, and their settings agree on every parameter both
    know: a parameter missing on one side (a bag without the plant's snapshot, a node version
    with one parameter more) does not split a group. A segment compatible with several groups
    joins the one sharing the most known parameters with it; on a tie it opens its own.

    Parameters
    ----------
    scores : iterable of SegmentScore
        Unscored segments are left out.

    Returns
    -------
    list of GainGroup
    """
    groups: list[tuple[tuple, list[SegmentScore]]] = []
    for sc in scores:
        if sc.metrics is None:
            continue
        lab = sc.segment.label
        head = (lab.algorithm, sc.segment.step_from, sc.segment.step_to, sc.unit)
        match = [g for g in groups if g[0][0] == head and all(_compatible(lab.settings, m.segment.label.settings)
                                                               for m in g[1])]
        # the most specific match: the group sharing the most known parameters with the segment
        shared = [len(dict(lab.settings).keys() & dict(g[0][1]).keys()) for g in match]
        best = [g for g, n in zip(match, shared) if n == max(shared)] if match else []
        if len(best) == 1:
            best[0][1].append(sc)
        else:
            groups.append(((head, lab.settings), [sc]))
    order = {a: i for i, a in enumerate(ALGORITHMS)}
    groups.sort(key=lambda g: order.get(g[0][0][0], len(order)))  # stable: first seen within an algorithm
    out = []
    for (head, settings), members in groups:
        members = sorted(members, key=lambda s: (s.segment.label.gain_scale is None, s.segment.label.gain_scale or 0.0))
        common = tuple(kv for kv in settings if all(kv in m.segment.label.settings for m in members))
        out.append(GainGroup(head[0], head[1], head[2], common, tuple(members), head[3]))
    return out


def _score_segment(run: Run, seg: Segment, min_samples: int, tail_fraction: float) -> SegmentScore:
    def skip(reason: str) -> SegmentScore:
        return SegmentScore(run.source, seg, None, reason, run.unit, run.unit_tag)

    if not seg.is_step:
        return skip(f"no reference step at its start ({seg.kind})")
    if seg.samples < min_samples:
        return skip(f"{seg.samples} samples: fewer than {min_samples}")
    sl = slice(seg.start, seg.stop)
    t, y = run.t_s[sl], run.output[sl]
    if not np.all(np.isfinite(y)):
        return skip("the output is not finite in this segment")
    x = (y - seg.step_from) / (seg.step_to - seg.step_from)
    m = step_metrics(t, x, 1.0, 0.0, t_step_s=float(t[0]), tail_fraction=tail_fraction)
    return SegmentScore(run.source, seg, m, None, run.unit, run.unit_tag)


@dataclass
class Scores:
    """Scores of one or more runs: every segment, the scored rows, the gain groups.

    Parameters
    ----------
    segments : list of SegmentScore
        Every segment of every run, scored or not.
    runs : list of Run
        The runs scored.
    """

    segments: list[SegmentScore] = field(default_factory=list)
    runs: list[Run] = field(default_factory=list)

    @property
    def scored(self) -> list[SegmentScore]:
        """The scored segments."""
        return [s for s in self.segments if s.metrics is not None]

    def rows(self) -> list[dict[str, Any]]:
        """Scored step responses as table rows, ordered like the paper's tables (algorithm io,
        fo, ifo; then K; then source and time)."""
        order = {a: i for i, a in enumerate(ALGORITHMS)}
        rows = [s.row() for s in self.scored]
        return sorted(rows, key=lambda r: (order.get(r["algorithm"], len(order)),
                                           math.inf if r["gain_scale"] is None or math.isnan(r["gain_scale"])
                                           else r["gain_scale"], r["source"], r["t_start_s"]))

    def groups(self) -> list[GainGroup]:
        """The gain groups of the scored segments (:func:`gain_groups`)."""
        return gain_groups(self.scored)

    def fluctuation(self) -> dict[str, float]:
        """``{algorithm: fluctuation}`` as in the studies' ``results.json``; an algorithm with
        several gain groups gets one entry per group, ``"<alg>#<n>"`` (n = 1, 2, ...)."""
        groups = self.groups()
        count: dict[str, int] = {}
        for g in groups:
            count[g.algorithm] = count.get(g.algorithm, 0) + 1
        seen: dict[str, int] = {}
        out = {}
        for g in groups:
            seen[g.algorithm] = seen.get(g.algorithm, 0) + 1
            key = g.algorithm if count[g.algorithm] == 1 else f"{g.algorithm}#{seen[g.algorithm]}"
            out[key] = g.overshoot_fluctuation
        return out

    def extend(self, other: "Scores") -> None:
        """Append the segments and runs of ``other``."""
        self.segments += other.segments
        self.runs += other.runs


def score_run(run: Run, *, min_samples: int = 10, tail_fraction: float = 0.02) -> Scores:
    """Split ``run`` (:func:`split_segments`) and score every step-response segment.

    Parameters
    ----------
    run : Run
    min_samples : int
        Shorter step segments are listed but not scored.
    tail_fraction : float
        Share of a segment averaged for its final value (``metrics.step_metrics``).

    Returns
    -------
    Scores
    """
    segs = split_segments(run)
    return Scores([_score_segment(run, s, min_samples, tail_fraction) for s in segs], [run])


def score_runs(runs: Sequence[Run], **options: Any) -> Scores:
    """:func:`score_run` of each run, joined.

    Parameters
    ----------
    runs : sequence of Run
    **options
        Keyword arguments of :func:`score_run`.

    Returns
    -------
    Scores
    """
    out = Scores()
    for run in runs:
        out.extend(score_run(run, **options))
    return out

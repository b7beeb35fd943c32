"""Split a run into segments at reference steps, parameter changes and gaps.

A boundary is placed at

* every reference transition: a sample where the reference differs from the previous one
  (consecutive changing samples, e.g. a ramp, form one transition from the value before it to
  the value after it), and at the first sample when ``reference_before`` differs from it;
* every epoch whose parameter change affects the closed loop (``Epoch.changed`` non-empty);
* every gap (missing samples).

Each segment runs from its boundary to the next (or the end). A segment is a *step response*
when a reference transition starts it; its step goes from the reference before the boundary to
the reference after the transition. The parameters in force at its first sample label it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._run import Label, Run

__all__ = ["Segment", "split_segments"]


@dataclass(frozen=True)
class Segment:
    """Samples ``[start, stop)`` of a run.

    Parameters
    ----------
    index : int
        Position in the run's segments.
    start, stop : int
        Sample range.
    t_start_s, t_end_s : float
        Times of the first and last sample, s.
    kind : str
        ``"reference step"`` (one-sample transition), ``"reference ramp"`` (over several
        samples), ``"parameter change"``, ``"gap"`` (after missing samples) or ``"start"``
        (first segment without a step).
    step_from, step_to : float
        Reference before the boundary and after the transition (equal unless the segment is
        a step response).
    label : Label
        Parameters in force at its first sample.
    changed : tuple of str
        Closed-loop parameters that changed at the boundary.
    """

    index: int
    start: int
    stop: int
    t_start_s: float
    t_end_s: float
    kind: str
    step_from: float
    step_to: float
    label: Label
    changed: tuple[str, ...] = ()

    @property
    def is_step(self) -> bool:
        """True for a step response (a reference transition with r_1 != r_0 starts it)."""
        return self.kind in ("reference step", "reference ramp") and self.step_to != self.step_from

    @property
    def samples(self) -> int:
        """Number of samples."""
        return self.stop - self.start


def _transitions(ref: np.ndarray, before: float) -> list[tuple[int, int]]:
    """(first changing sample, first sample after the transition) pairs."""
    n = ref.size
    if n == 0:
        return []
    prev = np.concatenate(([before], ref[:-1]))
    idx = np.nonzero(ref != prev)[0]
    if idx.size == 0:
        return []
    breaks = np.nonzero(np.diff(idx) > 1)[0]
    starts = np.concatenate(([idx[0]], idx[breaks + 1]))
    ends = np.concatenate((idx[breaks], [idx[-1]])) + 1
    return list(zip(starts.tolist(), ends.tolist()))


def split_segments(run: Run) -> list[Segment]:
    """The segments of ``run`` in time order (see the module docstring).

    Parameters
    ----------
    run : Run

    Returns
    -------
    list of Segment
    """
    n = len(run)
    if n == 0:
        return []
    ref = run.reference
    trans = {s: e for s, e in _transitions(ref, float(run.reference_before))}
    params = {e.index: e.changed for e in run.epochs if e.index > 0 and e.changed}
    gaps = {i for i in run.gaps if 0 < i < n}
    bounds = sorted({0} | set(trans) | set(params) | gaps)
    out: list[Segment] = []
    for j, b in enumerate(bounds):
        stop = bounds[j + 1] if j + 1 < len(bounds) else n
        before = float(run.reference_before) if b == 0 else float(ref[b - 1])
        if b in trans:
            end = min(trans[b], stop)
            kind = "reference step" if end - b == 1 else "reference ramp"
            to = float(ref[end - 1])
        else:
            kind = "gap" if b in gaps else ("parameter change" if b in params else "start")
            to = before = float(ref[b])
        if b in gaps and b in trans:
            kind = "gap"  # the samples before the step are missing: not a clean step response
        epoch = run.epoch_at(b)
        out.append(Segment(j, b, stop, float(run.t_s[b]), float(run.t_s[stop - 1]), kind, before, to,
                           epoch.label, params.get(b, ())))
    return out

"""Scoring of step responses: runs (bags or in-process traces) -> segments -> metrics tables.

::

    from ifoadrc_core.scoring import run_from_bag, score_run
    scores = score_run(run_from_bag("bags/ifo_k1.0"))
    scores.rows()          # table rows: algorithm, gain_scale, overshoot_pct, settling_time_s, ...
    scores.fluctuation()   # {"ifo": (max M_K - min M_K) / 1, ...} per gain group

A run is split at reference steps, parameter changes (``/parameter_events`` + the recorder's
parameter snapshot) and gaps; each step-response segment is labelled with the algorithm and
gains in force and scored with ``ifoadrc_core.metrics`` (overshoot %, settling 2 %/5 %, rise
time, peak, steady-state error, IAE, ITAE) on the output normalized by its step.

Depends on ``ifoadrc_core.bags`` (mcap, rosbags, zstandard, lz4) and ``ifoadrc_core.metrics``;
no ROS, no matplotlib.
"""
from ._bag import ScoringError, open_for_scoring, run_from_bag
from ._run import ALGORITHMS, GAIN_KEYS, Epoch, Label, Run, label_of, relevant_changes, run_from_trace
from ._score import GainGroup, Scores, SegmentScore, gain_groups, score_run, score_runs
from ._segments import Segment, split_segments

__all__ = [
    "ALGORITHMS", "Epoch", "GAIN_KEYS", "GainGroup", "Label", "Run", "Scores", "ScoringError", "Segment",
    "SegmentScore", "gain_groups", "label_of", "open_for_scoring", "relevant_changes", "run_from_bag",
    "run_from_trace", "score_run", "score_runs", "split_segments",
]

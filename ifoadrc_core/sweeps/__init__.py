"""Robustness sweeps: many closed-loop runs over gains, observer and plant parameters.

``ifoadrc sweep SPEC.yaml --out DIR`` (``ifoadrc_core.studies.sweep``) runs a sweep file
(:func:`load_sweep`, :class:`SweepSpec`): every scenario (:func:`point`) gets the exact
eigenvalue check and a simulated step (:func:`evaluate_chunk`); chunks of scenarios run locally
or on a Dask cluster (:func:`run_sweep`), each finished chunk is kept in ``DIR/chunks`` (a
killed sweep resumes), and the rows go to ``DIR/results.parquet`` (:func:`read_results`).
"""
from ._evaluate import LIMIT_TOLERANCE, RESULT_COLUMNS, Point, chunk_points, evaluate_chunk, n_chunks, point, points
from ._runner import Progress, SweepRunError, SweepRun, arrow, chunk_task, read_results, results_schema, run_sweep
from ._spec import (AXES, DISCRETIZATIONS, MAX_SCENARIOS, PRESETS, Axis, Requirement, RunSettings, SweepSpec,
                    SweepSpecError, load_sweep, parse_sweep)

__all__ = ["SweepSpec", "SweepSpecError", "Axis", "RunSettings", "Requirement", "parse_sweep", "load_sweep",
           "AXES", "PRESETS", "DISCRETIZATIONS", "MAX_SCENARIOS", "Point", "point", "points", "chunk_points",
           "n_chunks", "evaluate_chunk", "RESULT_COLUMNS", "LIMIT_TOLERANCE", "run_sweep", "SweepRun", "SweepRunError",
           "read_results",
           "results_schema", "Progress", "chunk_task", "arrow"]

"""Scenarios of a sweep and their evaluation: the exact eigenvalue check and the simulated run.

Scenario ``index = point * len(algorithms) + algorithm``: every parameter point runs with every
algorithm (the same values and the same noise seed, so the algorithms meet the same plants).
The point's values and seed come from ``numpy.random.SeedSequence([spec.seed, point])`` only, so
a scenario is the same whichever chunk, process or machine runs it.

Per scenario (:func:`evaluate_chunk`):

* ``eig_stable``, ``spectral_radius``: :func:`ifoadrc_core.analysis.discrete_loop_stability` of
  the implemented speed-loop controller's ``linear_realization()`` closed around the ZOH of the
  true plant: `eq_45` of the true motor (section6; the current loop taken as ideal there) or
  ``b / (s (s + a_o))`` (section5, `eq_53_`; exact as long as no limit is active);
* the simulated step 0 -> ``run.step`` from rest (section6: the PMSM servo of
  ``presets.section6_scenario``, each on the compiled closed loop of ``simulation.simulate``; section5:
  ``BatchADRC`` on ``BatchLTIPlant``), on the feedback n_f (section6) or y (section5) per unit of
  the step: ``finite``, ``tail_error`` (max |r - y| / |step| over the last ``run.tail_fraction``),
  ``tail_saturated`` (i_q* or u at its limit anywhere in that tail), ``well_behaved`` (finite,
  tail_error <= ``run.tail_error_max`` and not tail_saturated: a loop in a limit cycle between
  the current limits is not), ``diverged`` (the simulated loop is unstable: not finite, or the
  tail error exceeds the step itself, or a limit cycle at the limits in the tail), the step
  metrics of ``metrics.step_metrics`` (overshoot, 2 % and 5 % settling, rise time, steady-state
  error, IAE), ``peak_abs_actuator`` (peak measured |i_q| in A, section6; peak |u|, section5),
  ``limit_fraction`` (share of the run with i_q* or u at its limit) and ``meets_requirement``
  (eig-stable, well-behaved, overshoot and 5 % settling within ``requirement``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any, Sequence

import numpy as np

from ..analysis import discrete_loop_stability, plant_ss_zoh
from ..controllers import ADRCConfig, ADRCController, BatchADRC
from ..metrics import step_metrics
from ..plants import BatchLTIPlant, LTIPlantParams, SensorParams, speed_loop_b0, speed_loop_plant
from ..presets import PAPER_SECTION5_OBSERVER, PAPER_SECTION6_OBSERVER, OBSERVER_PRESETS, SECTION5, SECTION5_DESIGN, \
    section6_adrc_config, section6_scenario
from ..simulation import run_batch
from ._spec import SweepSpec

__all__ = ["Point", "point", "points", "chunk_points", "n_chunks", "evaluate_chunk", "RESULT_COLUMNS",
           "LIMIT_TOLERANCE"]

#: A command counts as "at its limit" when |u| >= (1 - LIMIT_TOLERANCE) * limit.
LIMIT_TOLERANCE = 1e-3
#: Result columns (after the axis columns), in the order of the results file.
RESULT_COLUMNS = ("eig_stable", "spectral_radius", "finite", "tail_error", "tail_saturated", "diverged", "well_behaved",
                  "overshoot_pct", "settling_time_s", "settling_time_5pct_s", "rise_time_s", "steady_state_error",
                  "iae", "peak_abs_actuator", "limit_fraction", "meets_requirement")


@dataclass(frozen=True)
class Point:
    """One scenario: its index, parameter point, algorithm, seed and parameter values."""

    index: int
    point: int
    algorithm: str
    seed: int
    values: tuple[tuple[str, Any], ...]

    def get(self, spec: SweepSpec, name: str) -> Any:
        """The value of a parameter in this scenario (the nominal one if it is not swept)."""
        for k, v in self.values:
            if k == name:
                return v
        return spec.nominal(name)


def _point_values(spec: SweepSpec, p: int) -> tuple[tuple[tuple[str, Any], ...], int]:
    ss = np.random.SeedSequence([spec.seed, p])
    seed = int(ss.generate_state(1, dtype=np.uint32)[0])
    if not spec.random:
        vals = []
        rest = p
        for a in reversed(spec.axes):  # the last axis varies fastest
            rest, i = divmod(rest, len(a.values))
            vals.append((a.name, a.values[i]))
        return tuple(reversed(vals)), seed
    rng = np.random.default_rng(ss)
    vals = []
    for a in spec.axes:
        if a.values:
            vals.append((a.name, a.values[int(rng.integers(len(a.values)))]))
        elif a.log:
            lo, hi = math.log(a.range[0]), math.log(a.range[1])
            vals.append((a.name, float(math.exp(rng.uniform(lo, hi)))))
        else:
            vals.append((a.name, float(rng.uniform(*a.range))))
    return tuple(vals), seed


def point(spec: SweepSpec, index: int) -> Point:
    """Scenario ``index`` of the sweep (see the module docstring).

    Parameters
    ----------
    spec : SweepSpec
    index : int
        0 <= index < spec.scenarios.

    Returns
    -------
    Point
    """
    p, a = divmod(index, len(spec.algorithms))
    vals, seed = _point_values(spec, p)
    return Point(index, p, spec.algorithms[a], seed, vals)


def points(spec: SweepSpec, indices: Sequence[int] | range | None = None) -> list[Point]:
    """Scenarios of the sweep (all of them by default).

    Parameters
    ----------
    spec : SweepSpec
    indices : sequence of int, optional

    Returns
    -------
    list of Point
    """
    return [point(spec, i) for i in (range(spec.scenarios) if indices is None else indices)]


def n_chunks(spec: SweepSpec) -> int:
    """Number of chunks (tasks) of the sweep: ``ceil(scenarios / chunk_size)``."""
    return -(-spec.scenarios // spec.chunk_size)


def chunk_points(spec: SweepSpec, chunk: int) -> list[Point]:
    """The scenarios of one chunk: indices ``chunk * chunk_size`` up to the next chunk's first."""
    lo = chunk * spec.chunk_size
    return points(spec, range(lo, min(lo + spec.chunk_size, spec.scenarios)))


def _observer(spec: SweepSpec, p: Point) -> dict[str, Any]:
    disc = p.get(spec, "discretization")
    if disc == "paper":
        return dict(PAPER_SECTION5_OBSERVER if spec.preset == "section5" else PAPER_SECTION6_OBSERVER)
    return dict(OBSERVER_PRESETS[disc])


def _common(spec: SweepSpec, p: Point) -> dict[str, Any]:
    return dict(omega_o_rad_s=float(p.get(spec, "omega_o_rad_s")), gamma=float(p.get(spec, "gamma")),
                **_observer(spec, p))


def _section5(spec: SweepSpec, p: Point) -> tuple[ADRCConfig, LTIPlantParams]:
    b = SECTION5["b"]
    cfg = section6_adrc_config(p.algorithm, float(p.get(spec, "gain_scale")), b0=b / float(p.get(spec, "b_ratio")),
                               kfp=SECTION5["kfp"], kip=SECTION5_DESIGN["kip"], kid_s=SECTION5_DESIGN["kid_s"],
                               speed_loop_rate_hz=SECTION5["fs_hz"], current_limit_A=spec.run.u_limit,
                               **_common(spec, p))
    a_o = SECTION5["a_o"] * float(p.get(spec, "pole_scale"))
    return cfg, LTIPlantParams(a=(0.0, a_o), b=b, ts_s=1.0 / SECTION5["fs_hz"])


def _section6(spec: SweepSpec, p: Point):
    nominal = spec.motor
    true = replace(nominal, j_kg_m2=nominal.j_kg_m2 * float(p.get(spec, "inertia_scale")),
                   rs_ohm=nominal.rs_ohm * float(p.get(spec, "resistance_scale")),
                   ld_H=nominal.ld_H * float(p.get(spec, "inductance_scale")),
                   lq_H=nominal.lq_H * float(p.get(spec, "inductance_scale")))
    k = float(p.get(spec, "gain_scale"))
    sc = section6_scenario(p.algorithm, k, step_rpm=spec.run.step, duration_s=spec.run.duration_s,
                           load_torque_N_m=float(p.get(spec, "load_torque_N_m")), plant_motor=true,
                           motor=nominal, b0=speed_loop_b0(nominal) / float(p.get(spec, "b_ratio")),
                           name=f"sweep {p.index}", **_common(spec, p))
    sensors = SensorParams(speed_filter_tc_s=sc.servo.scaling.speed_filter_tc_s,
                           current_noise_std_A=float(p.get(spec, "current_noise_std_A")), seed=p.seed)
    sc = sc.with_(sensors=sensors, log_estimates=False)
    num, den = speed_loop_plant(true, sc.servo.scaling, sc.servo.iq_unit)
    return sc, (num[0], (den[2], den[1]))


def _stability(cfg: ADRCConfig, b: float, a: tuple[float, float], cache: dict) -> tuple[bool, float]:
    lin = cache.get(cfg)
    if lin is None:
        lin = cache[cfg] = ADRCController(cfg).linear_realization()
    res = discrete_loop_stability(lin, plant_ss_zoh(b, a, cfg.ts_s))
    return bool(res.stable), float(res.spectral_radius)


def _row(spec: SweepSpec, t: np.ndarray, y: np.ndarray, u_ref: np.ndarray, limit: float, actuator: np.ndarray,
         stab: tuple[bool, float]) -> dict[str, Any]:
    """Result columns of one run (y and the reference per unit of the step)."""
    row: dict[str, Any] = {"eig_stable": stab[0], "spectral_radius": stab[1]}
    finite = bool(np.all(np.isfinite(y)) and np.all(np.isfinite(u_ref)))
    n = len(t)
    tail = slice(n - max(1, int(round(spec.run.tail_fraction * n))), n)
    at_limit = np.abs(u_ref) >= (1.0 - LIMIT_TOLERANCE) * limit if math.isfinite(limit) else np.zeros(n, bool)
    row["finite"] = finite
    row["limit_fraction"] = float(np.mean(at_limit))
    row["tail_saturated"] = bool(np.any(at_limit[tail]))
    with np.errstate(all="ignore"):
        row["tail_error"] = float(np.max(np.abs(1.0 - y[tail]))) if finite else math.inf
        row["peak_abs_actuator"] = float(np.max(np.abs(actuator))) if finite else math.inf
    row["diverged"] = not finite or row["tail_error"] > 1.0 or row["tail_saturated"]
    row["well_behaved"] = finite and row["tail_error"] <= spec.run.tail_error_max and not row["tail_saturated"]
    keys = ("overshoot_pct", "settling_time_s", "settling_time_5pct_s", "rise_time_s", "steady_state_error", "iae")
    if finite:
        m = step_metrics(t, y, 1.0).as_dict()
        row.update({k: m[k] for k in keys})
    else:
        row.update({k: None for k in keys})
    q = spec.requirement
    settle = row["settling_time_5pct_s"]
    row["meets_requirement"] = bool(row["well_behaved"] and stab[0] and row["overshoot_pct"] is not None
                                    and row["overshoot_pct"] <= q.overshoot_pct_max and settle is not None
                                    and settle <= q.settling_time_5pct_s_max)
    return row


def _run_section5(spec: SweepSpec, pts: Sequence[Point], cache: dict) -> list[dict[str, Any]]:
    built = [_section5(spec, p) for p in pts]
    cfgs, plants = [c for c, _ in built], [pl for _, pl in built]
    ts = plants[0].ts_s
    n = int(round(spec.run.duration_s / ts))
    ctrl, plant = BatchADRC(cfgs), BatchLTIPlant(plants)
    Y = np.empty((n, len(pts)))
    U = np.empty((n, len(pts)))
    r = np.full(len(pts), spec.run.step)
    with np.errstate(all="ignore"):  # an unstable loop without limits overflows: reported as not finite
        for k in range(n):
            Y[k] = plant.output
            U[k] = ctrl.step(r, Y[k])
            plant.step(U[k])
    t = np.arange(n) * ts
    rows = []
    for j, (cfg, pl) in enumerate(built):
        stab = _stability(cfg, pl.b, pl.a, cache)
        rows.append(_row(spec, t, Y[:, j] / spec.run.step, U[:, j], cfg.u_max, U[:, j], stab))
    return rows


def _run_section6(spec: SweepSpec, pts: Sequence[Point], cache: dict) -> list[dict[str, Any]]:
    built = [_section6(spec, p) for p in pts]
    scs = [sc for sc, _ in built]
    traces = run_batch(scs)  # the compiled closed loop per scenario (noise-free ones; noisy: the Python loop)
    rows = []
    for (sc, (b, a)), tr in zip(built, traces):
        stab = _stability(sc.servo.speed_loop, b, a, cache)
        rows.append(_row(spec, tr.t_s, tr.speed_rpm / spec.run.step, tr.i_q_ref_A, sc.servo.speed_loop.u_max,
                         tr.i_q_A, stab))
    return rows


def evaluate_chunk(spec: SweepSpec, pts: Sequence[Point]) -> list[dict[str, Any]]:
    """Evaluate scenarios (see the module docstring); deterministic for given points.

    Parameters
    ----------
    spec : SweepSpec
    pts : sequence of Point
        The scenarios (one chunk).

    Returns
    -------
    list of dict
        One row per scenario: ``index``, ``point``, ``seed``, ``algorithm``, the axis values, then
        :data:`RESULT_COLUMNS`.
    """
    cache: dict = {}
    res = (_run_section5 if spec.preset == "section5" else _run_section6)(spec, pts, cache)
    out = []
    for p, r in zip(pts, res):
        row = {"index": p.index, "point": p.point, "seed": p.seed, "algorithm": p.algorithm}
        row.update({a.name: p.get(spec, a.name) for a in spec.axes})
        row.update(r)
        out.append(row)
    return out

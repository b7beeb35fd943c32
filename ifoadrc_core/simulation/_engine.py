"""The closed-loop engine: one loop for every plant/controller pair, deterministic ticks.

Tick k (t_k = k·ts, ts = the plant period) does, in this order:

    apply the scenario's parameter changes due at t_k  (plant.reconfigure / controller.schedule)
    m = plant.measure();  c = controller.step(m, reference(t_k));  plant.step(c)

which is exactly what the ROS lockstep stack does across processes (plant node: measure, publish,
wait for the command, step; controller node: step on each measurement). Traces are numpy arrays
sampled at t_k (every ``log_every``-th tick).
"""
from __future__ import annotations

import gc
import math
from dataclasses import dataclass, fields, is_dataclass
from operator import attrgetter
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from ._profiles import ProfileLike, as_profile

__all__ = ["ParameterChange", "Trace", "simulate"]


@dataclass(frozen=True)
class ParameterChange:
    """Change parameters of ``target`` ("plant" or "controller") at time ``t_s``.

    Applied at the first tick with t_k >= t_s, before that tick's measurement: plant changes
    through ``plant.reconfigure(**changes)``, controller changes through
    ``controller.schedule(**changes)`` (taking effect at the start of that tick's step) or
    ``controller.reconfigure(**changes)``.
    """

    t_s: float
    target: str
    changes: Mapping[str, Any]

    def __post_init__(self) -> None:
        if not math.isfinite(self.t_s) or self.t_s < 0:
            raise ValueError(f"t_s={self.t_s!r} is out of range: a change time must be a finite number >= 0 s")
        if self.target not in ("plant", "controller"):
            raise ValueError(f"target={self.target!r} is not allowed: choose 'plant' or 'controller'")
        object.__setattr__(self, "changes", dict(self.changes))


class Trace:
    """Result of a run: ``t_s`` and named columns (numpy arrays of equal length).

    Columns are reachable as attributes (``trace.speed_rpm``) or items (``trace["speed_rpm"]``).
    ``columns`` lists their names; ``meta`` holds run information (name, ts, ...).
    """

    def __init__(self, t_s: np.ndarray, data: dict[str, np.ndarray], meta: dict[str, Any] | None = None) -> None:
        self.t_s = t_s
        self.data = data
        self.meta = dict(meta or {})

    @property
    def columns(self) -> list[str]:
        return list(self.data)

    def __getitem__(self, name: str) -> np.ndarray:
        if name == "t_s":
            return self.t_s
        return self.data[name]

    def __getattr__(self, name: str) -> np.ndarray:
        data = self.__dict__.get("data")
        if data is not None and name in data:
            return data[name]
        raise AttributeError(name)

    def __len__(self) -> int:
        return len(self.t_s)

    def to_dict(self) -> dict[str, list[float]]:
        out = {"t_s": self.t_s.tolist()}
        out.update({k: v.tolist() for k, v in self.data.items()})
        return out

    def __repr__(self) -> str:
        return f"Trace({len(self)} samples, columns={self.columns})"


def _to_columns(rows: list[tuple], names: Sequence[str], prefix: str = "") -> dict[str, np.ndarray]:
    """Transpose a list of equal-length tuples into named float arrays (C-level zip, no per-row
    numpy conversion)."""
    if not rows:
        return {}
    cols = list(zip(*rows))
    return {prefix + name: np.array(col, dtype=float) for name, col in zip(names, cols)}


def _columns_of(obj_list: list[Any], prefix: str) -> dict[str, np.ndarray]:
    sample = next((o for o in obj_list if o is not None), None)
    if sample is None or not is_dataclass(sample):
        return {}
    names = [f.name for f in fields(sample) if f.name != "t_s"]
    cls = type(sample)
    nan_row = (math.nan,) * len(names)
    if len(names) == 1:
        get1 = attrgetter(names[0])
        rows = [(get1(o),) if type(o) is cls else nan_row for o in obj_list]
    else:
        try:  # one type throughout (the common case): each column straight from the objects
            n = len(obj_list)
            return {prefix + name: np.fromiter(map(attrgetter(name), obj_list), dtype=float, count=n)
                    for name in names}
        except (AttributeError, TypeError, ValueError):  # missing objects, or values fromiter rejects
            get = attrgetter(*names)
            rows = [get(o) if type(o) is cls else nan_row for o in obj_list]
    return _to_columns(rows, names, prefix)


def simulate(
    plant: Any,
    controller: Any,
    reference: ProfileLike,
    duration_s: float,
    *,
    changes: Iterable[ParameterChange] = (),
    log_every: int = 1,
    meta: Mapping[str, Any] | None = None,
) -> Trace:
    """Run the closed loop for ``duration_s`` from the plant's and controller's present state.

    Parameters
    ----------
    plant : object with ``ts_s``, ``measure()``, ``step(command)`` (and ``log_row()`` with
        ``LOG_FIELDS``, ``reconfigure(**)`` for changes).
    controller : object with ``step(measurement, reference) -> command`` (``log_row()`` with
        ``LOG_FIELDS``, ``schedule(**)`` or ``reconfigure(**)`` for changes).
    reference : number or function of time (s) -> reference (r/min for the PMSM servo).
    duration_s : simulated time; the run has round(duration_s / ts) ticks.
    changes : :class:`ParameterChange` list.
    log_every : keep every n-th tick in the trace.

    The caller resets plant and controller when a run must start from rest (``run_scenario``
    does).
    """
    ts = float(plant.ts_s)
    if not math.isfinite(duration_s) or duration_s <= 0:
        raise ValueError(f"duration_s={duration_s!r} is out of range: it must be a finite number > 0 s")
    if isinstance(log_every, bool) or not isinstance(log_every, int) or log_every < 1:
        raise ValueError(f"log_every={log_every!r} is out of range: it must be an integer >= 1")
    n = int(round(duration_s / ts))
    ref = as_profile(reference)
    k0 = int(getattr(plant, "tick", 0))
    # change schedule as tick indices
    sched: dict[int, list[ParameterChange]] = {}
    for ch in sorted(changes, key=lambda c: c.t_s):
        k = max(0, math.ceil(ch.t_s / ts - 1e-9) - k0)
        if k < n:
            sched.setdefault(k, []).append(ch)
    change_ticks = sorted(sched)

    measure, pstep, cstep = plant.measure, plant.step, controller.step
    plog = getattr(plant, "log_row", None)
    clog = getattr(controller, "log_row", None)
    ms: list[Any] = []
    cs: list[Any] = []
    prow: list[tuple] = []
    crow: list[tuple] = []
    refs: list[float] = []
    ts_list: list[float] = []
    m_app, c_app, r_app, t_app = ms.append, cs.append, refs.append, ts_list.append
    pr_app, cr_app = prow.append, crow.append

    def apply(k: int) -> None:
        for ch in sched[k]:
            if ch.target == "plant":
                plant.reconfigure(**ch.changes)
            elif hasattr(controller, "schedule"):
                controller.schedule(**ch.changes)
            else:
                controller.reconfigure(**ch.changes)

    next_change = change_ticks.pop(0) if change_ticks else -1
    # the trace keeps several new objects per tick alive, which the cyclic garbage collector
    # would rescan over and over; nothing here creates reference cycles
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        for k in range(n):
            if k == next_change:
                apply(k)
                next_change = change_ticks.pop(0) if change_ticks else -1
            t = (k0 + k) * ts
            m = measure()
            r = ref(t)
            if k % log_every == 0:
                if plog is not None:
                    pr_app(plog())
                c = cstep(m, r)
                if clog is not None:
                    cr_app(clog())
                m_app(m)
                c_app(c)
                r_app(r)
                t_app(t)
            else:
                c = cstep(m, r)
            pstep(c)
    finally:
        if gc_was_enabled:
            gc.enable()

    data: dict[str, np.ndarray] = {"reference": np.array(refs, dtype=float)}
    data.update(_columns_of(ms, ""))
    data.update(_columns_of(cs, "cmd_"))
    for rows, owner in ((prow, plant), (crow, controller)):
        names = getattr(owner, "LOG_FIELDS", None)
        if rows and names:
            data.update(_to_columns(rows, names))
    info = {"ts_s": ts, "ticks": n, "log_every": log_every}
    info.update(meta or {})
    return Trace(np.array(ts_list, dtype=float), data, info)

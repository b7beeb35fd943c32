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
import struct
from dataclasses import dataclass, fields, is_dataclass
from itertools import starmap
from operator import attrgetter
from typing import Any, Iterable, Mapping, Sequence

import numpy as np

from ._compiled_engine import covers, run_compiled
from ._profiles import ProfileLike, as_profile

__all__ = ["ScheduledChange", "Trace", "simulate"]


@dataclass(frozen=True)
class ScheduledChange:
    """Change parameters of ``target`` ("plant" or "controller") at time ``t_s``.

    Applied at the first tick with t_k >= t_s, before that tick's measurement: plant changes
    through ``plant.reconfigure(**changes)``, controller changes through
    ``controller.schedule(**changes)`` (taking effect at the start of that tick's step) or
    ``controller.reconfigure(**changes)``.

    Parameters
    ----------
    t_s : float
        Time of the change (s), >= 0.
    target : {"plant", "controller"}
        What changes.
    changes : mapping
        Parameter names and new values (names of the target's ``reconfigure``).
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
        """Names of the data columns (``t_s`` excluded)."""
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

    def __repr__(self) -> str:
        return f"Trace({len(self)} samples, columns={self.columns})"


def _to_columns(rows: list[tuple], names: Sequence[str], prefix: str = "") -> dict[str, np.ndarray]:
    """Transpose a list of equal-length tuples into named float arrays.

    The rows are packed as C doubles in one pass (``struct``, no per-value numpy conversion);
    rows of another length or with values that are not real numbers take the element-wise
    path (``None`` becomes NaN there)."""
    if not rows:
        return {}
    width = len(names)
    try:
        packed = b"".join(starmap(struct.Struct(f"{width}d").pack, rows))
    except (struct.error, TypeError):
        cols = list(zip(*rows))
        return {prefix + name: np.array(col, dtype=float) for name, col in zip(names, cols)}
    table = np.frombuffer(packed, dtype=float).reshape(len(rows), width).T.copy()
    return {prefix + name: table[i] for i, name in enumerate(names)}


def _columns_of(records: list[Any], prefix: str, cls: type) -> dict[str, np.ndarray]:
    """Columns of per-tick dataclass records of type ``cls``, ``t_s`` left out; a record of
    another type (or ``None``) gives a row of NaN."""
    names = [f.name for f in fields(cls) if f.name != "t_s"]
    nan_row = (math.nan,) * len(names)
    if len(names) == 1:
        get1 = attrgetter(names[0])
        rows = [(get1(o),) if type(o) is cls else nan_row for o in records]
    else:
        try:  # one type throughout (the common case): each column straight from the objects
            n = len(records)
            return {prefix + name: np.fromiter(map(attrgetter(name), records), dtype=float, count=n)
                    for name in names}
        except (AttributeError, TypeError, ValueError):  # missing objects, or values fromiter rejects
            get = attrgetter(*names)
            rows = [get(o) if type(o) is cls else nan_row for o in records]
    return _to_columns(rows, names, prefix)


class _Columns:
    """Trace columns gathered chunk by chunk, so that the per-tick objects of a chunk are packed
    into arrays and freed after it (a 1 s PMSM run would otherwise keep ~10 MB of small objects
    alive, which costs more than the packing)."""

    def __init__(self) -> None:
        self.parts: dict[str, list[tuple[int, np.ndarray]]] = {}
        self.rank: dict[str, tuple[int, int]] = {}  # (group, first seen): the column order
        self.sizes: list[int] = []
        self.record_type: dict[str, type | None] = {}

    def chunk(self, refs: list[float], records: Iterable[tuple[str, list[Any]]],
              rows: Iterable[tuple[Sequence[str] | None, list[tuple]]]) -> None:
        """Add one chunk: the references, the measurement/command records (prefix, objects) and
        the log rows (names, tuples)."""
        i = len(self.sizes)
        self.sizes.append(len(refs))
        groups = [{"reference": np.array(refs, dtype=float)}]
        for prefix, objs in records:
            cls = self.record_type.get(prefix)
            if prefix not in self.record_type:  # the first record decides, as for a single chunk
                sample = next((o for o in objs if o is not None), None)
                if sample is not None:
                    cls = self.record_type[prefix] = type(sample) if is_dataclass(sample) else None
            groups.append(_columns_of(objs, prefix, cls) if cls is not None else {})
        for names, chunk_rows in rows:
            groups.append(_to_columns(chunk_rows, names) if chunk_rows and names else {})
        for g, cols in enumerate(groups):
            for name, values in cols.items():
                self.rank.setdefault(name, (g, len(self.rank)))
                self.parts.setdefault(name, []).append((i, values))

    def columns(self) -> dict[str, np.ndarray]:
        """name -> array over all chunks (NaN for chunks before a column's first record)."""
        out: dict[str, np.ndarray] = {}
        for name in sorted(self.parts, key=self.rank.__getitem__):
            parts = self.parts[name]
            if len(parts) == 1 and len(self.sizes) == 1:
                out[name] = parts[0][1]
                continue
            have = dict(parts)
            out[name] = np.concatenate([have[i] if i in have else np.full(size, math.nan)
                                        for i, size in enumerate(self.sizes)])
        return out


#: ticks per chunk of :class:`_Columns` (a few thousand: small enough for the cache, large
#: enough that packing a chunk costs little per tick)
CHUNK_TICKS = 2048


def simulate(
    plant: Any,
    controller: Any,
    reference: ProfileLike,
    duration_s: float,
    *,
    changes: Iterable[ScheduledChange] = (),
    log_every: int = 1,
    meta: Mapping[str, Any] | None = None,
    engine: str = "auto",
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
    changes : :class:`ScheduledChange` list.
    log_every : keep every n-th tick in the trace.
    meta : extra entries of ``Trace.meta``.
    engine : "auto" (the compiled loop of ``_compiled_engine`` for the PMSM servo stack it covers,
        else the Python loop) or "python" (always the Python loop: test oracle, benchmark baseline).

    Returns
    -------
    Trace
        ``t_s`` and the columns ``reference``, the plant's and controller's
        ``LOG_FIELDS``, one row per kept tick.

    The caller resets plant and controller when a run must start from rest (``run_scenario``
    does).
    """
    ts = float(plant.ts_s)
    if not math.isfinite(duration_s) or duration_s <= 0:
        raise ValueError(f"duration_s={duration_s!r} is out of range: it must be a finite number > 0 s")
    if isinstance(log_every, bool) or not isinstance(log_every, int) or log_every < 1:
        raise ValueError(f"log_every={log_every!r} is out of range: it must be an integer >= 1")
    if engine not in ("auto", "python"):
        raise ValueError(f"engine={engine!r} is not allowed: choose 'auto' or 'python'")
    n = int(round(duration_s / ts))
    ref = as_profile(reference)
    k0 = int(getattr(plant, "tick", 0))
    # change schedule as tick indices
    sched: dict[int, list[ScheduledChange]] = {}
    for ch in sorted(changes, key=lambda c: c.t_s):
        k = max(0, math.ceil(ch.t_s / ts - 1e-9) - k0)
        if k < n:
            sched.setdefault(k, []).append(ch)
    change_ticks = sorted(sched)

    measure, pstep, cstep = plant.measure, plant.step, controller.step
    plog = getattr(plant, "log_row", None)
    clog = getattr(controller, "log_row", None)
    row_names = (getattr(plant, "LOG_FIELDS", None), getattr(controller, "LOG_FIELDS", None))
    log = _Columns()

    def apply(k: int) -> None:
        for ch in sched[k]:
            if ch.target == "plant":
                plant.reconfigure(**ch.changes)
            elif hasattr(controller, "schedule"):
                controller.schedule(**ch.changes)
            else:
                controller.reconfigure(**ch.changes)

    info = {"ts_s": ts, "ticks": n, "log_every": log_every}
    info.update(meta or {})
    # the same product as t below: (k0 + k) * ts, k0 + k exact as a double
    t_s = (k0 + np.arange(0, n, log_every, dtype=np.int64)) * ts
    if engine == "auto":
        if covers(plant, controller):
            return Trace(t_s, run_compiled(plant, controller, ref, n, k0, sched, apply, log_every), info)

    next_change = change_ticks.pop(0) if change_ticks else -1
    # a chunk keeps several new objects per tick alive, which the cyclic garbage collector
    # would rescan over and over; nothing here creates reference cycles
    gc_was_enabled = gc.isenabled()
    gc.disable()
    try:
        chunk = max(CHUNK_TICKS, log_every)
        for start in range(0, n, chunk):
            ms: list[Any] = []
            cs: list[Any] = []
            prow: list[tuple] = []
            crow: list[tuple] = []
            refs: list[float] = []
            m_app, c_app, r_app = ms.append, cs.append, refs.append
            pr_app, cr_app = prow.append, crow.append
            for k in range(start, min(n, start + chunk)):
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
                else:
                    c = cstep(m, r)
                pstep(c)
            log.chunk(refs, (("", ms), ("cmd_", cs)), zip(row_names, (prow, crow)))
    finally:
        if gc_was_enabled:
            gc.enable()

    return Trace(t_s, log.columns(), info)

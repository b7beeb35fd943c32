"""A :class:`Run` from a recorded bag of the stack (no ROS needed: ``ifoadrc_core.bags``).

Read from the bag (topic names relative to the stack's namespace NS, see ``ifoadrc_ros.topics``):

* ``NS/measurement`` (JointState): sample k at ``header.stamp`` = k·ts; the output is the entry
  ``speed_rpm`` (PMSM, speed feedback n_f) or ``y`` (LTI). Repeats of a stamp (the plant
  retransmits an unanswered measurement) count once; missing stamps are gaps.
* ``/ifoadrc/parameter_snapshot`` + ``/parameter_events``: the parameters of ``NS/controller``
  and ``NS/plant`` at the start and every change. A change's receive (log) time is mapped to the
  first measurement logged after it; a controller change is then moved back to the tick where
  the controller applied it, read from ``param_seq`` of ``NS/estimates`` (the count of applied
  parameter sets), when that topic was recorded.
* The reference: the controller's ``reference.*`` profile (evaluated on the tick grid exactly as
  the controller does) unless ``NS/speed_ref`` carried messages (they override the profile);
  then ``speed_ref_rpm`` of ``NS/estimates`` (the value the speed loop used), else the
  ``speed_ref`` messages by receive time.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from ..bags import BagError, open_bag, read_parameter_log
from ._run import Epoch, Run, relevant_changes

__all__ = ["run_from_bag", "open_for_scoring", "ScoringError"]

_NS = 1_000_000_000
_OUTPUTS = (("speed_rpm", "r/min", "rpm"), ("y", "", "y"))
_REFERENCE_PARAMS = (("reference.initial_rpm", "reference.times_s", "reference.values_rpm"),
                     ("reference.initial", "reference.times_s", "reference.values"))
_REFERENCE_ESTIMATES = ("speed_ref_rpm", "r")


class ScoringError(Exception):
    """A bag that cannot be scored; the message is one line naming the file and the problem."""


def open_for_scoring(path: Path | str):
    """Open a bag strictly; if it is truncated or damaged, reopen it tolerantly (every complete
    chunk).

    Parameters
    ----------
    path : Path or str
        Bag directory or ``.mcap`` file.

    Returns
    -------
    bag : Bag
    problems : list of str
        One line per problem found (the strict error first when it was reopened).

    Raises
    ------
    BagError
        Nothing can be read.
    """
    try:
        bag = open_bag(path)
        return bag, list(bag.problems)
    except BagError as first:
        try:
            bag = open_bag(path, tolerant=True)
        except BagError:
            raise first from None
        return bag, [str(first)] + [p for p in bag.problems if p != str(first)]


def _find_topic(bag, namespace: str | None, name: str, required: bool = True) -> str | None:
    if namespace is not None:
        ns = "/" + namespace.strip("/") if namespace.strip("/") else ""
        full = f"{ns}/{name}"
        if full in bag.topics:
            return full
        if required:
            bag.require([full])
        return None
    hits = sorted(t for t in bag.topics if t == f"/{name}" or t.endswith(f"/{name}"))
    hits = [t for t in hits if bag.topics[t].message_count > 0] or hits
    if len(hits) > 1:
        raise ScoringError(f"{bag.path}: several {name} topics ({', '.join(hits)}): choose one with --namespace")
    if not hits:
        if required:
            bag.require([f"/{name}"])
        return None
    return hits[0]


def _dedupe(stamps: np.ndarray) -> np.ndarray:
    """Indices of the first message of each stamp, in stamp order."""
    _, first = np.unique(stamps, return_index=True)
    return first


def _profile(params: dict[str, Any]):
    """(initial, times, values) of the controller's reference profile, or None."""
    for keys in _REFERENCE_PARAMS:
        if all(k in params for k in keys):
            init, times, values = (params[k] for k in keys)
            times = np.asarray(times, dtype=float).reshape(-1)
            values = np.asarray(values, dtype=float).reshape(-1)
            if times.size != values.size:
                return None
            return float(init), times, values
    return None


def _evaluate(profile, t: np.ndarray) -> np.ndarray:
    """``Piecewise``: values[i] from times[i] on (``bisect_right``), initial before."""
    init, times, values = profile
    i = np.searchsorted(times, t, side="right")
    return np.where(i > 0, values[np.maximum(i - 1, 0)], init)


def run_from_bag(path: Path | str, *, namespace: str | None = None) -> Run:
    """The :class:`Run` recorded in the bag at ``path``.

    A truncated or damaged bag is read as far as its complete chunks go; ``Run.problems`` says
    so.

    Parameters
    ----------
    path : Path or str
        Bag directory or ``.mcap`` file.
    namespace : str or None
        Namespace of the stack's topics; default: the one found in the bag.

    Returns
    -------
    Run

    Raises
    ------
    ScoringError, BagError
        One line naming the file: the bag is missing, empty, unreadable, or lacks the
        measurement topic or a reference.
    """
    bag, problems = open_for_scoring(path)
    with bag:
        meas_topic = _find_topic(bag, namespace, "measurement")
        ns = meas_topic[: -len("/measurement")]
        bag.require([meas_topic])
        est_topic = _find_topic(bag, ns, "estimates", required=False)
        ref_topic = _find_topic(bag, ns, "speed_ref", required=False)
        topics = [t for t in (meas_topic, est_topic, ref_topic) if t and bag.topics[t].message_count]
        try:
            try:
                series = bag.read_series(topics)
            except BagError:  # a damaged chunk: leave out every chunk that does not read
                problems += bag.drop_damaged_chunks(topics)
                series = bag.read_series(topics)
        except (KeyError, ValueError) as exc:
            raise ScoringError(f"{bag.path}: {meas_topic} cannot be decoded: {exc}") from None
        plog = read_parameter_log(bag)
    meas = series[meas_topic]
    ctrl_node, plant_node = f"{ns}/controller", f"{ns}/plant"
    names = meas["name"]
    if names.dtype == object and names.ndim == 1:
        raise ScoringError(f"{bag.path}: {meas_topic}: the entry names change between messages")
    output = next(((n, u, tag) for n, u, tag in _OUTPUTS if n in list(names[0])), None)
    if output is None:
        raise ScoringError(f"{bag.path}: {meas_topic} has none of the entries {', '.join(n for n, *_ in _OUTPUTS)} "
                           f"(has {', '.join(map(str, names[0]))})")
    out_name, unit, tag = output
    try:
        y_all = meas.named("position", out_name)
    except KeyError as exc:
        raise ScoringError(f"{bag.path}: {exc.args[0]}") from None
    stamps_all = meas.stamp_ns()
    keep = _dedupe(stamps_all)
    stamps, y, log_ns = stamps_all[keep], y_all[keep].astype(float), meas.log_time_ns[keep]
    # logged order of the kept samples (for mapping receive times onto ticks)
    snapshot_c = dict(plog.snapshot.get(ctrl_node, {}))
    snapshot_p = dict(plog.snapshot.get(plant_node, {}))
    if ctrl_node not in plog.snapshot:
        problems.append(f"{bag.path}: no parameter snapshot of {ctrl_node}: segments are labelled from "
                        "/parameter_events only")
    rate = snapshot_p.get("rate_hz") or snapshot_c.get("rate_hz")
    if rate:
        ts = 1.0 / float(rate)
    else:
        ts = float(np.median(np.diff(stamps))) / _NS if stamps.size > 1 else 1.0
    ts_ns = round(ts * _NS)
    k = np.rint(stamps / ts_ns).astype(np.int64)
    t = k * ts
    gaps = (np.nonzero(np.diff(k) > 1)[0] + 1).tolist()
    if gaps:
        problems.append(f"{bag.path}: {meas_topic}: {int(np.sum(np.diff(k) - 1))} samples missing in "
                        f"{len(gaps)} gap(s)")
    # parameter epochs
    seq_ticks = np.empty(0, dtype=np.int64)
    est = series.get(est_topic) if est_topic else None
    if est is not None and len(est):
        try:
            seq = est.named("position", "param_seq")
            ek = np.rint(est.stamp_ns() / ts_ns).astype(np.int64)
            order = np.argsort(ek, kind="stable")
            ek, seq = ek[order], seq[order]
            seq_ticks = ek[1:][np.diff(seq) > 0]
        except KeyError:
            pass
    order_log = np.argsort(log_ns, kind="stable")
    groups: dict[tuple[str, int], dict[str, Any]] = {}
    for c in plog.changes:
        if c.node in (ctrl_node, plant_node):
            groups.setdefault((c.node, c.log_time_ns), {})[c.name] = (c.kind, c.value)
    state = {ctrl_node: dict(snapshot_c), plant_node: dict(snapshot_p)}
    epochs: list[Epoch] = [Epoch(0, float(t[0]), dict(snapshot_c), dict(snapshot_p))]
    last_index, used_seq = 0, -1
    for (node, log_time), params in sorted(groups.items(), key=lambda kv: kv[0][1]):
        # first kept sample logged after the change, as a tick index into the run
        pos = int(np.searchsorted(log_ns[order_log], log_time, side="right"))
        if pos >= order_log.size:
            idx = len(t)  # after the last sample: no effect on the record
        else:
            idx = int(np.min(order_log[pos:])) if pos else 0
        if node == ctrl_node and seq_ticks.size and idx < len(t):
            tick = k[idx]
            cand = seq_ticks[(seq_ticks <= tick) & (seq_ticks > used_seq)]
            if cand.size:  # the earliest applied set not yet matched to an event
                used_seq = int(cand[0])
                idx = int(np.searchsorted(k, cand[0]))
        if idx >= len(t):
            continue
        idx = max(idx, last_index)
        before = state[node]
        after = dict(before)
        for name, (kind, value) in params.items():
            if kind == "deleted":
                after.pop(name, None)
            else:
                after[name] = value
        state[node] = after
        prefix = "" if node == ctrl_node else "plant."
        changed = tuple(prefix + n for n in relevant_changes(before, after))
        prev = epochs[-1]
        new = Epoch(idx, float(t[idx]), dict(state[ctrl_node]), dict(state[plant_node]), changed)
        if idx == prev.index:
            epochs[-1] = Epoch(idx, prev.t_s, new.controller, new.plant,
                               tuple(sorted(set(prev.changed) | set(changed))) if idx else ())
        else:
            epochs.append(new)
        last_index = idx
    ref, before = _reference(bag.path, series, ref_topic, est_topic, epochs, t, k, ts, ts_ns, log_ns, problems)
    aux = {}
    try:
        aux["i_q_A"] = meas.named("position", "i_q_A")[keep].astype(float)
    except KeyError:
        pass
    return Run(str(Path(path)), t, y, ref, tuple(epochs), reference_before=before, gaps=tuple(gaps),
               output_name=out_name, unit=unit, unit_tag=tag, aux=aux, problems=tuple(problems))


def _reference(path, series, ref_topic, est_topic, epochs, t, k, ts, ts_ns, log_ns, problems):
    """(reference at each sample, reference before the first sample)."""
    overridden = ref_topic is not None and ref_topic in series and len(series[ref_topic]) > 0
    profiles = [_profile(dict(e.controller)) for e in epochs]
    if not overridden and all(p is not None for p in profiles):
        ref = np.empty_like(t)
        bounds = [e.index for e in epochs] + [len(t)]
        for p, a, b in zip(profiles, bounds, bounds[1:]):
            ref[a:b] = _evaluate(p, t[a:b])
        before = float(_evaluate(profiles[0], np.array([t[0] - ts]))[0])
        return ref, before
    est = series.get(est_topic) if est_topic else None
    if est is not None and len(est):
        name = next((n for n in _REFERENCE_ESTIMATES if n in list(est["name"][0])), None)
        if name is not None:
            ek = np.rint(est.stamp_ns() / ts_ns).astype(np.int64)
            order = np.argsort(ek, kind="stable")
            ek, er = ek[order], est.named("position", name)[order].astype(float)
            pos = np.searchsorted(ek, k, side="right") - 1
            if np.any(pos < 0):
                problems.append(f"{path}: {est_topic} starts after the first measurement: the reference "
                                "before its first sample is taken from the first estimate")
            ref = er[np.maximum(pos, 0)]
            return ref, float(ref[0])  # the reference before the record is unknown: no step at its start
    if overridden:
        msgs = series[ref_topic]
        values = np.asarray(msgs["data"], dtype=float)
        order = np.argsort(log_ns, kind="stable")
        sorted_log = log_ns[order]
        ref = np.full(t.shape, math.nan)
        init = profiles[0]
        if init is not None:
            ref[:] = _evaluate(init, t)
        for lt, v in zip(msgs.log_time_ns, values):
            pos = int(np.searchsorted(sorted_log, lt, side="right"))
            if pos < order.size:
                ref[int(np.min(order[pos:])):] = v
        if np.any(np.isnan(ref)):
            raise ScoringError(f"{path}: the reference is unknown before the first {ref_topic} message "
                               "(no controller parameter snapshot, no estimates)")
        problems.append(f"{path}: reference from {ref_topic} receive times (estimates not recorded): "
                        "step times are accurate to the transport latency only")
        return ref, float(ref[0])
    raise ScoringError(f"{path}: no reference: no controller reference.* parameters, no estimates and no "
                       "speed_ref messages")

"""Offline observer replay: feed a bag's recorded measurement y[k] and applied command u[k] into a
core ESO (``ifoadrc_core.observers.make_observer``) and get its estimates per sample.

The ESO is run exactly as in a controller step: ``z[k] = eso.step(u[k], y[k])`` (estimate of the
sample with the applied input, then the state update). Samples are the messages of the ``y``
signal; each is paired with the ``u`` message of the SAME stamp (the controller stamps its
outputs with the stamp of the measurement they answer), so a speed loop that runs on every 2nd
measurement is replayed at its own rate. ``pairing="hold"`` instead uses the latest ``u`` at or
before each ``y`` stamp.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._errors import BagError


@dataclass(frozen=True)
class SignalRef:
    """One scalar signal in a bag.

    Attributes:
        topic: the topic.
        field: field path in the message (``data``, ``velocity``, ``status[0].values[2].value``).
        name: for a per-message list (JointState ``name``), the entry to take; or None.
        index: element of an array field (when ``name`` is None); None for a scalar field.
        scale: factor applied to the values (unit conversion).
        stamp: prefix of the ``builtin_interfaces/Time`` stamp field; ``""`` = log time.
    """

    topic: str
    field: str
    name: str | None = None
    index: int | None = None
    scale: float = 1.0
    stamp: str = "header.stamp"


def read_signal(series: dict, ref: SignalRef, bag_path: str = "") -> tuple[np.ndarray, np.ndarray]:
    """(stamp ns int64, values float64) of ``ref`` from ``Bag.read_series`` output."""
    s = series[ref.topic]
    try:
        if ref.name is not None:
            values = s.named(ref.field, ref.name)
        else:
            values = s[ref.field]
            if ref.index is not None:
                values = values[:, ref.index]
        values = np.asarray(values, dtype=np.float64)
        t = s.stamp_ns(ref.stamp) if ref.stamp else s.log_time_ns
    except (KeyError, IndexError, ValueError, TypeError) as exc:
        raise BagError(f"{bag_path}: {ref.topic}: {exc}".replace("'", "")) from None
    if values.ndim != 1:
        raise BagError(f"{bag_path}: {ref.topic} field {ref.field!r} is not a scalar signal; "
                       "give name or index")
    return t, values * ref.scale


@dataclass(frozen=True)
class ObserverTrace:
    """Estimates of a replayed observer: ``estimates[k] = [z_1..z_{n+1}, q_hat]`` at ``t_ns[k]``."""

    t_ns: np.ndarray
    y: np.ndarray
    u: np.ndarray
    estimates: np.ndarray

    def names(self) -> list[str]:
        n = self.estimates.shape[1] - 1
        return [f"z{i + 1}" for i in range(n)] + ["q_hat"]

    def to_csv(self, path) -> None:
        """Write ``t_s, y, u, z1..z{n+1}, q_hat`` (one row per sample, t from the first stamp)."""
        t_s = (self.t_ns - self.t_ns[0]) * 1e-9 if self.t_ns.size else self.t_ns
        table = np.column_stack([t_s, self.y, self.u, self.estimates])
        np.savetxt(path, table, delimiter=",", header=",".join(["t_s", "y", "u", *self.names()]),
                   comments="", fmt="%.17g")


def pair_samples(t_y: np.ndarray, y: np.ndarray, t_u: np.ndarray, u: np.ndarray,
                 pairing: str = "stamp") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, y, u) of the paired samples (see module docstring)."""
    if pairing not in ("stamp", "hold"):
        raise ValueError(f"pairing={pairing!r} is not allowed: choose 'stamp' or 'hold'")
    order = np.argsort(t_u, kind="stable")
    t_u, u = t_u[order], u[order]
    pos = np.searchsorted(t_u, t_y, side="right") - 1
    ok = pos >= 0
    if pairing == "stamp":
        ok &= t_u[np.clip(pos, 0, None)] == t_y
    return t_y[ok], y[ok], u[pos[ok]]


def observer_replay(bag, config, y: SignalRef, u: SignalRef, *,
                    pairing: str = "stamp") -> ObserverTrace:
    """Run the core ESO of ``config`` (an ``ESOConfig``) over the recorded y and u of ``bag``."""
    from ..observers import make_observer

    bag.require({y.topic, u.topic})
    series = bag.read_series(sorted({y.topic, u.topic}))
    t_y, ys = read_signal(series, y, str(bag.path))
    t_u, us = read_signal(series, u, str(bag.path))
    t, ys, us = pair_samples(t_y, ys, t_u, us, pairing)
    if t.size == 0:
        raise BagError(f"{bag.path}: no {y.topic} sample has a {u.topic} sample with the same "
                       "stamp (try pairing='hold')")
    eso = make_observer(config)
    out = np.empty((t.size, config.observer_order + 2))
    for k in range(t.size):
        out[k] = eso.step(float(us[k]), float(ys[k]))
    return ObserverTrace(t, ys, us, out)

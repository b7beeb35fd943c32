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

from ..observers import make_observer
from ._errors import BagError


@dataclass(frozen=True)
class SignalRef:
    """One scalar signal in a bag.

    Parameters
    ----------
    topic : str
        The topic.
    field : str
        Field path in the message (``data``, ``velocity``, ``status[0].values[2].value``).
    name : str or None
        For a per-message list (JointState ``name``), the entry to take.
    index : int or None
        Element of an array field (when ``name`` is None); None for a scalar field.
    scale : float
        Factor applied to the values (unit conversion).
    stamp : str
        Prefix of the ``builtin_interfaces/Time`` stamp field; ``""`` for the log time.
    """

    topic: str
    field: str
    name: str | None = None
    index: int | None = None
    scale: float = 1.0
    stamp: str = "header.stamp"


def read_signal(series: dict, ref: SignalRef, bag_path: str = "") -> tuple[np.ndarray, np.ndarray]:
    """Stamps and values of one signal.

    Parameters
    ----------
    series : dict[str, TopicSeries]
        Output of ``Bag.read_series`` holding ``ref.topic``.
    ref : SignalRef
        The signal.
    bag_path : str
        The bag, for error messages.

    Returns
    -------
    t_ns : numpy.ndarray
        Stamps (int64 ns).
    values : numpy.ndarray
        Values times ``ref.scale`` (float64).

    Raises
    ------
    BagError
        The field, entry or element does not exist or is not a scalar signal.
    """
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
    """Estimates of a replayed observer.

    Parameters
    ----------
    t_ns : numpy.ndarray
        Stamps of the samples (int64 ns).
    y, u : numpy.ndarray
        Measurement and applied command of each sample.
    estimates : numpy.ndarray
        ``(n, N + 2)``: ``[z_1 .. z_{N+1}, q_hat]`` of each sample (N: observer order).
    """

    t_ns: np.ndarray
    y: np.ndarray
    u: np.ndarray
    estimates: np.ndarray

    def names(self) -> list[str]:
        """Column names of ``estimates``: ``z1 .. z{N+1}, q_hat``."""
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
    """Pair each measurement with a command (see the module docstring).

    Parameters
    ----------
    t_y, y : numpy.ndarray
        Stamps (ns) and values of the measurement.
    t_u, u : numpy.ndarray
        Stamps (ns) and values of the command.
    pairing : str
        ``"stamp"``: the command of the same stamp; ``"hold"``: the latest at or before it.

    Returns
    -------
    t, y, u : numpy.ndarray
        The paired samples (measurements without a command left out).
    """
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
    """Run the core ESO of ``config`` over the recorded y and u of ``bag``.

    Parameters
    ----------
    bag : Bag
        An open bag.
    config : ESOConfig
        The observer (``ifoadrc_core.observers``).
    y, u : SignalRef
        The measurement and the applied command.
    pairing : str
        ``"stamp"`` or ``"hold"`` (:func:`pair_samples`).

    Returns
    -------
    ObserverTrace
        ``z[k] = eso.step(u[k], y[k])`` per paired sample.

    Raises
    ------
    BagError
        A topic has no messages or no sample pairs.
    """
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

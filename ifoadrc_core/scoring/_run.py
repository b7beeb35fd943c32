"""A run to score: typed time series of the loop output and its reference, and the parameter
state of the controller and plant over time (epochs), from a bag or an in-process trace.

Parameter names are those of the ROS nodes (``algorithm``, ``gain_scale``, ``io.kp``, ``io.kd``,
``fo.kp``, ``ifo.kp``, ``omega_o``, ...), so a bag and an in-process run of the same scenario get
the same labels.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ..validation import ALGORITHMS

__all__ = ["Epoch", "Label", "Run", "label_of", "relevant_changes", "run_from_trace", "GAIN_KEYS",
           "ALGORITHMS"]


#: Parameters that scale or set the auxiliary-law gains: the gain variation of a group.
GAIN_KEYS = ("gain_scale", "io.kp", "io.kd", "fo.kp", "ifo.kp")

#: Parameters that do not change the closed loop (run control, publishing, bookkeeping).
_PASSIVE = frozenset({
    "paused", "hold_at_s", "duration_s", "estimates_every", "min_subscribers", "start_delay_s",
    "min_clock_subscribers", "min_command_subscribers", "min_estimates_subscribers",
    "clock_every", "clock_rate_hz", "use_sim_time", "start_type_description_service", "stability_check",
    "start_on", "motor_file"})
#: Prefixes of passive parameters; ``reference.*`` acts through the reference signal itself.
_PASSIVE_PREFIXES = ("lockstep.", "reference.", "qos_overrides.", "realtime.")


def _active(name: str) -> bool:
    return name not in _PASSIVE and not name.startswith(_PASSIVE_PREFIXES)


def _freeze(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


@dataclass(frozen=True)
class Label:
    """What a segment ran: algorithm, gain scale K, the effective auxiliary-law gains, and every
    other closed-loop setting (``settings``: sorted (name, value) pairs; plant ones prefixed
    ``plant.``), which together with the step identify its gain group.

    Parameters
    ----------
    algorithm : str
        ``"io"``, ``"fo"``, ``"ifo"`` (``"unknown"`` when not recorded).
    gain_scale : float or None
        Gain scale K.
    kp : float or None
        Effective proportional gain ``K * <alg>.kp`` (K_fp or K_ip).
    kd_s : float or None
        ``io.kd`` (IO only), s.
    settings : tuple of (str, Any)
        Every other closed-loop parameter, sorted by name.
    """

    algorithm: str
    gain_scale: float | None
    kp: float | None
    kd_s: float | None
    settings: tuple[tuple[str, Any], ...] = ()


def label_of(controller: Mapping[str, Any], plant: Mapping[str, Any] | None = None) -> Label:
    """The :class:`Label` of a controller/plant parameter state.

    Parameters
    ----------
    controller : Mapping[str, Any]
        Controller parameters (ROS names).
    plant : Mapping[str, Any] or None
        Plant parameters.

    Returns
    -------
    Label
        Missing names give None.
    """
    alg = str(controller.get("algorithm", "unknown"))
    k = controller.get("gain_scale")
    k = None if k is None else float(k)
    base = controller.get(f"{alg}.kp")
    kp = None if base is None else float(base) * (1.0 if k is None else k)
    kd = controller.get("io.kd") if alg == "io" else None
    settings = [(n, _freeze(v)) for n, v in controller.items() if _active(n) and n not in GAIN_KEYS
                and n != "algorithm"]
    settings += [(f"plant.{n}", _freeze(v)) for n, v in (plant or {}).items() if _active(n)]
    return Label(alg, k, kp, None if kd is None else float(kd), tuple(sorted(settings, key=lambda x: x[0])))


def relevant_changes(before: Mapping[str, Any], after: Mapping[str, Any]) -> tuple[str, ...]:
    """Names of closed-loop parameters whose value differs between two states.

    Parameters
    ----------
    before, after : Mapping[str, Any]
        Parameter states.

    Returns
    -------
    tuple of str
        Sorted names; passive parameters (run control, publishing, ``reference.*``) left out.
    """
    names = set(before) | set(after)
    return tuple(sorted(n for n in names if _active(n) and before.get(n) != after.get(n)))


@dataclass(frozen=True)
class Epoch:
    """Parameter state in force from sample ``index`` on.

    Parameters
    ----------
    index : int
        First sample of the epoch.
    t_s : float
        Its time, s.
    controller, plant : Mapping[str, Any]
        Parameters of the controller and the plant.
    changed : tuple of str
        Names (``plant.`` prefixed for the plant) that changed at this epoch's start with an
        effect on the closed loop (empty for the first epoch and for passive changes).
    """

    index: int
    t_s: float
    controller: Mapping[str, Any]
    plant: Mapping[str, Any]
    changed: tuple[str, ...] = ()

    @property
    def label(self) -> Label:
        """The :class:`Label` of this state."""
        return label_of(self.controller, self.plant)


@dataclass(frozen=True)
class Run:
    """Time series of one run.

    Parameters
    ----------
    source : str
        Where it came from (bag path or trace name).
    t_s : numpy.ndarray
        Simulation time, strictly increasing, s.
    output : numpy.ndarray
        The scored loop output (PMSM: speed feedback n_f in r/min; LTI: y).
    reference : numpy.ndarray
        The reference in force at each sample (same unit).
    epochs : tuple of Epoch
        Parameter states, ``epochs[0].index == 0``, indices increasing.
    reference_before : float or None
        The reference before the first sample (a step at the first sample when it differs
        from ``reference[0]``); default ``reference[0]``.
    gaps : tuple of int
        Sample indices i where samples are missing just before i (unreadable chunks).
    output_name : str
        Name of the output entry (``speed_rpm``, ``y``).
    unit, unit_tag : str
        Unit of output/reference (``"r/min"``) and its tag in row names (``"rpm"``).
    aux : Mapping[str, numpy.ndarray]
        Other columns (same length), e.g. ``i_q_A`` for the plots.
    problems : tuple of str
        One-line notes from reading (tolerated damage, missing snapshot, ...).

    Raises
    ------
    ValueError
        Shapes differ, time not increasing, or epochs not starting at 0 in increasing order.
    """

    source: str
    t_s: np.ndarray
    output: np.ndarray
    reference: np.ndarray
    epochs: tuple[Epoch, ...]
    reference_before: float | None = None
    gaps: tuple[int, ...] = ()
    output_name: str = "speed_rpm"
    unit: str = "r/min"
    unit_tag: str = "rpm"
    aux: Mapping[str, np.ndarray] = field(default_factory=dict)
    problems: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=float)
        y = np.asarray(self.output, dtype=float)
        r = np.asarray(self.reference, dtype=float)
        if t.ndim != 1 or t.shape != y.shape or t.shape != r.shape:
            raise ValueError(f"{self.source}: t_s, output and reference have shapes {t.shape}, {y.shape}, "
                             f"{r.shape}: they must be equal 1-D arrays")
        if t.size and not np.all(np.diff(t) > 0):
            raise ValueError(f"{self.source}: t_s is not strictly increasing")
        if not self.epochs or self.epochs[0].index != 0 or \
                any(b.index <= a.index for a, b in zip(self.epochs, self.epochs[1:])):
            raise ValueError(f"{self.source}: epochs must start at index 0 with increasing indices")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "output", y)
        object.__setattr__(self, "reference", r)
        if self.reference_before is None:
            object.__setattr__(self, "reference_before", float(r[0]) if r.size else math.nan)
        object.__setattr__(self, "gaps", tuple(sorted(int(i) for i in self.gaps)))

    def __len__(self) -> int:
        return int(self.t_s.size)

    def epoch_at(self, index: int) -> Epoch:
        """The epoch in force at sample ``index``."""
        pos = int(np.searchsorted([e.index for e in self.epochs], index, side="right")) - 1
        return self.epochs[max(pos, 0)]


def run_from_trace(trace: Any, controller: Mapping[str, Any], *,
                   changes: Sequence[tuple[float, Mapping[str, Any]]] = (),
                   plant: Mapping[str, Any] | None = None, output: str = "speed_rpm",
                   reference_before: float | None = None, unit: str = "r/min", unit_tag: str = "rpm",
                   source: str = "", aux: Sequence[str] = ("i_q_ref_A",)) -> Run:
    """A :class:`Run` of an in-process ``ifoadrc_core.simulation.Trace``.

    Parameters
    ----------
    trace : Trace
        The simulated run (``t_s``, ``reference`` and ``output`` columns).
    controller : Mapping[str, Any]
        Controller parameters in force at the start (ROS names, e.g. ``{"algorithm": "ifo",
        "gain_scale": 1.0, "ifo.kp": 750.0, ...}``).
    changes : sequence of (float, Mapping[str, Any])
        ``(t_s, {name: value})`` controller parameter changes (names prefixed ``plant.`` go to
        the plant state), in force from the first sample with t >= t_s.
    plant : Mapping[str, Any] or None
        Plant parameters at the start.
    output : str
        Trace column scored.
    reference_before : float or None
        Reference before the first sample (default: 0 for a run that starts from rest at
        t = 0, as ``section6_scenario``'s step does; else ``reference[0]``).
    unit, unit_tag : str
        Unit of the output and its tag in row names.
    source : str
        Name of the run (default: the trace's ``name``).
    aux : sequence of str
        Trace columns kept in ``Run.aux``.

    Returns
    -------
    Run
    """
    t = np.asarray(trace.t_s, dtype=float)
    ref = np.asarray(trace["reference"], dtype=float)
    y = np.asarray(trace[output], dtype=float)
    if reference_before is None:
        reference_before = 0.0 if (t.size and t[0] == 0.0) else (float(ref[0]) if ref.size else 0.0)
    ctrl, pl = dict(controller), dict(plant or {})
    epochs = [Epoch(0, float(t[0]) if t.size else 0.0, dict(ctrl), dict(pl))]
    for t_c, ch in sorted(changes, key=lambda c: c[0]):
        i = int(np.searchsorted(t, float(t_c) - 1e-12, side="left"))
        if i >= t.size:
            continue
        new_c = dict(epochs[-1].controller)
        new_p = dict(epochs[-1].plant)
        for name, value in ch.items():
            if name.startswith("plant."):
                new_p[name[6:]] = value
            else:
                new_c[name] = value
        changed = relevant_changes(epochs[-1].controller, new_c) + tuple(
            f"plant.{n}" for n in relevant_changes(epochs[-1].plant, new_p))
        if i == epochs[-1].index:
            prev = epochs.pop()
            changed = tuple(sorted(set(prev.changed) | set(changed)))
        epochs.append(Epoch(i, float(t[i]), new_c, new_p, changed))
    cols = {name: np.asarray(trace[name], dtype=float) for name in aux if name in trace.data}
    return Run(source or str(trace.meta.get("name", "trace")), t, y, ref, tuple(epochs),
               reference_before=reference_before, output_name=output, unit=unit, unit_tag=unit_tag, aux=cols)

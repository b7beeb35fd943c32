"""Experiment protocols: which step responses to run, with which controllers and gains.

A protocol is a YAML file (``config/experiment_section6.yaml``, ``config/experiment_section5.yaml``)
that ``ifoadrc experiment`` runs on the ROS stack (or in-process). Every run starts from rest with
plant and controller reset, gets its algorithm and gains at t = 0 (on the stack: live, through the
parameter services, while the plant holds at t = 0), and runs for ``duration_s`` of simulated time
with the reference and load profiles of the file. The runs are every algorithm x every gain scale K
(K multiplies ``<alg>.kp``, as ``gain_scale`` of the controller node does)::

    name: section6-gain-variation
    plant: pmsm                  # pmsm (Section VI servo) | lti (Section V plant b/(s(s + a_o)))
    rate_hz: 16000.0             # plant rate (PMSM: current loop; the speed loop runs at half)
    duration_s: 0.61             # simulated time of each run, s
    algorithms: [io, fo, ifo]
    gain_scales: [0.6, 1.0, 1.4]
    gains:                       # base gains; K multiplies kp
      io: {kp: 2314.69, kd_s: 0.0185}
      fo: {kp: 750.0}
      ifo: {kp: 750.0}
    reference:                   # piecewise constant; r/min (pmsm) or units of y (lti)
      initial: 0.0
      steps: [{t_s: 0.01, value: 1000.0}]
    load:                        # piecewise constant; N*m (pmsm) or the plant disturbance (lti)
      initial: 0.0
      steps: []
    controller: {omega_o: 700.0, gamma: 0.75, preset: accurate}   # other controller parameters
    plant_params: {}             # other plant parameters
    compare:                     # optional: columns shown beside the stack's runs
      continuous: true           # the continuous-time design (exact fractional operators)
      in_process:                # the same runs in-process with other controller parameters
        - {label: paper, controller: {preset: paper}}

``compare.continuous`` needs a single reference step from rest and no load steps (the design
is a step response); ``compare.in_process`` labels are names (letters, digits, ``_``, ``-``),
unique, and their ``controller`` entries obey the rules of ``controller`` (they replace its
entries for that column).

``controller`` and ``plant_params`` hold ROS parameter names of the nodes (``ifoadrc_ros``
checks them against the nodes' declarations). Every problem raises :class:`ProtocolError` with
one line naming the file, the field, the value and the allowed range.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from ifoadrc_core.plants import MOTOR_60ST_M00630C
from ifoadrc_core.validation import ALGORITHMS, read_yaml_file

__all__ = ["Protocol", "ProtocolError", "ProfileSpec", "TimedValue", "RunSpec", "Variant", "CompareSpec", "load_protocol",
           "parse_protocol", "PLANTS", "ALGORITHMS", "DEFAULT_GAINS", "MAX_RUNS", "MAX_PROTOCOL_BYTES"]

PLANTS = ("pmsm", "lti")
#: Base gains when the file gives none: Section VI (pmsm) and Section V (lti) of the paper.
DEFAULT_GAINS: dict[str, dict[str, dict[str, float]]] = {
    "pmsm": {"io": {"kp": 2314.69, "kd_s": 0.0185}, "fo": {"kp": 750.0}, "ifo": {"kp": 750.0}},
    "lti": {"io": {"kp": 1559.83, "kd_s": 0.0199}, "fo": {"kp": 356.0}, "ifo": {"kp": 356.0}},
}
_DEFAULT_RATE = {"pmsm": 16000.0, "lti": 8000.0}
#: runs (algorithms x gain_scales) a protocol may have unless the caller allows more
#: (``ifoadrc experiment --max-runs N``); refused before the gain scales are checked one by one
MAX_RUNS = 100
#: size of a protocol file read at all (a protocol is a few kB; a huge file is refused before YAML parsing)
MAX_PROTOCOL_BYTES = 1 << 20
_REFERENCE_UNIT = {"pmsm": "r/min", "lti": "units of y"}
_FIELDS = ("name", "description", "plant", "rate_hz", "duration_s", "algorithms", "gain_scales", "gains",
           "reference", "load", "controller", "plant_params", "compare")
#: labels a ``compare.in_process`` column may not take (the experiment's own columns)
_COLUMN_LABELS = ("stack", "in_process", "continuous", "design")
_RESERVED = ("algorithm", "gain_scale", "io.kp", "io.kd", "fo.kp", "ifo.kp", "plant", "rate_hz")
_PLANT_RESERVED = ("plant", "load_torque_N_m", "lti.disturbance", "duration_s", "hold_at_s", "paused", "timing",
                   "rate_hz")


class ProtocolError(ValueError):
    """An invalid protocol; the message is one line: file, field, value, allowed range."""


@dataclass(frozen=True)
class TimedValue:
    """One step of a profile: ``value`` from ``t_s`` on.

    Parameters
    ----------
    t_s : float
        Simulation time of the step, s.
    value : float
        Value from ``t_s`` on (r/min or N*m for pmsm; units of y or of the disturbance for lti).
    """

    t_s: float
    value: float


@dataclass(frozen=True)
class ProfileSpec:
    """Piecewise-constant profile: ``initial`` before the first step, then each step's value.

    Parameters
    ----------
    initial : float
        Value before the first step.
    steps : tuple of TimedValue
        Steps in strictly increasing time.
    """

    initial: float = 0.0
    steps: tuple[TimedValue, ...] = ()

    @property
    def times_s(self) -> list[float]:
        """Step times, s."""
        return [s.t_s for s in self.steps]

    @property
    def values(self) -> list[float]:
        """Step values, in the order of ``times_s``."""
        return [s.value for s in self.steps]

    def __call__(self, t_s: float) -> float:
        """The value in force at time ``t_s`` (s): the last step with ``t_s >= step.t_s``."""
        value = self.initial
        for s in self.steps:
            if t_s >= s.t_s:
                value = s.value
        return value


@dataclass(frozen=True)
class Variant:
    """An in-process comparison column: the protocol's runs with other controller parameters.

    Parameters
    ----------
    label : str
        Column name (letters, digits, ``_``, ``-``).
    controller : Mapping[str, Any]
        Controller parameters (dotted names) replacing the protocol's ``controller`` entries.
    """

    label: str
    controller: Mapping[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class CompareSpec:
    """The ``compare`` section: columns beside the stack's runs.

    Parameters
    ----------
    continuous : bool
        Add the continuous-time design (exactly fractional loop, Laplace inversion).
    in_process : tuple of Variant
        In-process columns with other controller parameters.
    """

    continuous: bool = False
    in_process: tuple[Variant, ...] = ()

    def __bool__(self) -> bool:
        return self.continuous or bool(self.in_process)


@dataclass(frozen=True)
class RunSpec:
    """One run of a protocol: the live settings to apply at t = 0 and its name.

    Parameters
    ----------
    index : int
        Position of the run in :meth:`Protocol.runs` (0-based).
    algorithm : str
        ``"io"``, ``"fo"`` or ``"ifo"``.
    gain_scale : float
        Gain scale K (multiplies ``<algorithm>.kp`` in the controller node).
    gains : Mapping[str, float]
        Base gains of the algorithm: ``kp`` and, for IO, ``kd_s`` (s).
    """

    index: int
    algorithm: str
    gain_scale: float
    gains: Mapping[str, float]

    @property
    def name(self) -> str:
        """Run name ``NN_<algorithm>_K<K>``, NN counting from 01."""
        return f"{self.index + 1:02d}_{self.algorithm}_K{self.gain_scale:g}"

    def live_parameters(self) -> dict[str, Any]:
        """Controller parameters set through the parameter services at t = 0.

        Returns
        -------
        dict[str, Any]
            ``algorithm``, ``gain_scale``, ``<algorithm>.kp`` and, for IO, ``io.kd`` (s).
        """
        out: dict[str, Any] = {"algorithm": self.algorithm, "gain_scale": float(self.gain_scale),
                               f"{self.algorithm}.kp": float(self.gains["kp"])}
        if self.algorithm == "io":
            out["io.kd"] = float(self.gains["kd_s"])
        return out


@dataclass(frozen=True)
class Protocol:
    """A validated protocol (the fields of the file, see the module docstring).

    Parameters
    ----------
    name, description : str
        Name (default: the file's stem) and free text.
    plant : str
        ``"pmsm"`` (the Section VI servo) or ``"lti"`` (the Section V plant ``b/(s (s + a_o))``).
    rate_hz : float
        Plant rate, Hz.
    duration_s : float
        Simulated time of each run, s.
    algorithms : tuple of str
        Algorithms to run, each once.
    gain_scales : tuple of float
        Gain scales K, each once.
    gains : Mapping[str, Mapping[str, float]]
        Base gains per algorithm (``kp``; ``kd_s`` in s for IO), the paper's unless given.
    reference, load : ProfileSpec
        Reference (r/min or units of y) and load (N*m or the plant disturbance) profiles.
    controller, plant_params : Mapping[str, Any]
        Further ROS parameters of the controller and plant nodes (dotted names).
    compare : CompareSpec
        Comparison columns (continuous design, in-process variants).
    source : str
        The file the protocol came from.
    """

    name: str
    plant: str
    rate_hz: float
    duration_s: float
    algorithms: tuple[str, ...]
    gain_scales: tuple[float, ...]
    gains: Mapping[str, Mapping[str, float]]
    reference: ProfileSpec
    load: ProfileSpec = ProfileSpec()
    controller: Mapping[str, Any] = field(default_factory=dict)
    plant_params: Mapping[str, Any] = field(default_factory=dict)
    description: str = ""
    source: str = "<protocol>"
    compare: CompareSpec = CompareSpec()

    @property
    def reference_unit(self) -> str:
        """Unit of the reference values: ``"r/min"`` (pmsm) or ``"units of y"`` (lti)."""
        return _REFERENCE_UNIT[self.plant]

    @property
    def ticks(self) -> int:
        """Plant steps of one run: ``round(duration_s * rate_hz)``."""
        return int(round(self.duration_s * self.rate_hz))

    def runs(self) -> list[RunSpec]:
        """Every algorithm x every gain scale, in file order (algorithm-major).

        Returns
        -------
        list of RunSpec
        """
        pairs = [(a, k) for a in self.algorithms for k in self.gain_scales]
        return [RunSpec(i, a, k, dict(self.gains[a])) for i, (a, k) in enumerate(pairs)]

    def as_dict(self) -> dict[str, Any]:
        """The protocol as plain data (the file's fields and ``source``), for results.json."""
        prof = lambda p: {"initial": p.initial, "steps": [{"t_s": s.t_s, "value": s.value} for s in p.steps]}
        return {"name": self.name, "description": self.description, "plant": self.plant, "rate_hz": self.rate_hz,
                "duration_s": self.duration_s, "algorithms": list(self.algorithms),
                "gain_scales": list(self.gain_scales), "gains": {a: dict(g) for a, g in self.gains.items()},
                "reference": prof(self.reference), "load": prof(self.load), "controller": dict(self.controller),
                "plant_params": dict(self.plant_params), "source": self.source,
                "compare": {"continuous": self.compare.continuous,
                            "in_process": [{"label": v.label, "controller": dict(v.controller)}
                                           for v in self.compare.in_process]}}


# ------------------------------------------------------------------------------------------------
# parsing


class _Checker:
    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, path: str, value: Any, allowed: str) -> None:
        raise ProtocolError(f"{self.source}: {path or 'the document'}={value!r} is not allowed: {allowed}")

    def number(self, path: str, value: Any, lo: float, hi: float, *, lo_open: bool = False,
               hi_open: bool = False) -> float:
        rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            self.fail(path, value, f"expected a finite number in {rng}")
        if value < lo or value > hi or (lo_open and value == lo) or (hi_open and value == hi):
            raise ProtocolError(f"{self.source}: {path}={value!r} is out of range: allowed {rng}")
        return float(value)

    def mapping(self, path: str, value: Any, allowed: tuple[str, ...] | None = None) -> dict[str, Any]:
        if value is None:
            return {}
        if not isinstance(value, dict):
            self.fail(path, value, "expected a mapping (key: value)")
        for key in value:
            if not isinstance(key, str):
                self.fail(f"{path}.{key}", key, "keys must be strings")
            if allowed is not None and key not in allowed:
                raise ProtocolError(f"{self.source}: {path + '.' if path else ''}{key} is not a protocol field "
                                    f"(allowed: {', '.join(allowed)})")
        return value

    def listing(self, path: str, value: Any) -> list:
        if not isinstance(value, list) or not value:
            self.fail(path, value, "expected a non-empty list")
        return value


def _flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    """Nested mappings -> dotted ROS parameter names (``current_loop: {bandwidth_rad_s: x}``)."""
    if isinstance(value, dict):
        for k, v in value.items():
            _flatten(f"{prefix}.{k}" if prefix else str(k), v, out)
    else:
        out[prefix] = value


def _profile(c: _Checker, path: str, raw: Any, duration_s: float, *, first_at_zero: bool, limit: float) -> ProfileSpec:
    d = c.mapping(path, raw, ("initial", "steps"))
    initial = c.number(f"{path}.initial", d.get("initial", 0.0), -limit, limit)
    steps_raw = d.get("steps", [])
    if steps_raw is None:
        steps_raw = []
    if not isinstance(steps_raw, list):
        c.fail(f"{path}.steps", steps_raw, "expected a list of {t_s: ..., value: ...}")
    steps: list[TimedValue] = []
    for i, s in enumerate(steps_raw):
        p = f"{path}.steps[{i}]"
        s = c.mapping(p, s, ("t_s", "value"))
        if "t_s" not in s or "value" not in s:
            c.fail(p, s, "each step needs t_s and value")
        # strictly after the previous step (and after 0 unless the first step may be at t = 0),
        # strictly before the end of the run
        t = c.number(f"{p}.t_s", s["t_s"], steps[-1].t_s if steps else 0.0, duration_s,
                     lo_open=bool(steps) or not first_at_zero, hi_open=True)
        steps.append(TimedValue(t, c.number(f"{p}.value", s["value"], -limit, limit)))
    return ProfileSpec(initial, tuple(steps))


def parse_protocol(doc: Any, source: str = "<protocol>", max_runs: int = MAX_RUNS) -> Protocol:
    """Validate a loaded YAML document (see the module docstring).

    Parameters
    ----------
    doc : Any
        The document as loaded by ``yaml.safe_load``.
    source : str
        Name of its file, for the error messages.
    max_runs : int, optional
        Most runs (algorithms x gain_scales) accepted (default :data:`MAX_RUNS`).

    Returns
    -------
    Protocol

    Raises
    ------
    ProtocolError
        One line naming the file, the field, the value and the allowed range.
    """
    c = _Checker(source)
    d = c.mapping("", doc, _FIELDS)
    if not d:
        raise ProtocolError(f"{source}: the protocol is empty: it needs at least algorithms, gain_scales, "
                            "duration_s and reference")
    for req in ("algorithms", "gain_scales", "duration_s", "reference"):
        if req not in d:
            raise ProtocolError(f"{source}: {req} is missing: a protocol needs algorithms, gain_scales, "
                                "duration_s and reference")
    plant = d.get("plant", "pmsm")
    if plant not in PLANTS:
        c.fail("plant", plant, f"choose one of {', '.join(PLANTS)}")
    rate = c.number("rate_hz", d.get("rate_hz", _DEFAULT_RATE[plant]), 100.0, 100000.0)
    duration = c.number("duration_s", d["duration_s"], 0.0, 60.0, lo_open=True)
    if round(duration * rate) < 2:
        raise ProtocolError(f"{source}: duration_s={d['duration_s']!r} is out of range: a run needs at least "
                            f"2 plant steps (>= {2 / rate:g} s at rate_hz={rate:g})")
    algs = c.listing("algorithms", d["algorithms"])
    for i, a in enumerate(algs):
        if a not in ALGORITHMS:
            c.fail(f"algorithms[{i}]", a, f"choose from {', '.join(ALGORITHMS)}")
    if len(set(algs)) != len(algs):
        c.fail("algorithms", algs, "each algorithm at most once")
    raw_scales = c.listing("gain_scales", d["gain_scales"])
    if len(algs) * len(raw_scales) > max_runs:
        raise ProtocolError(f"{source}: {len(algs)} algorithms x {len(raw_scales)} gain_scales = "
                            f"{len(algs) * len(raw_scales)} runs is more than max_runs={max_runs}: split the "
                            "protocol, or allow it explicitly (ifoadrc experiment --max-runs N)")
    scales = [c.number(f"gain_scales[{i}]", k, 0.01, 100.0) for i, k in enumerate(raw_scales)]
    if len(set(scales)) != len(scales):
        c.fail("gain_scales", d["gain_scales"], "each gain scale at most once")
    graw = c.mapping("gains", d.get("gains"), ALGORITHMS)
    gains: dict[str, dict[str, float]] = {}
    for a in ALGORITHMS:
        base = dict(DEFAULT_GAINS[plant][a])
        allowed = ("kp", "kd_s") if a == "io" else ("kp",)
        given = c.mapping(f"gains.{a}", graw.get(a), allowed)
        if "kp" in given:
            base["kp"] = c.number(f"gains.{a}.kp", given["kp"], 0.0, 1e9)
        if "kd_s" in given:
            base["kd_s"] = c.number(f"gains.{a}.kd_s", given["kd_s"], 0.0, 10.0)
        gains[a] = base
    controller: dict[str, Any] = {}
    _flatten("", c.mapping("controller", d.get("controller")), controller)
    plant_params: dict[str, Any] = {}
    _flatten("", c.mapping("plant_params", d.get("plant_params")), plant_params)
    _check_controller(source, "controller", controller)
    for name in plant_params:
        if name in _PLANT_RESERVED:
            raise ProtocolError(f"{source}: plant_params.{name} is not allowed here: the experiment sets it "
                                "(load from load, plant, rate_hz and duration_s from the top level)")
    over = bool(controller.get("allow_over_rated_speed", False))
    limit = 1e9 if (plant != "pmsm" or over) else MOTOR_60ST_M00630C.rated_speed_rpm
    reference = _profile(c, "reference", d["reference"], duration, first_at_zero=True, limit=limit)
    if not reference.steps:
        raise ProtocolError(f"{source}: reference.steps=[] is not allowed: at least one step is needed to score "
                            "a step response")
    load = _profile(c, "load", d.get("load"), duration, first_at_zero=False, limit=1e4)
    name = d.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        c.fail("name", name, "expected a non-empty string")
    desc = d.get("description", "")
    if not isinstance(desc, str):
        c.fail("description", desc, "expected a string")
    compare = _compare(c, d.get("compare"), reference, load)
    return Protocol(name=name, plant=plant, rate_hz=rate, duration_s=duration, algorithms=tuple(algs),
                    gain_scales=tuple(scales), gains=gains, reference=reference, load=load,
                    controller=controller, plant_params=plant_params, description=desc.strip(), source=source,
                    compare=compare)


def _check_controller(source: str, where: str, controller: Mapping[str, Any]) -> None:
    for name in controller:
        if name in _RESERVED or name.startswith("reference."):
            raise ProtocolError(f"{source}: {where}.{name} is not allowed here: the algorithm and gains come "
                                "from algorithms, gain_scales and gains, the reference from reference, the plant "
                                "and rate from plant and rate_hz")


def _compare(c: _Checker, raw: Any, reference: ProfileSpec, load: ProfileSpec) -> CompareSpec:
    d = c.mapping("compare", raw, ("continuous", "in_process"))
    cont = d.get("continuous", False)
    if not isinstance(cont, bool):
        c.fail("compare.continuous", cont, "expected true or false")
    if cont and (len(reference.steps) != 1 or reference.initial != 0.0 or load.steps or load.initial != 0.0):
        raise ProtocolError(f"{c.source}: compare.continuous=true is not allowed with this reference/load: the "
                            "continuous design is a step response from rest (reference.initial 0, one reference "
                            "step, no load)")
    raw_v = d.get("in_process", [])
    if raw_v is None:
        raw_v = []
    if not isinstance(raw_v, list):
        c.fail("compare.in_process", raw_v, "expected a list of {label: ..., controller: {...}}")
    variants: list[Variant] = []
    for i, v in enumerate(raw_v):
        p = f"compare.in_process[{i}]"
        v = c.mapping(p, v, ("label", "controller"))
        label = v.get("label")
        if (not isinstance(label, str) or not label or label in _COLUMN_LABELS
                or not all(ch.isalnum() or ch in "_-" for ch in label)):
            c.fail(f"{p}.label", label, "expected a name of letters, digits, _ and - other than "
                                        + ", ".join(_COLUMN_LABELS))
        if any(x.label == label for x in variants):
            c.fail(f"{p}.label", label, "each label at most once")
        ctrl: dict[str, Any] = {}
        _flatten("", c.mapping(f"{p}.controller", v.get("controller")), ctrl)
        _check_controller(c.source, f"{p}.controller", ctrl)
        variants.append(Variant(label, ctrl))
    return CompareSpec(cont, tuple(variants))


def load_protocol(path: Path | str, max_runs: int = MAX_RUNS) -> Protocol:
    """Read and validate a protocol file (at most :data:`MAX_PROTOCOL_BYTES`).

    Parameters
    ----------
    path : Path or str
        The YAML file.
    max_runs : int, optional
        See :func:`parse_protocol`.

    Returns
    -------
    Protocol

    Raises
    ------
    ProtocolError
        Missing, unreadable, empty or invalid file: one line naming the file.
    """
    p = Path(path)
    doc = read_yaml_file(p, "protocol", ProtocolError, "at least algorithms, gain_scales, duration_s and reference",
                         MAX_PROTOCOL_BYTES)
    return parse_protocol(doc, str(p), max_runs)

"""Sweep files: parsing and validation (``ifoadrc sweep SPEC.yaml``).

A sweep file is a YAML mapping::

    name: section6_paper            # label (default: the file's stem)
    description: ...
    preset: section6                # section6 (PMSM servo, `eq_45`) | section5 (b/(s(s+a_o)), `eq_53_`)
    motor_file: motor.yaml          # section6 only: the nominal motor (plants.load_motor_yaml)
    algorithms: [io, fo, ifo]
    discretization: paper           # accurate | paper: the FO/IFO s^gamma when it is no axis
    seed: 2026                      # per-scenario seeds derive from it
    samples: 400                    # random mode (seeded samples); absent: a full grid
    chunk_size: 32                  # scenarios per task
    bins: 8                         # random mode: map bins per axis
    run: {duration_s: 0.3, step: 100.0, tail_fraction: 0.2, tail_error_max: 0.02, u_limit: .inf}
    requirement: {overshoot_pct_max: 25.0, settling_time_5pct_s_max: 0.1}
    axes:
      gain_scale: {values: [0.5, 1.0, 2.0], nominal: 1.0}   # grid axis
      b_ratio: {range: [0.5, 2.0], log: true}               # random axis (samples given)
      discretization: {values: [paper, accurate]}           # categorical (grid or random choice)
    maps: [[gain_scale, b_ratio]]   # default: every pair of axes

Every error is one line naming the file, the key, the value and the rule
(:class:`SweepSpecError`, a ``ValueError``).
"""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..plants import MOTOR_60ST_M00630C, PMSMParams, load_motor_yaml
from ..presets import SECTION5
from ..validation import ALGORITHMS, cap_message, read_yaml_file

__all__ = ["SweepSpecError", "Axis", "RunSettings", "Requirement", "SweepSpec", "parse_sweep", "load_sweep",
           "AXES", "PRESETS", "DISCRETIZATIONS", "MAX_SCENARIOS"]

#: Sweeps with more scenarios are refused unless the caller allows them (``--max-scenarios``).
MAX_SCENARIOS = 100_000
PRESETS = ("section6", "section5")
DISCRETIZATIONS = ("accurate", "paper")
_GAMMA_LO = 2.0 / 3.0  # m = n = 2: m-1 < n gamma < m and n < n gamma/(m - n gamma) give gamma in (2/3, 1)


@dataclass(frozen=True)
class _AxisRule:
    lo: float
    hi: float
    nominal: float | str
    presets: tuple[str, ...]
    what: str
    lo_open: bool = False
    hi_open: bool = False

    def describe(self) -> str:
        return f"{'(' if self.lo_open else '['}{self.lo:.6g}, {self.hi:.6g}{')' if self.hi_open else ']'}"

    def ok(self, v: float) -> bool:
        return (v > self.lo if self.lo_open else v >= self.lo) and (v < self.hi if self.hi_open else v <= self.hi)


#: The axes a sweep may vary: name -> (range, nominal value, presets, meaning).
AXES: dict[str, _AxisRule] = {
    "gain_scale": _AxisRule(0.01, 100.0, 1.0, PRESETS, "gain scale K on K_fp (FO, IFO) and K_ip (IO)"),
    "omega_o_rad_s": _AxisRule(10.0, 1.0e5, 700.0, PRESETS, "observer bandwidth omega_o (rad/s)"),
    "gamma": _AxisRule(_GAMMA_LO, 1.0, 0.75, PRESETS, "fractional order gamma of the FO/IFO-ESO (m = n = 2)",
                       lo_open=True, hi_open=True),
    "discretization": _AxisRule(0.0, 0.0, "", PRESETS, "discretization of s^gamma: accurate | paper"),
    "b_ratio": _AxisRule(0.01, 100.0, 1.0, PRESETS, "b/b0: the controller's b0 is the nominal b / b_ratio"),
    "inertia_scale": _AxisRule(0.05, 20.0, 1.0, ("section6",), "true inertia J / nominal J"),
    "resistance_scale": _AxisRule(0.05, 20.0, 1.0, ("section6",), "true stator resistance R / nominal R"),
    "inductance_scale": _AxisRule(0.05, 20.0, 1.0, ("section6",), "true L_d, L_q / nominal"),
    "load_torque_N_m": _AxisRule(-10.0, 10.0, 0.0, ("section6",), "constant load torque from t = 0 (N m)"),
    "current_noise_std_A": _AxisRule(0.0, 5.0, 0.0, ("section6",), "std of the measured-current noise (A)"),
    "pole_scale": _AxisRule(0.01, 100.0, 1.0, ("section5",), "true a_o / nominal a_o (26.08 1/s)"),
}
_TOP = ("name", "description", "preset", "motor_file", "algorithms", "discretization", "seed", "samples",
        "chunk_size", "bins", "run", "requirement", "axes", "maps")
_RUN = ("duration_s", "step", "tail_fraction", "tail_error_max", "u_limit")
_REQ = ("overshoot_pct_max", "settling_time_5pct_s_max")


class SweepSpecError(ValueError):
    """A sweep file that cannot be run: one line naming the file, the key, the value and the rule."""


@dataclass(frozen=True)
class Axis:
    """One swept parameter: grid ``values`` or a random ``range`` (log-uniform if ``log``) or
    random ``values`` (a choice); ``nominal`` is its value in the maps of the other axes."""

    name: str
    values: tuple[Any, ...] = ()
    range: tuple[float, float] | None = None
    log: bool = False
    nominal: Any = None

    @property
    def categorical(self) -> bool:
        """Whether the values are names (``discretization``)."""
        return self.name == "discretization"


@dataclass(frozen=True)
class RunSettings:
    """The closed-loop run of every scenario.

    duration_s : simulated time (s); step : step height (r/min for section6, units of y for
    section5), from rest at t = 0; tail_fraction : share of the run at its end checked for
    well-behaved; tail_error_max : largest |r - y| / |step| in that tail; u_limit : |u| limit of
    the section5 controller (section6: the motor's current limit).
    """

    duration_s: float
    step: float
    tail_fraction: float = 0.2
    tail_error_max: float = 0.02
    u_limit: float = math.inf


@dataclass(frozen=True)
class Requirement:
    """The spec a scenario meets (besides stable and well-behaved): overshoot and 5 % settling."""

    overshoot_pct_max: float = 25.0
    settling_time_5pct_s_max: float = math.inf


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep file (see the module docstring)."""

    name: str
    preset: str
    algorithms: tuple[str, ...]
    axes: tuple[Axis, ...]
    run: RunSettings
    requirement: Requirement = Requirement()
    discretization: str = "paper"
    seed: int = 0
    samples: int | None = None
    chunk_size: int = 32
    bins: int = 8
    maps: tuple[tuple[str, str], ...] = ()
    motor: PMSMParams = MOTOR_60ST_M00630C
    description: str = ""
    source: str = "<sweep>"
    motor_file: str = field(default="", compare=False)

    @property
    def random(self) -> bool:
        """Seeded random samples (``samples`` given) instead of a full grid."""
        return self.samples is not None

    @property
    def points(self) -> int:
        """Number of parameter points (each is run with every algorithm)."""
        if self.random:
            return int(self.samples)
        return math.prod(len(a.values) for a in self.axes)

    @property
    def scenarios(self) -> int:
        """Number of closed-loop runs."""
        return self.points * len(self.algorithms)

    def axis(self, name: str) -> Axis:
        """The axis called ``name``."""
        return next(a for a in self.axes if a.name == name)

    def nominal(self, name: str) -> Any:
        """Value of a parameter where it is not swept (or the axis' nominal)."""
        for a in self.axes:
            if a.name == name:
                return a.nominal
        return self.discretization if name == "discretization" else AXES[name].nominal

    def as_dict(self) -> dict[str, Any]:
        """A JSON-ready echo of the spec."""
        d = asdict(self)
        d["motor"] = asdict(self.motor)
        return json.loads(json.dumps(d, default=str))

    def fingerprint(self) -> str:
        """Hash of everything that changes the results (not name, description or source)."""
        d = self.as_dict()
        for k in ("name", "description", "source", "motor_file", "maps", "bins"):
            d.pop(k, None)
        return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()[:16]


class _Checker:
    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, key: str, value: Any, verdict: str, rule: str) -> SweepSpecError:
        return SweepSpecError(cap_message(f"{self.source}: {key}={value!r} is {verdict}: {rule}"))

    def number(self, key: str, value: Any, lo: float, hi: float, *, lo_open: bool = False,
               hi_open: bool = False, allow_inf: bool = False) -> float:
        rng = f"{'(' if lo_open else '['}{lo:.6g}, {hi:.6g}{')' if hi_open else ']'}"
        if isinstance(value, bool) or not isinstance(value, (int, float)) or math.isnan(value) \
                or (math.isinf(value) and not allow_inf):
            raise self.error(key, value, "not allowed", f"expected a finite number in {rng}")
        v = float(value)
        if v < lo or v > hi or (lo_open and v == lo) or (hi_open and v == hi):
            raise self.error(key, value, "out of range", f"allowed {rng}")
        return v

    def integer(self, key: str, value: Any, lo: int, hi: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, value, "not allowed", f"expected an integer in {lo}..{hi}")
        if not lo <= value <= hi:
            raise self.error(key, value, "out of range", f"allowed {lo}..{hi}")
        return int(value)

    def mapping(self, key: str, value: Any, allowed: tuple[str, ...], what: str = "field") -> dict[str, Any]:
        if value is None:
            return {}
        if not isinstance(value, dict):
            raise self.error(key or "the document", value, "not allowed", "expected a mapping (key: value)")
        for k in value:
            if not isinstance(k, str) or k not in allowed:
                where = f"{key}.{k}" if key else str(k)
                raise SweepSpecError(cap_message(f"{self.source}: {where} is not a sweep {what} (allowed: "
                                                 f"{', '.join(allowed)})"))
        return value

    def listing(self, key: str, value: Any) -> list:
        if not isinstance(value, list) or not value:
            raise self.error(key, value, "not allowed", "expected a non-empty list")
        return value


def _axis_value(c: _Checker, key: str, name: str, value: Any) -> Any:
    if name == "discretization":
        if value not in DISCRETIZATIONS:
            raise c.error(key, value, "not allowed", f"choose one of {', '.join(DISCRETIZATIONS)}")
        return value
    r = AXES[name]
    return c.number(key, value, r.lo, r.hi, lo_open=r.lo_open, hi_open=r.hi_open)


def _axis(c: _Checker, name: str, raw: Any, preset: str, random: bool) -> Axis:
    key = f"axes.{name}"
    if name not in AXES:
        raise SweepSpecError(cap_message(f"{c.source}: {key} is not a sweep axis (allowed: {', '.join(AXES)})"))
    rule = AXES[name]
    if preset not in rule.presets:
        raise c.error(key, raw, "not allowed", f"the {preset} preset has no {name} ({rule.what}); allowed with "
                                               f"{', '.join(rule.presets)}")
    d = c.mapping(key, raw, ("values", "range", "log", "nominal"))
    if ("values" in d) == ("range" in d):
        raise c.error(key, raw, "not allowed", "give exactly one of values: [...] (grid or choice) and "
                                               "range: [low, high] (random samples)")
    log = d.get("log", False)
    if not isinstance(log, bool):
        raise c.error(f"{key}.log", log, "not allowed", "expected true or false")
    values: tuple[Any, ...] = ()
    rng: tuple[float, float] | None = None
    if "values" in d:
        vals = c.listing(f"{key}.values", d["values"])
        values = tuple(_axis_value(c, f"{key}.values[{i}]", name, v) for i, v in enumerate(vals))
        if len(set(values)) != len(values):
            raise c.error(f"{key}.values", vals, "not allowed", "each value at most once")
        if log:
            raise c.error(f"{key}.log", log, "not allowed", "log applies to a range")
    else:
        if name == "discretization":
            raise c.error(f"{key}.range", d["range"], "not allowed", "discretization takes values: [...]")
        if not random:
            raise c.error(f"{key}.range", d["range"], "not allowed", "a range needs samples: N at the top level "
                                                                   "(random mode); a grid axis takes values")
        pair = d["range"]
        if not isinstance(pair, list) or len(pair) != 2:
            raise c.error(f"{key}.range", pair, "not allowed", "expected [low, high]")
        lo = _axis_value(c, f"{key}.range[0]", name, pair[0])
        hi = _axis_value(c, f"{key}.range[1]", name, pair[1])
        if not lo < hi:
            raise c.error(f"{key}.range", pair, "not allowed", "low must be < high")
        if log and lo <= 0:
            raise c.error(f"{key}.range", pair, "not allowed", "a log range needs low > 0")
        rng = (lo, hi)
    if "nominal" in d:
        nominal = _axis_value(c, f"{key}.nominal", name, d["nominal"])
    elif values and not random:
        default = rule.nominal
        nominal = default if default in values else values[len(values) // 2]
    else:
        nominal = rule.nominal
    if values and not random and nominal not in values:
        raise c.error(f"{key}.nominal", nominal, "not allowed", f"a grid axis' nominal must be one of its values "
                                                                f"{list(values)}")
    if rng is not None and not (rng[0] <= nominal <= rng[1]):
        nominal = rng[0] * math.sqrt(rng[1] / rng[0]) if log else 0.5 * (rng[0] + rng[1])
    return Axis(name, values, rng, log, nominal)


def parse_sweep(doc: Any, source: str = "<sweep>", base_dir: Path | None = None,
                max_scenarios: int = MAX_SCENARIOS) -> SweepSpec:
    """Validate a loaded YAML document (see the module docstring).

    Parameters
    ----------
    doc : Any
        The document as loaded by ``yaml.safe_load``.
    source : str
        Name of its file, for the error messages.
    base_dir : Path, optional
        Directory that ``motor_file`` is relative to (default: the current one).
    max_scenarios : int
        Largest number of runs accepted (:data:`MAX_SCENARIOS` by default).

    Returns
    -------
    SweepSpec

    Raises
    ------
    SweepSpecError
        One line naming the file, the key, the value and the rule.
    """
    c = _Checker(source)
    d = c.mapping("", doc, _TOP)
    for req in ("preset", "algorithms", "run", "axes"):
        if req not in d:
            raise SweepSpecError(f"{source}: {req} is missing: a sweep needs preset, algorithms, run and axes")
    preset = d["preset"]
    if preset not in PRESETS:
        raise c.error("preset", preset, "not allowed", f"choose one of {', '.join(PRESETS)}")
    algs = c.listing("algorithms", d["algorithms"])
    for i, a in enumerate(algs):
        if a not in ALGORITHMS:
            raise c.error(f"algorithms[{i}]", a, "not allowed", f"choose from {', '.join(ALGORITHMS)}")
    if len(set(algs)) != len(algs):
        raise c.error("algorithms", algs, "not allowed", "each algorithm at most once")
    disc = d.get("discretization", "paper")
    if disc not in DISCRETIZATIONS:
        raise c.error("discretization", disc, "not allowed", f"choose one of {', '.join(DISCRETIZATIONS)}")
    seed = c.integer("seed", d.get("seed", 0), 0, 2 ** 63 - 1)
    samples = None if d.get("samples") is None else c.integer("samples", d["samples"], 1, max_scenarios)
    chunk = c.integer("chunk_size", d.get("chunk_size", 32), 1, 4096)
    bins = c.integer("bins", d.get("bins", 8), 2, 64)
    r = c.mapping("run", d["run"], _RUN)
    for req in ("duration_s", "step"):
        if req not in r:
            raise SweepSpecError(f"{source}: run.{req} is missing: run needs duration_s and step")
    fs = SECTION5["fs_hz"] if preset == "section5" else 16000.0
    duration = c.number("run.duration_s", r["duration_s"], 0.0, 10.0, lo_open=True)
    if duration * fs < 20:
        raise c.error("run.duration_s", r["duration_s"], "out of range", f"a run needs >= 20 ticks "
                                                                        f"(>= {20 / fs:g} s)")
    motor = MOTOR_60ST_M00630C
    motor_file = ""
    if "motor_file" in d:
        if preset != "section6":
            raise c.error("motor_file", d["motor_file"], "not allowed", "only the section6 preset has a motor")
        if not isinstance(d["motor_file"], str) or not d["motor_file"]:
            raise c.error("motor_file", d["motor_file"], "not allowed", "expected a file name")
        motor_file = str((base_dir or Path(".")) / d["motor_file"])
        try:
            motor = load_motor_yaml(motor_file)
        except (OSError, ValueError, yaml.YAMLError) as exc:
            raise c.error("motor_file", d["motor_file"], "not allowed",
                          f"cannot load the motor: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}")
    limit = motor.rated_speed_rpm if preset == "section6" else 1e6
    step = c.number("run.step", r["step"], -limit, limit)
    if step == 0.0:
        raise c.error("run.step", r["step"], "out of range", "the step height must be nonzero")
    tail = c.number("run.tail_fraction", r.get("tail_fraction", 0.2), 0.0, 0.5, lo_open=True)
    tail_max = c.number("run.tail_error_max", r.get("tail_error_max", 0.02), 0.0, 1.0, lo_open=True)
    if "u_limit" in r and preset != "section5":
        raise c.error("run.u_limit", r["u_limit"], "not allowed", "section6 limits i_q* at the motor's current "
                                                                  "limit (section5 only)")
    u_limit = c.number("run.u_limit", r.get("u_limit", math.inf), 0.0, math.inf, lo_open=True, allow_inf=True)
    q = c.mapping("requirement", d.get("requirement"), _REQ)
    req = Requirement(c.number("requirement.overshoot_pct_max", q.get("overshoot_pct_max", 25.0), 0.0, 1e4),
                      c.number("requirement.settling_time_5pct_s_max", q.get("settling_time_5pct_s_max", math.inf),
                               0.0, math.inf, lo_open=True, allow_inf=True))
    raw_axes = c.mapping("axes", d["axes"], tuple(AXES), "axis")
    if not raw_axes:
        raise c.error("axes", d["axes"], "not allowed", "expected at least one axis")
    axes = tuple(_axis(c, name, raw, preset, samples is not None) for name, raw in raw_axes.items())
    names = [a.name for a in axes]
    maps_raw = d.get("maps")
    if maps_raw is None:
        maps = tuple((a, b) for i, a in enumerate(names) for b in names[i + 1:])
    else:
        maps = []
        for i, pair in enumerate(c.listing("maps", maps_raw)):
            if not isinstance(pair, list) or len(pair) != 2 or pair[0] == pair[1] \
                    or any(p not in names for p in pair):
                raise c.error(f"maps[{i}]", pair, "not allowed", f"expected [x_axis, y_axis], two different axes of "
                                                                 f"this file ({', '.join(names)})")
            maps.append((pair[0], pair[1]))
        maps = tuple(maps)
    name = d.get("name", Path(source).stem)
    if not isinstance(name, str) or not name:
        raise c.error("name", name, "not allowed", "expected a non-empty string")
    desc = d.get("description", "")
    if not isinstance(desc, str):
        raise c.error("description", desc, "not allowed", "expected a string")
    spec = SweepSpec(name=name, preset=preset, algorithms=tuple(algs), axes=axes,
                     run=RunSettings(duration, step, tail, tail_max, u_limit), requirement=req, discretization=disc,
                     seed=seed, samples=samples, chunk_size=chunk, bins=bins, maps=maps, motor=motor,
                     description=desc.strip(), source=source, motor_file=motor_file)
    if spec.scenarios > max_scenarios:
        raise c.error("axes", f"{spec.scenarios} scenarios", "out of range",
                      f"a sweep runs at most {max_scenarios} scenarios unless allowed (--max-scenarios N)")
    return spec


def load_sweep(path: Path | str, max_scenarios: int = MAX_SCENARIOS) -> SweepSpec:
    """Read and validate a sweep file.

    Parameters
    ----------
    path : Path or str
        The YAML file.
    max_scenarios : int
        Largest number of runs accepted.

    Returns
    -------
    SweepSpec

    Raises
    ------
    SweepSpecError
        Missing, unreadable, empty or invalid file: one line naming the file.
    """
    p = Path(path)
    doc = read_yaml_file(p, "sweep", SweepSpecError, "preset, algorithms, run and axes")
    return parse_sweep(doc, str(p), p.parent, max_scenarios)

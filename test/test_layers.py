"""The layers of the code base (no rclpy needed).

1. Every import of every module of ``ifoadrc_core`` and ``ifoadrc_ros`` (the imports inside
   functions included, found with ``ast``) points down the layer table ``TIERS``; ``ifoadrc_core``
   never imports ``ifoadrc_ros`` nor ROS packages; only ``ifoadrc_core.studies`` imports
   matplotlib and only ``ifoadrc_core.bags`` imports the bag libraries; no import cycle exists.
2. The numeric subpackages import in a fresh interpreter in which the bag libraries, matplotlib
   and ROS cannot be imported.
3. In the upper layers (``bags``, ``scoring``, ``studies``) an import placed inside a function
   is one of an optional heavy dependency.

A unit is a subpackage or top-level module of ``ifoadrc_core`` (``ifoadrc_core.plants``,
``ifoadrc_core.metrics``) or the whole of ``ifoadrc_ros``. A unit may import the units of a lower
tier and of its own tier (cycles excepted); units that do not exist are skipped.
"""
from __future__ import annotations

import ast
import json
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("ifoadrc_core", "ifoadrc_ros")

#: Layer table, bottom first: a unit may import units of its own tier or of a lower one.
TIERS: tuple[tuple[str, ...], ...] = (
    ("validation", "_jit"),                   # argument checks, ALGORITHMS; numba decorator and cache
    ("statespace", "metrics"),                # SS, frequency responses; step metrics
    ("fractional",),                          # s^r discretizations
    ("observers",),                           # IO/FO/IFO-ESO
    ("plants",),                              # LTI plant, PMSM, motor catalogue
    ("controllers",),                         # ADRC laws, current loop, servo objects
    ("analysis", "simulation", "presets"),    # loop analysis, closed-loop engine, paper presets
    ("bags",),                                # rosbag2 MCAP files
    ("scoring",),                             # bags -> segments -> metrics
    ("sweeps",),                              # robustness sweeps: spec, scenarios, local/Dask runs, Parquet
    ("studies",),                             # studies, figures, command entry points
    ("ifoadrc_ros",),                         # ROS 2 nodes and their rclpy-free helpers
)
#: Subpackages and modules of ifoadrc_core that need only numpy/scipy/PyYAML.
NUMERIC = ("validation", "statespace", "fractional", "observers", "plants", "controllers", "analysis",
           "simulation", "presets", "metrics")

ROS_PACKAGES = frozenset({"rclpy", "rcl_interfaces", "std_msgs", "sensor_msgs", "builtin_interfaces",
                          "rosgraph_msgs", "diagnostic_msgs", "ament_index_python", "rosidl_runtime_py",
                          "launch", "launch_ros", "rmw_implementation", "ifoadrc_ros"})
BAG_LIBRARIES = frozenset({"mcap", "mcap_ros2", "rosbags", "zstandard", "lz4"})
SWEEP_LIBRARIES = frozenset({"pyarrow", "dask", "distributed"})  # the sweep extra
PLOTTING = frozenset({"matplotlib"})
#: Third-party top-level names allowed only in these units.
EXCLUSIVE = {"matplotlib": ("studies",), **{name: ("bags",) for name in BAG_LIBRARIES}}
#: Imports allowed inside functions, per unit: optional heavy dependencies only (each commented at
#: its import); every other unit imports at module top.
LAZY_ALLOWED = {**{u: frozenset() for tier in TIERS for u in tier},
                "bags": BAG_LIBRARIES, "sweeps": SWEEP_LIBRARIES, "studies": PLOTTING | SWEEP_LIBRARIES,
                "plants": frozenset({"yaml"}), "validation": frozenset({"yaml"}),  # PyYAML only to read files
                "_jit": frozenset({"numba"}),  # numba on the first kernel call only (start-up of nodes without kernels)
                "ifoadrc_ros": ROS_PACKAGES}

def _modules() -> dict[str, Path]:
    """Dotted module name -> file, for every ``.py`` file of the two packages."""
    mods = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            mods[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return mods


MODULES = _modules()


class Import:
    """One import statement: the importing module, the imported names, where and how."""

    def __init__(self, module: str, names: list[str], line: int, in_function: bool) -> None:
        self.module, self.names, self.line, self.in_function = module, names, line, in_function

    def where(self) -> str:
        return f"{MODULES[self.module].relative_to(ROOT)}:{self.line}"


def _imports(module: str) -> list[Import]:
    """Every import of ``module`` with its absolute target names (``from a import b``: a, a.b)."""
    path = MODULES[module]
    tree = ast.parse(path.read_text(encoding="utf-8"))
    is_pkg = path.name == "__init__.py"
    out: list[Import] = []

    def visit(node: ast.AST, in_function: bool) -> None:
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Import):
                out.append(Import(module, [a.name for a in child.names], child.lineno, in_function))
            elif isinstance(child, ast.ImportFrom):
                if child.level:
                    parts = module.split(".")
                    parts = parts[: len(parts) - child.level + (1 if is_pkg else 0)]
                    base = ".".join(parts + ([child.module] if child.module else []))
                else:
                    base = child.module or ""
                out.append(Import(module, [base] + [f"{base}.{a.name}" for a in child.names], child.lineno,
                                  in_function))
            visit(child, in_function or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda)))

    visit(tree, False)
    return out


IMPORTS = {m: _imports(m) for m in MODULES}


def unit(module: str) -> str | None:
    """The unit of a project module (None for the ``ifoadrc_core`` package itself)."""
    parts = module.split(".")
    if parts[0] == "ifoadrc_ros":
        return "ifoadrc_ros"
    if len(parts) == 1:
        return None
    return parts[1]


TIER = {name: i for i, names in enumerate(TIERS) for name in names}


def _targets(imp: Import) -> list[str]:
    """The project modules an import loads (its own ancestor packages left out)."""
    return [t for t in imp.names if t in MODULES and t != imp.module and not imp.module.startswith(t + ".")]


def test_every_unit_is_in_the_layer_table():
    units = {unit(m) for m in MODULES} - {None}
    assert not units - set(TIER), f"units missing from TIERS (place them in the table): {sorted(units - set(TIER))}"


def test_imports_point_down_the_layers():
    bad = []
    for m, imps in IMPORTS.items():
        u = unit(m)
        for imp in imps:
            for t in _targets(imp):
                v = unit(t)
                if u is None or v is None or u == v or TIER[v] <= TIER[u]:
                    continue
                bad.append(f"{imp.where()}: {u} (tier {TIER[u]}) imports {t} ({v}, tier {TIER[v]})")
    assert not bad, "imports pointing up the layers:\n" + "\n".join(sorted(set(bad)))


def test_core_never_imports_ros_and_plotting_and_bag_libraries_stay_in_their_layer():
    bad = []
    for m, imps in IMPORTS.items():
        u = unit(m)
        for imp in imps:
            for name in imp.names:
                top = name.split(".")[0]
                if m.startswith("ifoadrc_core") and top in ROS_PACKAGES:
                    bad.append(f"{imp.where()}: {m} imports {name} (ifoadrc_core never imports ROS)")
                if top in EXCLUSIVE and u not in EXCLUSIVE[top]:
                    bad.append(f"{imp.where()}: {m} imports {name} (only {', '.join(EXCLUSIVE[top])} may)")
    assert not bad, "\n".join(sorted(set(bad)))


def test_no_import_cycle():
    graph: dict[str, dict[str, int]] = {m: {} for m in MODULES}
    for m, imps in IMPORTS.items():
        for imp in imps:
            for t in _targets(imp):
                graph[m].setdefault(t, imp.line)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10000))
    try:
        for v in graph:
            if v not in index:
                visit(v)
    finally:
        sys.setrecursionlimit(limit)
    found = list(cycles)
    text = []
    for comp in found:
        text.append("cycle: " + ", ".join(comp))
        text += [f"  {MODULES[a].relative_to(ROOT)}:{graph[a][b]} imports {b}" for a in comp for b in comp
                 if b in graph[a]]
    assert not found, "\n".join(text)


@pytest.mark.parametrize("layer", sorted(LAZY_ALLOWED))
def test_imports_inside_functions_only_for_optional_dependencies(layer):
    bad = []
    for m, imps in IMPORTS.items():
        if unit(m) != layer:
            continue
        for imp in imps:
            if imp.in_function and not all(n.split(".")[0] in LAZY_ALLOWED[layer] for n in imp.names):
                bad.append(f"{imp.where()}: {', '.join(imp.names[:1])}")
    assert not bad, f"imports inside functions of {layer} (move them to the module top):\n" + "\n".join(bad)


_BLOCKER = """
import importlib.abc, json, sys
BLOCKED = set(sys.argv[1].split(","))
class Blocker(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ModuleNotFoundError(f"No module named {name!r} (blocked by the test)", name=name)
        return None
sys.meta_path.insert(0, Blocker())
failed = {}
for mod in sys.argv[2].split(","):
    try:
        importlib.import_module(mod)
    except Exception as exc:
        failed[mod] = f"{type(exc).__name__}: {exc}"
print(json.dumps({"failed": failed, "loaded": sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)}))
"""


def _import_without(modules: list[str], blocked: frozenset[str]) -> dict:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    out = subprocess.run([sys.executable, "-c", _BLOCKER, ",".join(sorted(blocked)), ",".join(modules)],
                         capture_output=True, text=True, timeout=120, cwd=ROOT, env=env)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout.strip().splitlines()[-1])


def _existing(names) -> list[str]:
    here = {m.name for m in pkgutil.iter_modules([str(ROOT / "ifoadrc_core")])}
    return [f"ifoadrc_core.{n}" for n in names if n in here]


def test_numeric_subpackages_import_without_bag_libraries_matplotlib_and_ros():
    modules = _existing(NUMERIC)
    assert {"ifoadrc_core.fractional", "ifoadrc_core.observers", "ifoadrc_core.controllers"} <= set(modules)
    res = _import_without(modules, BAG_LIBRARIES | PLOTTING | ROS_PACKAGES)
    assert res == {"failed": {}, "loaded": []}, res


def test_bags_scoring_and_the_command_registry_import_without_matplotlib_and_ros():
    res = _import_without(["ifoadrc_core.bags", "ifoadrc_core.scoring"], PLOTTING | ROS_PACKAGES)
    assert res == {"failed": {}, "loaded": []}, res
    res = _import_without(["ifoadrc_core.studies.registry"], BAG_LIBRARIES | PLOTTING | ROS_PACKAGES)
    assert res == {"failed": {}, "loaded": []}, res

"""What ``ros2 run ifoadrc_ros EXE`` relies on, checked without ros2cli (not installable here):
the ament index marker, package.xml and executable lib/ifoadrc_ros/EXE in the install prefix;
and the colcon metadata (console scripts in lib/ifoadrc_ros) when ROS_DISTRO is set."""
from __future__ import annotations

import ast
import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PREFIX = Path(sys.prefix)
REINSTALL = "stale or missing install: run `bash tools/run.sh test` (reinstalls when a data file changed)"


def _node_executables(env_extra: dict[str, str], tmp_path: Path) -> tuple[dict, dict[str, list[str]]]:
    """Console scripts and requirements per extra ("" = install_requires) of an egg_info build."""
    env = {k: v for k, v in os.environ.items() if k != "ROS_DISTRO"} | env_extra
    tmp_path.mkdir(parents=True)
    subprocess.run([sys.executable, "setup.py", "-q", "egg_info", "--egg-base", str(tmp_path)], cwd=ROOT, env=env,
                   check=True, capture_output=True)
    info = next(tmp_path.glob("*.egg-info"))
    scripts, section = {}, None
    for line in (info / "entry_points.txt").read_text().splitlines():
        if line.startswith("["):
            section = line.strip("[]")
        elif "=" in line and section == "console_scripts":
            name, target = (x.strip() for x in line.split("=", 1))
            scripts[name] = target
    requires: dict[str, list[str]] = {"": []}
    section = ""
    for line in (info / "requires.txt").read_text().splitlines():
        if line.startswith("["):
            section = line.strip("[]")
            requires[section] = []
        elif line.strip():
            requires[section].append(line.strip())
    return scripts, requires


def _setup_table() -> dict[str, str]:
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "NODE_EXECUTABLES":
            return ast.literal_eval(node.value)
    raise AssertionError("setup.py has no NODE_EXECUTABLES")


def test_ament_index_finds_the_pip_prefix(monkeypatch):
    ament = pytest.importorskip("ament_index_python.packages")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(PREFIX))
    assert Path(ament.get_package_prefix("ifoadrc_ros")) == PREFIX, REINSTALL
    share = Path(ament.get_package_share_directory("ifoadrc_ros"))
    assert (share / "package.xml").read_text() == (ROOT / "package.xml").read_text(), REINSTALL
    for f in [*(ROOT / "config").glob("*.yaml"), *(ROOT / "config").glob("*.xml")]:
        assert (share / "config" / f.name).is_file(), REINSTALL
    assert (share / "launch" / "servo.launch.py").is_file(), REINSTALL


def test_launchers_match_node_executables():
    table = _setup_table()
    assert set(table) == {"plant", "controller", "recorder", "replay"}
    for exe, module in table.items():
        src = ROOT / "tools" / "ros2run" / exe
        assert os.access(src, os.X_OK), src
        assert f"-m {module} " in src.read_text(), f"{src} does not run {module}"
        installed = PREFIX / "lib" / "ifoadrc_ros" / exe
        assert installed.is_file() and os.access(installed, os.X_OK), REINSTALL
        assert installed.read_text() == src.read_text(), REINSTALL
        assert importlib.util.find_spec(module) is not None, f"{module} does not exist"


@pytest.mark.parametrize("exe", ["plant", "controller", "recorder", "replay"])
def test_ros2_run_resolution_runs_the_node(exe, monkeypatch):
    """ros2run: prefix from the ament index, then the executable file in lib/<package>."""
    ament = pytest.importorskip("ament_index_python.packages")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(PREFIX))
    path = Path(ament.get_package_prefix("ifoadrc_ros")) / "lib" / "ifoadrc_ros" / exe
    r = subprocess.run([str(path), "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert f"ros2 run ifoadrc_ros {exe}" in r.stdout and "parameters:" in r.stdout


def test_colcon_mode_metadata(tmp_path):
    """With a sourced ROS (ROS_DISTRO set) the node executables are console scripts (setup.cfg
    sends them to lib/ifoadrc_ros). The PyPI ROS wheels are only in the ``ros`` extra, the same
    with and without ROS_DISTRO, and no requirement is pinned (pins live in constraints.txt)."""
    scripts, requires = _node_executables({"ROS_DISTRO": "kilted"}, tmp_path / "ros")
    for exe, module in _setup_table().items():
        assert scripts[exe] == f"{module}:main"
    assert scripts["ifoadrc"] == "ifoadrc_ros.cli:main"
    cfg = (ROOT / "setup.cfg").read_text()
    assert "install_scripts=$base/lib/ifoadrc_ros" in cfg and "script_dir=$base/lib/ifoadrc_ros" in cfg
    pip_scripts, pip_requires = _node_executables({}, tmp_path / "pip")
    assert set(pip_scripts) == {"ifoadrc"}
    assert requires == pip_requires
    assert not any(r.startswith("ros-") for r in requires[""]) and "numpy" in " ".join(requires[""])
    assert any(r.startswith("ros-rclpy") for r in requires["ros"])
    assert not any("==" in r for rs in requires.values() for r in rs)
    pinned = {line.split("==")[0].lower() for line in (ROOT / "constraints.txt").read_text().splitlines()
              if "==" in line and not line.startswith("#")}
    for r in (r for rs in requires.values() for r in rs):
        name = r.split(">=")[0].split("<")[0].strip().lower()
        assert name in pinned or name.replace("-", "_") in pinned, f"{name} has no pin in constraints.txt"


def test_launch_file_names_real_executables_and_config():
    src = (ROOT / "launch" / "servo.launch.py").read_text()
    tree = ast.parse(src)
    exes = {kw.value.value for node in ast.walk(tree) if isinstance(node, ast.Call)
            for kw in node.keywords if kw.arg == "executable"}
    assert exes == {"plant", "controller", "recorder"} and exes <= set(_setup_table())
    assert (ROOT / "config" / "servo_section6.yaml").is_file() and "servo_section6.yaml" in src

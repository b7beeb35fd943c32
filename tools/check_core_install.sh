#!/usr/bin/env bash
# The numeric core without ROS: `pip install .` (no `ros` extra) into a fresh venv, then check that
# rclpy is absent, that the offline commands run, and that the core tests (test/core) pass there.
#   bash tools/check_core_install.sh [VENV_DIR]      (default: a temporary directory, removed after)
set -euo pipefail
cd "$(dirname "$0")/.."
venv="${1:-}"
if [ -z "$venv" ]; then
  venv="$(mktemp -d)/core-venv"
  trap 'rm -rf "$(dirname "$venv")"' EXIT
fi
python3 -m venv "$venv"
"$venv/bin/python" -m pip install -q --disable-pip-version-check --upgrade "pip==26.3" "setuptools==84.2.1"
# A regular (non-editable) install of the package with only the test extra.
"$venv/bin/python" -m pip install -q --disable-pip-version-check -c constraints.txt ".[test]"
rm -rf build ./*.egg-info  # what the non-editable build leaves in the tree
if "$venv/bin/python" -c "import rclpy" 2>/dev/null; then
  echo "check_core_install: rclpy is importable without the ros extra" >&2; exit 1
fi
out="$(mktemp -d)"
(cd "$out" && "$venv/bin/ifoadrc" --help >/dev/null \
  && "$venv/bin/ifoadrc" accuracy --out "$out/accuracy" >/dev/null \
  && "$venv/bin/ifoadrc" score --help >/dev/null \
  && "$venv/bin/ifoadrc" bag --help >/dev/null \
  && "$venv/bin/ifoadrc" observe --help >/dev/null \
  && "$venv/bin/ifoadrc" study --help >/dev/null \
  && "$venv/bin/ifoadrc" sweep --help >/dev/null)
rm -rf "$out"
echo "[core install] ifoadrc --help, accuracy, score/bag/observe/study/sweep --help: ok (no rclpy)" >&2
# The core tests and the layer checks against the installed package: the venv's pytest (not
# `python -m pytest`) keeps the source tree off sys.path; the first test asserts where it imports from.
MPLBACKEND=Agg IFOADRC_EXPECT_INSTALLED=1 "$venv/bin/pytest" -q -p no:cacheprovider test/core test/test_layers.py

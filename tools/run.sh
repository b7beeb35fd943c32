#!/usr/bin/env bash
# Quick start: set up whatever is missing (.venv with the project and every pinned dependency,
# ROS 2 wheels included), then run a job.
#   bash tools/run.sh main    # the main job (see README)
#   bash tools/run.sh test    # the whole test suite
#   bash tools/run.sh bench   # every benchmark in bench/
# Idempotent: a second run reinstalls nothing unless setup.py, constraints.txt or a data file changed.
set -euo pipefail
cd "$(dirname "$0")/.."
job="${1:-main}"; shift || true

venv=.venv
if [ ! -x "$venv/bin/python" ]; then
  if ! python3 -m venv "$venv" 2>/dev/null; then
    # Debian ships venv/ensurepip separately.
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
      apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-venv >/dev/null
      rm -rf "$venv"; python3 -m venv "$venv"
    else
      echo "error: python3 -m venv failed; install python3-venv (Debian) and re-run" >&2; exit 1
    fi
  fi
fi
stamp="$venv/.ifoadrc-installed"
# The editable install copies its data files (ament index marker, package.xml, config/, launch/,
# the lib/ifoadrc_ros launchers from tools/ros2run/) into the prefix: reinstall when one changes.
want="$( { ls tools/ros2run config launch resource 2>/dev/null || true; cat setup.py setup.cfg constraints.txt package.xml \
  tools/ros2run/* resource/* config/*.yaml config/*.xml launch/*.py 2>/dev/null || true; } | sha256sum | cut -d' ' -f1)"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  echo "[setup] installing ifoadrc and pinned dependencies into $venv ..." >&2
  "$venv/bin/python" -m pip install -q --disable-pip-version-check --upgrade "pip==26.3" "setuptools==84.2.1" >&2
  "$venv/bin/python" -m pip install -q --disable-pip-version-check -c constraints.txt -e ".[ros,test]" >&2
  echo "$want" > "$stamp"
fi
export PATH="$PWD/$venv/bin:$PATH"
export AMENT_PREFIX_PATH="$PWD/$venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export MPLBACKEND=Agg

case "$job" in
  main)  exec "$venv/bin/ifoadrc" experiment config/experiment_section6.yaml --out out/experiment_section6 --force "$@" ;;
  test)
    # test/ros/test_multihost.py creates network namespaces with `ip` (iproute2): as root (CI) it is
    # installed when missing; without it (or without root) that test skips and says why.
    if ! command -v ip >/dev/null && [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
      echo "[setup] installing iproute2 (ip netns, for test/ros/test_multihost.py) ..." >&2
      { apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq iproute2 >/dev/null; } \
        || echo "[setup] warning: iproute2 could not be installed; test/ros/test_multihost.py will skip" >&2
    fi
    exec "$venv/bin/python" -m pytest "$@" ;;
  bench)
    if [ ! -f "$venv/.ifoadrc-bench-installed" ] || [ "$(cat "$venv/.ifoadrc-bench-installed")" != "$want" ]; then
      echo "[setup] installing the benchmark-only extra (gym-electric-motor) ..." >&2
      "$venv/bin/python" -m pip install -q --disable-pip-version-check -c constraints.txt -e ".[ros,test,bench]" >&2
      echo "$want" > "$venv/.ifoadrc-bench-installed"
    fi
    for b in bench/bench_*.py; do echo "== $b"; "$venv/bin/python" "$b" "$@"; done ;;
  *)     echo "usage: bash tools/run.sh main|test|bench [args]" >&2; exit 2 ;;
esac

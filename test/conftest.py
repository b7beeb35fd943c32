"""Test-suite configuration shared by every directory.

* ``test/core``: the numeric core and the offline commands; runs without rclpy (marker ``core``).
* ``test/ros``: the ROS package: nodes over real DDS, parameters, lockstep timing, protocols,
  recorder and replay (marker ``ros``); its isolation fixtures are in ``test/ros/conftest.py``.
* ``test/``: repository-wide checks (layers and import cycles, the docs) and the helpers
  (``tolerances``, ``scoring_helpers``, ``bags_helpers``, ``ros_helpers``), importable from every
  directory (``pythonpath = test`` in setup.cfg).

The report header names the BLAS libraries, kernels and thread counts in use (threadpoolctl), so
a CI log shows which kernel produced a failing last-bit comparison (see tolerances.py and
tools/blas_matrix.sh).
"""
from __future__ import annotations

import os
from pathlib import Path

import pytest

_HERE = Path(__file__).resolve().parent


def pytest_collection_modifyitems(config, items):
    """Mark each test by its directory: ``core`` (test/core) or ``ros`` (test/ros)."""
    for item in items:
        parts = Path(str(item.fspath)).resolve().relative_to(_HERE).parts
        if parts[0] in ("core", "ros"):
            item.add_marker(getattr(pytest.mark, parts[0]))


def pytest_report_header(config):
    try:
        import numpy  # noqa: F401  (loads the BLAS libraries threadpoolctl inspects)
        import scipy.linalg  # noqa: F401
        from threadpoolctl import threadpool_info
    except ImportError as exc:  # threadpoolctl is in the test extra; a bare environment still runs
        return [f"blas: unknown ({exc})"]
    keys = ("OPENBLAS_CORETYPE", "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "PYTHONHASHSEED")
    env = " ".join(f"{k}={os.environ[k]}" for k in keys if k in os.environ) or "(none set)"
    lines = [f"blas env: {env}"]
    for d in threadpool_info():
        lines.append(f"blas: {d.get('internal_api')} {d.get('version')} kernel={d.get('architecture')} "
                     f"threads={d.get('num_threads')} ({os.path.basename(d.get('filepath', ''))})")
    return lines

"""Where the package under test comes from: the source tree (``bash tools/run.sh test``, an
editable install) or, under ``tools/check_core_install.sh``, a regular install without the
``ros`` extra, where rclpy must not be importable."""
from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import ifoadrc_core
import ifoadrc_ros

ROOT = Path(__file__).resolve().parents[2]


def test_the_package_under_test_is_the_expected_one():
    core, ros = Path(ifoadrc_core.__file__).resolve(), Path(ifoadrc_ros.__file__).resolve()
    if os.environ.get("IFOADRC_EXPECT_INSTALLED"):
        assert "site-packages" in core.parts and "site-packages" in ros.parts, (core, ros)
        assert importlib.util.find_spec("rclpy") is None, "rclpy is importable without the ros extra"
    else:
        assert core.is_relative_to(ROOT) and ros.is_relative_to(ROOT), (core, ros)

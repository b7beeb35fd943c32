"""SIGINT/SIGTERM at seeded random moments of start-up, run and shutdown of each node
(``tools/signal_fuzz.py``, which does the same 50 times per node): every run ends in bounded time
without a traceback, and a recorder that opened its bag leaves it complete."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tools"))

import signal_fuzz  # noqa: E402


@pytest.mark.parametrize("node", signal_fuzz.NODES)
def test_random_signals_end_every_node_cleanly(node, ros_env):
    results = signal_fuzz.fuzz((node,), runs=2, seed=20261220, env=ros_env)
    assert [r["problem"] for r in results if not r["ok"]] == [], results
    assert all(r["exit_s"] < signal_fuzz.BOUND_S for r in results)


def test_handlers_only_store_the_signal():
    """The handler is async-signal-safe: it stores the number, it takes no lock (a handler that
    set a threading.Event could deadlock on the lock its own thread holds)."""
    import os
    import signal

    from ifoadrc_ros._signals import StopFlag

    flag = StopFlag().install()
    try:
        assert not flag.is_set()
        os.kill(os.getpid(), signal.SIGTERM)
        assert flag.is_set() and flag.signum == signal.SIGTERM
    finally:
        flag.restore()
    assert not flag.is_set() and signal.getsignal(signal.SIGTERM) is not flag._handler

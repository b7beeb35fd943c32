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


def test_interrupts_before_the_flag_are_told_apart():
    """Only a KeyboardInterrupt with no frame of a node's own code counts as "before the flag"
    (Python's default handler in the interpreter's start-up); one inside a node is a failure."""
    site = ('Traceback (most recent call last):\n  File "<frozen site>", line 616, in <module>\n'
            '  File "/v/lib/python3.11/site-packages/__editable___ifoadrc_ros_0_1_0_finder.py", line 7, in <module>\n'
            'KeyboardInterrupt\n')
    init = ('Traceback (most recent call last):\n  File "<frozen runpy>", line 112, in _get_module_details\n'
            '  File "/w/ifoadrc_ros/__init__.py", line 36, in <module>\n'
            '  File "/w/ifoadrc_ros/_signals.py", line 24, in <module>\nKeyboardInterrupt\n')
    node = ('Traceback (most recent call last):\n  File "<frozen runpy>", line 198, in _run_module_as_main\n'
            '  File "/w/ifoadrc_ros/plant.py", line 40, in <module>\nKeyboardInterrupt\n')
    other = site.replace("KeyboardInterrupt", "ValueError: x")
    assert signal_fuzz.before_flag(site) and signal_fuzz.before_flag(init)
    assert not signal_fuzz.before_flag(node) and not signal_fuzz.before_flag(other)


@pytest.mark.parametrize("module", ["ifoadrc_ros.plant", "ifoadrc_ros.recorder", "ifoadrc_ros.composed"])
def test_the_package_installs_the_flag_before_a_node_program_runs(module, ros_env):
    """``python -m ifoadrc_ros.<node>``: the flag is in force once the package is imported (before
    the module is compiled and before rclpy is imported); other programs keep Python's handler."""
    import subprocess

    code = ("import sys, signal; sys.orig_argv = [sys.executable, '-m', sys.argv[1]]; import ifoadrc_ros, "
            "ifoadrc_ros._signals as s; print(signal.getsignal(signal.SIGINT) == s.STOP._handler)")
    for mod, want in ((module, "True"), ("ifoadrc_ros.cli", "False")):
        r = subprocess.run([sys.executable, "-c", code, mod], capture_output=True, text=True, timeout=20, env=ros_env)
        assert r.stdout.strip() == want, (mod, r.stdout, r.stderr)

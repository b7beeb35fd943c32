"""ROS isolation fixtures (only these live here; nothing in this file imports rclpy).

* ``ros_domain``: a ROS_DOMAIN_ID no other running test process holds (lock files under
  ``/tmp/ifoadrc_ros_domains``, reclaimed when their owner died), released after the test and
  not handed out again for a minute (a stray process of another test must not join a new graph).
* ``ros_env``: the environment of an isolated graph (that domain, discovery on localhost only),
  also applied to ``os.environ`` of the test process for in-process rclpy; ``ros_env_module``:
  the same for all the tests of a module.
* ``ros_procs``: a ``ProcessGroup`` whose children (each in its own process group) are stopped
  after the test, pass or fail; the fixture then checks that none is left.
* ``no_discovery_wait``: in-process nodes answer without the start-up discovery wait
  (``ifoadrc_ros._collision``).
* ``rclpy_ready``: rclpy initialised in the test process for in-process nodes alone on the
  isolated domain (no discovery wait), shut down after the test.
"""
from __future__ import annotations

import os
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import pytest

from ifoadrc_ros.processes import ProcessGroup, pid_alive, ros_test_env

_LOCKS = Path("/tmp/ifoadrc_ros_domains")
_DOMAINS = range(11, 101)  # 0 (the default) stays free for interactive use; <= 101 on Linux


_QUARANTINE_S = 60.0  # a released domain is not handed out again for this long (stray processes)


def _recently_released(d: int) -> bool:
    try:
        return time.time() - (_LOCKS / f"{d}.released").stat().st_mtime < _QUARANTINE_S
    except FileNotFoundError:
        return False


def _claim_domain() -> int:
    _LOCKS.mkdir(exist_ok=True)
    start = (os.getpid() * 7919 + time.monotonic_ns()) % len(_DOMAINS)
    order = [_DOMAINS[(start + i) % len(_DOMAINS)] for i in range(len(_DOMAINS))]
    order.sort(key=_recently_released)  # stable: fresh domains first, quarantined ones last
    for d in order:
        path = _LOCKS / str(d)
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            try:
                owner = int(path.read_text() or "0")
            except (OSError, ValueError):
                continue
            if not owner or pid_alive(owner):
                continue
            path.unlink(missing_ok=True)  # stale: its test process died
            try:
                fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
            except FileExistsError:
                continue
        os.write(fd, str(os.getpid()).encode())
        os.close(fd)
        return d
    raise RuntimeError("no free ROS_DOMAIN_ID for the test (all of 11..100 are held)")


@contextmanager
def _claimed_domain() -> Iterator[int]:
    d = _claim_domain()
    try:
        yield d
    finally:
        (_LOCKS / f"{d}.released").touch()
        (_LOCKS / str(d)).unlink(missing_ok=True)


def _isolate(domain: int, monkeypatch: pytest.MonkeyPatch) -> dict[str, str]:
    env = ros_test_env(domain)
    for key in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY"):
        monkeypatch.setenv(key, env[key])
    monkeypatch.delenv("ROS_STATIC_PEERS", raising=False)
    return env


@pytest.fixture
def ros_domain():
    with _claimed_domain() as d:
        yield d


@pytest.fixture
def ros_env(ros_domain, monkeypatch):
    return _isolate(ros_domain, monkeypatch)


@pytest.fixture(scope="module")
def ros_env_module():
    """``ros_env`` shared by the tests of a module (a helper process that serves them all)."""
    with _claimed_domain() as d, pytest.MonkeyPatch.context() as monkeypatch:
        yield _isolate(d, monkeypatch)


@pytest.fixture
def ros_procs(ros_env):
    group = ProcessGroup(env=ros_env, cwd=str(Path(__file__).resolve().parents[2]))
    try:
        yield group
    finally:
        group.stop(grace_s=3.0, term_s=2.0)
        left = [c.name for c in group.children if pid_alive(c.pid)]
        assert not left, f"processes left behind: {left}"


@pytest.fixture
def no_discovery_wait(monkeypatch):
    """In-process nodes driven by the test answer at once: no start-up discovery wait
    (``ifoadrc_ros._collision.SETTLE_S`` = 0; the test's nodes are alone on their domain)."""
    from ifoadrc_ros import _collision

    monkeypatch.setattr(_collision, "SETTLE_S", 0.0)


@pytest.fixture
def rclpy_ready(ros_env, no_discovery_wait):
    import rclpy  # here, not at the top: this file imports no rclpy (the core tests run without it)

    rclpy.init(args=[])
    try:
        yield
    finally:
        rclpy.try_shutdown()

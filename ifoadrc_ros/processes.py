"""Child processes of the launcher and the tests: process groups, ordered shutdown.

Tests start each child in its own session (process group), so stopping it reaches everything it
started. The launcher (``ifoadrc stack``) keeps its nodes in its own process group instead and
marks them to die with it (``PR_SET_PDEATHSIG``): killing the launcher's group, or the launcher
itself with SIGKILL, takes every node along. :meth:`ProcessGroup.stop` sends SIGINT to all,
waits, then SIGTERM, then SIGKILL to each child still alive: nothing is left behind on any path
(tests check the pids).
"""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import time
from dataclasses import dataclass, field
from typing import IO, Mapping, Sequence

__all__ = ["Child", "ProcessGroup", "ros_test_env", "pid_alive"]


def pid_alive(pid: int) -> bool:
    """Whether a process exists.

    Parameters
    ----------
    pid : int

    Returns
    -------
    bool
        True while ``pid`` exists and is not a zombie.
    """
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return False


def _reset_signals() -> None:  # runs in the child before exec
    # a launcher started in the background (bash '&') has SIGINT ignored; children must not
    # inherit that, or they could not be interrupted
    signal.signal(signal.SIGINT, signal.SIG_DFL)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _die_with_parent() -> None:  # runs in the child before exec (Linux)
    _reset_signals()
    try:
        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


@dataclass
class Child:
    """A started child process.

    Attributes
    ----------
    name : str
        Name given to :meth:`ProcessGroup.start`.
    argv : list of str
        Command line.
    popen : subprocess.Popen
    own_group : bool
        True when the child leads its own process group (signals reach its descendants).
    """

    name: str
    argv: list[str]
    popen: subprocess.Popen
    own_group: bool = True

    @property
    def pid(self) -> int:
        return self.popen.pid

    def signal_group(self, sig: int) -> None:
        """Signal the child's process group (own session) or the child alone (shared group)."""
        try:
            if self.own_group:
                os.killpg(self.popen.pid, sig)
            elif self.popen.poll() is None:
                self.popen.send_signal(sig)
        except (ProcessLookupError, PermissionError):
            pass


@dataclass
class ProcessGroup:
    """Start named children; ``stop()`` ends them all (idempotent).

    ``new_session=True``: each child leads its own process group (tests); ``False``: children
    share the caller's group and get SIGKILL when the caller dies (the launcher).
    """

    env: Mapping[str, str] | None = None
    cwd: str | None = None
    new_session: bool = True
    children: list[Child] = field(default_factory=list)

    def start(self, name: str, argv: Sequence[str], *, stdout: IO | int | None = None,
              stderr: IO | int | None = None, env: Mapping[str, str] | None = None) -> Child:
        popen = subprocess.Popen(list(argv), env=dict(env or self.env or os.environ), cwd=self.cwd,
                                 stdout=stdout, stderr=stderr, stdin=subprocess.DEVNULL, text=True,
                                 start_new_session=self.new_session,
                                 preexec_fn=_reset_signals if self.new_session else _die_with_parent)
        child = Child(name, list(argv), popen, own_group=self.new_session)
        self.children.append(child)
        return child

    def poll(self) -> list[Child]:
        """Children that have exited."""
        return [c for c in self.children if c.popen.poll() is not None]

    def send(self, sig: int) -> None:
        for c in self.children:
            if c.popen.poll() is None:
                c.signal_group(sig)

    def stop(self, grace_s: float = 5.0, term_s: float = 2.0, order: Sequence[str] = (),
             only: Sequence[str] | None = None) -> dict[str, int]:
        """SIGINT (in ``order`` first, then the rest), wait ``grace_s``; SIGTERM, wait ``term_s``;
        SIGKILL. ``only``: just these children. Returns name -> exit code. Process groups are
        signalled, so grandchildren go too."""
        chosen = [c for c in self.children if only is None or c.name in only]
        ranked = sorted(chosen, key=lambda c: order.index(c.name) if c.name in order else len(order))
        for c in ranked:
            if c.popen.poll() is None:
                c.signal_group(signal.SIGINT)
        for sig, wait_s in ((signal.SIGTERM, grace_s), (signal.SIGKILL, term_s), (None, 2.0)):
            deadline = time.monotonic() + wait_s
            while time.monotonic() < deadline and any(c.popen.poll() is None for c in ranked):
                time.sleep(0.02)
            alive = [c for c in ranked if c.popen.poll() is None]
            if not alive or sig is None:
                break
            for c in alive:
                c.signal_group(sig)
        for c in ranked:  # reap; and sweep the group once more for orphaned grandchildren
            try:
                c.popen.wait(timeout=1.0)
            except subprocess.TimeoutExpired:
                pass
            c.signal_group(signal.SIGKILL)
        return {c.name: c.popen.returncode for c in ranked}


def ros_test_env(domain_id: int, base: Mapping[str, str] | None = None) -> dict[str, str]:
    """Environment of an isolated ROS graph: its own domain id, discovery on localhost only.

    Parameters
    ----------
    domain_id : int
        ``ROS_DOMAIN_ID``.
    base : mapping of str to str, optional
        Environment to start from (default ``os.environ``).

    Returns
    -------
    dict of str to str
    """
    env = dict(os.environ if base is None else base)
    env["ROS_DOMAIN_ID"] = str(int(domain_id))
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["ROS_LOCALHOST_ONLY"] = "1"  # distributions before Iron
    env.pop("ROS_STATIC_PEERS", None)
    env.setdefault("PYTHONUNBUFFERED", "1")
    env.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")
    return env

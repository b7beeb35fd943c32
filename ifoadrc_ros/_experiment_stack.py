"""One protocol run on a fresh lockstep stack (plant, controller, recorder as processes).

Sequence (every step response starts from rest with plant and controller reset, because each
run gets a fresh stack; see ``ifoadrc_ros.experiment`` for the cost of that choice):

1. ``ifoadrc stack --duration D --record BAG --params-file P`` with the plant held at t = 0
   (``hold_at_s:=0``); P holds the startup parameters (reference profile, protocol extras).
2. When the plant holds and the recorder is subscribed: the run's algorithm and gains are set
   live on ``/controller`` through the parameter services (one atomic set; a rejection fails
   the run with the node's reason), then the plant resumes (``paused:=false``) with
   ``hold_at_s`` at the first load step.
3. At each load step the plant holds (seen on ``/parameter_events``); ``load_torque_N_m``
   (PMSM) or ``lti.disturbance`` (LTI) is set and the plant resumes with the next hold time.
4. The plant ends after D of simulated time; the stack stops the nodes and the recorder
   finalizes the bag.
"""
from __future__ import annotations

import os
import re
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import yaml
from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterEvent
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from ifoadrc_ros.protocol import Protocol, RunSpec

from ._experiment_twin import controller_start_values, load_parameter, plant_start_values, tick_of
from .controller_params import CONTROLLER_SPECS
from .param import ParamClient
from .plant_params import PLANT_SPECS
from .processes import ProcessGroup, pid_alive

__all__ = ["StackRun", "StackSession", "RunFailed"]


class RunFailed(Exception):
    """A run that did not produce a complete bag; one line naming the run and the problem."""


@dataclass
class StackRun:
    """Outcome and wall-clock costs of one run (s)."""

    run: RunSpec
    bag: Path
    log_dir: Path
    startup_s: float = 0.0
    run_s: float = 0.0
    shutdown_s: float = 0.0
    steps_per_s: float = 0.0
    exit_code: int | None = None
    notes: list[str] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {"run": self.run.name, "algorithm": self.run.algorithm, "gain_scale": self.run.gain_scale,
                "bag": str(self.bag), "startup_s": self.startup_s, "run_s": self.run_s,
                "shutdown_s": self.shutdown_s, "steps_per_s": self.steps_per_s, "exit_code": self.exit_code,
                "notes": list(self.notes)}


def _nest(flat: dict[str, Any]) -> dict[str, Any]:
    """Dotted ROS parameter names -> nested YAML mappings."""
    out: dict[str, Any] = {}
    for name, value in flat.items():
        node = out
        *parents, leaf = name.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out


def startup_parameters(protocol: Protocol) -> dict[str, Any]:
    """The ROS parameter file of a run: only what differs from the nodes' defaults.

    Parameters
    ----------
    protocol : Protocol

    Returns
    -------
    dict
        ``{"/**/controller": {"ros__parameters": ...}, "/**/plant": ..., "/**/recorder": ...}``.
    """
    c_def = {s.name: s.default for s in CONTROLLER_SPECS}
    p_def = {s.name: s.default for s in PLANT_SPECS}
    ctrl = {k: v for k, v in controller_start_values(protocol).items() if c_def.get(k) != v or k.startswith("reference.")}
    plant = {k: v for k, v in plant_start_values(protocol).items() if p_def.get(k) != v}
    # the recorder's snapshot wait starts with the recorder, the nodes may come up seconds later
    recorder = {"snapshot_timeout_s": 60.0}
    return {"/**/controller": {"ros__parameters": _nest(ctrl)}, "/**/plant": {"ros__parameters": _nest(plant)},
            "/**/recorder": {"ros__parameters": recorder}}


_STACK_GRACE_S = 5.0


def _kill_leftovers(stack_log: Path) -> None:
    """SIGKILL the process group of every node the stack reported starting that is still
    alive (the stack normally leaves none; this covers a stack killed mid-shutdown)."""
    try:
        pids = [int(p) for p in re.findall(r"started \w+ \(pid (\d+)\)", stack_log.read_text(errors="replace"))]
    except OSError:
        return
    for pid in pids:
        try:
            cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
        except OSError:
            continue
        if pid_alive(pid) and b"ifoadrc_ros" in cmdline:
            try:
                os.killpg(pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass


def _snapshots_written(logs: Path) -> bool:
    """The recorder logged its parameter snapshot of /plant and /controller (or gave up)."""
    try:
        text = (logs / "recorder.log").read_text(errors="replace")
    except OSError:
        return False
    if "no parameter snapshot of" in text:
        return True
    return "parameter snapshot of /plant" in text and "parameter snapshot of /controller" in text


def _stack_report(logs: Path) -> str:
    """``"; the stack reported: <node> exited with code N"`` from the stack's log, or ""."""
    try:
        text = (logs / "stack.log").read_text(errors="replace")
    except OSError:
        return ""
    hits = re.findall(r"\[stack\] (\w+ (?:exited|ended) with code -?\d+)", text)
    return f"; the stack reported: {hits[0]} (logs: {logs})" if hits else ""


def _plant_rate(log: Path) -> float:
    """Steps/s of the lockstep loop from the plant's closing log line (0 if absent)."""
    try:
        text = log.read_text(errors="replace")
    except OSError:
        return 0.0
    hits = re.findall(r"\(([0-9.]+) steps/s\)", text)
    return float(hits[-1]) if hits else 0.0


class StackSession:
    """The experiment's own ROS node: parameter client, /parameter_events and /diagnostics
    listeners. One per experiment; ``run`` starts and finishes one stack."""

    def __init__(self, timeout_s: float = 30.0) -> None:
        self.pc = ParamClient(timeout_s=timeout_s, name="ifoadrc_experiment")
        self.timeout_s = timeout_s
        self.node = self.pc.node
        self._holds: list[float] = []
        self._plant_client = None
        self._clients: dict[str, Any] = {}
        self.sim_time_s = 0.0
        self.steps_per_s = 0.0
        self.node.create_subscription(ParameterEvent, "/parameter_events", self._on_event, 100)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 10)

    def close(self) -> None:
        self.pc.close()

    # -- listeners -------------------------------------------------------------------------------
    def _on_event(self, msg) -> None:
        if msg.node.rstrip("/").endswith("/plant"):
            for p in msg.changed_parameters:
                if p.name == "paused" and p.value.bool_value:
                    self._holds.append(time.monotonic())

    def _on_diag(self, msg) -> None:
        for st in msg.status:
            if st.name.endswith("/plant: plant"):
                kv = {v.key: v.value for v in st.values}
                try:
                    self.sim_time_s = float(kv.get("t_s", self.sim_time_s))
                    self.steps_per_s = float(kv.get("steps_per_s", self.steps_per_s))
                except ValueError:
                    pass

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            if left <= 0:
                return
            self.pc.executor.spin_once(timeout_sec=min(left, 0.05))

    # -- helpers ---------------------------------------------------------------------------------
    def _wait(self, what: str, predicate: Callable[[], bool], child, timeout_s: float, tick: Callable[[], None]):
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if child.popen.poll() is not None:
                raise RunFailed(f"the stack exited with code {child.popen.returncode} while waiting for {what}")
            if time.monotonic() > deadline:
                raise RunFailed(f"no {what} within {timeout_s:g} s")
            tick()
            self.spin(0.05)

    def _plant_paused(self) -> bool:
        """Non-blocking poll of the plant's ``paused`` parameter (False while it is not up)."""
        if self._plant_client is None:
            self._plant_client = AsyncParameterClient(self.node, "/plant")
        if not self._plant_client.services_are_ready():
            return False
        future = self._plant_client.get_parameters(["paused"])
        self.pc.executor.spin_until_future_complete(future, timeout_sec=1.0)
        if not future.done() or future.exception() is not None or not future.result().values:
            return False
        return bool(future.result().values[0].bool_value)

    def _recorder_ready(self) -> bool:
        count = self.node.count_subscribers
        return (count("/measurement") >= 2 and count("/command") >= 2 and count("/estimates") >= 1
                and count("/clock") >= 1 and count("/parameter_events") >= 2)

    def _set(self, node: str, values: dict[str, Any], what: str, child=None) -> None:
        """One atomic set through the node's parameter services (as ``ifoadrc param set``);
        fails at once when the stack exits meanwhile. The values carry their ROS types
        already (floats for double parameters)."""
        client = self._clients.get(node)
        if client is None:
            client = self._clients[node] = AsyncParameterClient(self.node, node)
        deadline = time.monotonic() + self.timeout_s
        while not client.services_are_ready():
            if (child is not None and child.popen.poll() is not None) or time.monotonic() > deadline:
                raise RunFailed(f"{node} has no parameter services (setting {what})")
            self.pc.executor.spin_once(timeout_sec=0.05)
        future = client.set_parameters_atomically([Parameter(k, value=v) for k, v in values.items()])
        while not future.done():
            if child is not None and child.popen.poll() is not None:
                raise RunFailed(f"the stack exited with code {child.popen.returncode} while {node} was setting "
                                f"{what}")
            if time.monotonic() > deadline:
                raise RunFailed(f"{node} did not answer the set of {what} within {self.timeout_s:g} s")
            self.pc.executor.spin_once(timeout_sec=0.05)
        result = future.result().result
        if not result.successful:
            raise RunFailed(f"{node} rejected {what} {values}: {result.reason}")

    # -- one run ---------------------------------------------------------------------------------
    def run(self, protocol: Protocol, run: RunSpec, outdir: Path, env: dict[str, str],
            progress: Callable[[str], None] = lambda s: None) -> StackRun:
        """Run ``run`` on a fresh stack; the bag goes to ``outdir/bags/<run.name>``."""
        bag = outdir / "bags" / run.name
        logs = outdir / "logs" / run.name
        logs.mkdir(parents=True, exist_ok=True)
        if bag.exists():
            raise RunFailed(f"{bag} exists already: choose an empty --out directory")
        params = logs / "startup_parameters.yaml"
        params.write_text(yaml.safe_dump(startup_parameters(protocol), sort_keys=False))
        holds = [tick_of(protocol, s.t_s) / protocol.rate_hz for s in protocol.load.steps]
        cmd = [sys.executable, "-m", "ifoadrc_ros.cli", "stack", "--duration", repr(protocol.duration_s),
               "--rate-hz", repr(protocol.rate_hz), "--record", str(bag), "--params-file", str(params),
               "--plant-param", "hold_at_s:=0.0", "--plant-param", "start_delay_s:=0.0",
               "--log-dir", str(logs), "--grace", repr(_STACK_GRACE_S)]
        result = StackRun(run, bag, logs)
        group = ProcessGroup(env=env)
        out = open(logs / "stack.log", "w")
        t0 = time.monotonic()
        self._holds.clear()
        self.sim_time_s, self.steps_per_s = 0.0, 0.0
        status = lambda stage: progress(f"{stage}")
        child = None
        try:
            child = group.start("stack", cmd, stdout=out, stderr=out)
            self._wait("hold of the plant at t = 0", self._plant_paused, child, self.timeout_s,
                       lambda: status("starting the stack"))
            try:
                self._wait("recorder subscriptions", self._recorder_ready, child, 10.0,
                           lambda: status("waiting for the recorder"))
            except RunFailed as exc:
                if child.popen.poll() is not None:
                    raise
                result.notes.append(f"{exc} (went on)")
            try:  # a set racing the recorder's snapshot (get ... write) could be lost from the bag
                self._wait("the recorder's parameter snapshots", lambda: _snapshots_written(logs), child, 10.0,
                           lambda: status("waiting for the recorder's snapshot"))
            except RunFailed as exc:
                if child.popen.poll() is not None:
                    raise
                result.notes.append(f"{exc} (went on)")
            self.spin(0.1)  # let the subscriptions match before the first message
            self._set("/controller", run.live_parameters(), "the live gains", child)
            t1 = time.monotonic()
            result.startup_s = t1 - t0
            self._set("/plant", {"paused": False, "hold_at_s": holds[0] if holds else -1.0}, "the resume", child)
            for i, step in enumerate(protocol.load.steps):
                n = len(self._holds)
                self._wait(f"hold of the plant at the load step t = {step.t_s:g} s", lambda: len(self._holds) > n,
                           child, self.timeout_s + 10.0 * protocol.duration_s,
                           lambda: status(f"running, t = {self.sim_time_s:.3f} s"))
                self._set("/plant", {load_parameter(protocol): float(step.value)}, "the load step", child)
                self._set("/plant", {"paused": False, "hold_at_s": holds[i + 1] if i + 1 < len(holds) else -1.0},
                          "the resume", child)
            limit = self.timeout_s + 50.0 * protocol.duration_s + protocol.ticks / 200.0
            self._wait("the end of the run", lambda: child.popen.poll() is not None, child, limit,
                       lambda: status(f"running, t = {self.sim_time_s:.3f}/{protocol.duration_s:g} s"
                                      + (f", {self.steps_per_s:.0f} steps/s" if self.steps_per_s else "")))
        except RunFailed as exc:
            if child is not None and child.popen.poll() is not None:
                result.exit_code = child.popen.returncode
            raise RunFailed(f"{exc}{_stack_report(logs)}") from None
        except Exception as exc:  # ParamError and friends: one line
            raise RunFailed(f"{exc}{_stack_report(logs)}") from None
        finally:
            t2 = time.monotonic()
            # the stack needs up to --grace + its SIGTERM wait to stop its nodes: give it that
            group.stop(grace_s=_STACK_GRACE_S + 5.0, term_s=5.0)
            out.close()
            _kill_leftovers(logs / "stack.log")
            result.shutdown_s = time.monotonic() - t2
        result.exit_code = child.popen.returncode
        result.run_s = t2 - t1
        result.steps_per_s = _plant_rate(logs / "plant.log")
        if result.exit_code != 0:
            raise RunFailed(f"the stack ended with exit code {result.exit_code} (logs: {logs})")
        return result

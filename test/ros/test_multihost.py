"""Plant and controller on two hosts: two network namespaces joined by a veth pair, DDS discovery
over unicast peers (``ROS_STATIC_PEERS``) with ``config/fastdds_multihost.xml``; in lockstep the
link is cut for 3 s mid-run, longer than the 2 s lockstep timeout.

The namespaces and the veth pair are created and removed here (unique names; addresses from the
benchmarking range 198.18.0.0/15, assigned only inside the namespaces, so no packet leaves them).
The plant's ``/diagnostics`` are read by test/diagnostics_echo.py, started in the plant's namespace.
The test skips only where a network namespace cannot be created (not root, no CAP_NET_ADMIN, no
``ip``); CI runs as root and ``bash tools/run.sh test`` installs iproute2 there when it is missing.
"""
from __future__ import annotations

import json
import os
import re
import secrets
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from ifoadrc_ros.processes import pid_alive
from ros_helpers import PY, ROOT, node_cmd

pytest.importorskip("rclpy")

PROFILE = ROOT / "config" / "fastdds_multihost.xml"
SECTION5 = str(ROOT / "config" / "servo_section5.yaml")
RATE_HZ = 2000.0  # the Section V loop at 2 kHz (stable: the controller's start check passes)
DURATION_S = 3.0  # 6000 lockstep steps: still running when the link is cut 0.2 s after the start
CUT_S = 3.0  # > lockstep.timeout_s (2 s) and < two timeouts
TIMEOUT_S = 2.0
#: rclpy's default console format, set explicitly: the test reads the wall time of each line
LOG_FORMAT = "[{severity}] [{time}] [{name}]: {message}"
_LINE = re.compile(r"^\[(\w+)\] \[(\d+\.\d+)\] \[(\w+)\]: (.*)$")


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    """Run ``ip ARGS``; with ``check`` a failure fails the test with ip's message."""
    r = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=10)
    if check and r.returncode != 0:
        raise AssertionError(f"ip {' '.join(args)}: {r.stderr.strip()}")
    return r


@dataclass(frozen=True)
class Host:
    """One side of the pair: its namespace, its veth end and its address."""

    netns: str
    veth: str
    address: str

    def exec(self, argv: list[str]) -> list[str]:
        return ["ip", "netns", "exec", self.netns, *argv]

    def set_link(self, up: bool) -> None:
        _ip("-n", self.netns, "link", "set", self.veth, "up" if up else "down")


#: ``ifoadrc-<pid of the creating test process>-<6 hex>-<p|c>``
_NETNS = re.compile(r"ifoadrc-(\d+)-[0-9a-f]{6}-[pc]")


def _netns_names() -> list[str]:
    return [line.split()[0] for line in _ip("netns", "list").stdout.splitlines() if line.strip()]


def _remove_netns(names: list[str]) -> list[int]:
    """Kill every process left inside ``names`` (SIGKILL, by pid), then delete the namespaces:
    each takes its veth end, and so the pair, along. Returns the pids that had to be killed."""
    killed = []
    for ns in names:
        pids = [int(p) for p in _ip("netns", "pids", ns, check=False).stdout.split()]
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                continue
            killed.append(pid)
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and any(pid_alive(p) for p in pids):
            time.sleep(0.02)
        _ip("netns", "del", ns, check=False)
    return killed


@pytest.fixture
def two_hosts():
    """Namespaces ``ifoadrc-<pid>-<hex>-p`` / ``-c`` joined by veth ``ifp<hex>`` / ``ifc<hex>``
    (created inside them: the pair never exists in the caller's namespace), 198.18.0.1/30 and
    198.18.0.2/30. Removed after the test, pass or fail, with any process left inside them
    (killed by pid, then the test fails); namespaces of a test process that died are removed
    first."""
    if shutil.which("ip") is None:
        pytest.skip("no `ip` command (iproute2): network namespaces cannot be created")
    _remove_netns([ns for ns in _netns_names() if (m := _NETNS.fullmatch(ns)) and not pid_alive(int(m[1]))])
    token = secrets.token_hex(3)
    plant = Host(f"ifoadrc-{os.getpid()}-{token}-p", f"ifp{token}", "198.18.0.1")
    ctrl = Host(f"ifoadrc-{os.getpid()}-{token}-c", f"ifc{token}", "198.18.0.2")
    made = []
    try:
        r = _ip("netns", "add", plant.netns, check=False)
        if r.returncode != 0:
            pytest.skip(f"network namespaces cannot be created here (ip netns add: {r.stderr.strip()})")
        made.append(plant.netns)
        _ip("netns", "add", ctrl.netns)
        made.append(ctrl.netns)
        _ip("-n", plant.netns, "link", "add", plant.veth, "type", "veth", "peer", "name", ctrl.veth,
            "netns", ctrl.netns)
        for h in (plant, ctrl):
            _ip("-n", h.netns, "addr", "add", f"{h.address}/30", "dev", h.veth)
            _ip("-n", h.netns, "link", "set", "lo", "up")
            h.set_link(True)
        yield plant, ctrl
    finally:
        left = _remove_netns(made)
        names = _netns_names()
        assert not set(made) & set(names), f"namespaces left behind: {names}"
        assert token not in _ip("-o", "link", "show").stdout, "a veth end in the test's own namespace"
        assert not left, f"processes left inside the namespaces (killed): {left}"


def _lines(path: Path) -> list[tuple[str, float, str, str]]:
    """(severity, wall time in s, logger, message) of every rclpy log line in ``path``."""
    out = []
    for line in path.read_text(errors="replace").splitlines():
        m = _LINE.match(line)
        if m:
            out.append((m[1], float(m[2]), m[3], m[4]))
    return out


def _wait_for(path: Path, needle: str, child, timeout_s: float) -> None:
    """Until ``needle`` is in the output ``path`` of ``child`` (which must not exit meanwhile)."""
    deadline = time.monotonic() + timeout_s
    while needle not in path.read_text(errors="replace"):
        assert child.popen.poll() is None, f"{child.name} exited with {child.popen.returncode}: {path.read_text()}"
        assert time.monotonic() < deadline, f"no '{needle}' within {timeout_s} s: {path.read_text()}"
        time.sleep(0.02)


def _host_env(ros_env: dict[str, str], peer: Host) -> dict[str, str]:
    """The environment of a node on one host: unicast discovery of ``peer`` only, the UDPv4 profile."""
    env = dict(ros_env, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_STATIC_PEERS=peer.address,
               FASTDDS_DEFAULT_PROFILES_FILE=str(PROFILE), RCUTILS_CONSOLE_OUTPUT_FORMAT=LOG_FORMAT)
    env.pop("ROS_LOCALHOST_ONLY", None)  # deprecated: the discovery range alone decides
    return env


def _statuses(path: Path, suffix: str) -> list[dict]:
    """The ``/diagnostics`` statuses printed by test/diagnostics_echo.py whose name ends with ``suffix``."""
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.startswith("{")]
    return [r for r in rows if r["name"].endswith(suffix)]


def test_link_cut_mid_run_safe_command_then_the_loop_resumes(two_hosts, ros_procs, ros_env, tmp_path):
    """Lockstep over the veth; the link is down for 3 s: one timeout (WARN log line, the plant's
    /diagnostics status WARN with ``timeouts 1``), the safe command for one period, the loop
    resumes within 1 s of the link's return and the run ends with all its steps (exit 3)."""
    plant_host, ctrl_host = two_hosts
    diag_log = tmp_path / "diagnostics.jsonl"
    with open(diag_log, "w") as out:  # in the plant's namespace, where its /diagnostics are local
        echo = ros_procs.start("diagnostics", plant_host.exec([PY, str(ROOT / "test" / "diagnostics_echo.py")]),
                               stdout=out, stderr=subprocess.STDOUT, env=_host_env(ros_env, ctrl_host))
    _wait_for(diag_log, "subscribed", echo, 20.0)  # before the plant's first status
    procs = {}
    for name, host, peer, extra in (
            ("plant", plant_host, ctrl_host, ["-p", f"duration_s:={DURATION_S}"]),
            ("controller", ctrl_host, plant_host, [])):
        with open(tmp_path / f"{name}.log", "w") as out:
            procs[name] = ros_procs.start(name, host.exec(node_cmd(
                name, "--params-file", SECTION5, "-p", f"rate_hz:={RATE_HZ}", *extra)),
                stdout=out, stderr=subprocess.STDOUT, env=_host_env(ros_env, peer))
        if name == "plant":  # its first status seen (it waits for its controller): the OK before the cut
            _wait_for(diag_log, 'plant: plant"', procs["plant"], 20.0)
    plant, plant_log = procs["plant"], tmp_path / "plant.log"
    _wait_for(plant_log, "started at tick 0", plant, 20.0)  # discovered over the veth, first step sent
    time.sleep(0.2)
    assert plant.popen.poll() is None, plant_log.read_text()  # mid-run
    cut = time.time()
    plant_host.set_link(False)
    time.sleep(CUT_S)
    plant_host.set_link(True)
    up = time.time()
    plant.popen.wait(timeout=15.0)
    lines = _lines(plant_log)
    text = plant_log.read_text()
    assert plant.popen.returncode == 3, text  # EXIT_TIMEOUT: ran to the end after a timeout
    warnings = [(t, m) for sev, t, _, m in lines if sev == "WARN" and m.startswith("no command for t = ")]
    assert len(warnings) == 1, text  # the loop resumed before a second timeout
    t_warn, msg = warnings[0]
    warn = re.fullmatch(r"no command for t = (\d+\.\d+) s within 2 s: applying the safe command 'inverter_off' "
                        r"for one period, then continue", msg)
    assert warn and 0.0 < float(warn[1]) < DURATION_S, msg  # mid-run
    # the watchdog (20 ms timer) fires after the 2 s without an answer to the last measurement sent
    assert cut + TIMEOUT_S - 0.1 <= t_warn <= cut + TIMEOUT_S + 1.0, (t_warn - cut, text)
    resumed = [(t, m) for _, t, _, m in lines if "the loop resumed" in m]
    assert len(resumed) == 1, text
    t_res, msg = resumed[0]
    # the command for the measurement after the safe period, i.e. the loop itself crossed the link again
    assert msg == f"command for t = {float(warn[1]) + 1.0 / RATE_HZ:.6f} s received: the loop resumed " \
                  f"(timeouts so far 1)", msg
    # not before the link was up (nothing bypasses the veth), and promptly after (writer heartbeat
    # 0.1 s in the profile; with Fast DDS' default 3 s it took 2.5 s and a second timeout)
    assert up - 0.05 <= t_res <= up + 1.0, (t_res - up, text)
    final = [m for _, _, _, m in lines if m.startswith("finished: ")]
    n = round(DURATION_S * RATE_HZ)
    assert len(final) == 1 and final[0].startswith(f"finished: {n} steps, t = {DURATION_S:.6f} s"), text
    retransmits = int(re.search(r"timeouts 1, retransmits (\d+)$", final[0])[1])
    assert retransmits >= TIMEOUT_S / 0.25 - 2, final[0]  # lockstep.retransmit_s = 0.25 s during the cut
    print(f"multihost: timeout {t_warn - cut:.3f} s after the cut, loop resumed {t_res - up:.3f} s after the "
          f"link returned; {final[0]}")
    ctrl = procs["controller"]
    assert ctrl.popen.poll() is None, (tmp_path / "controller.log").read_text()  # it only waits
    rc = ros_procs.stop(grace_s=5.0, only=["controller", "diagnostics"])
    assert rc["controller"] == 0, (tmp_path / "controller.log").read_text()
    # /diagnostics: OK (timeouts 0) before the timeout, WARN with timeouts 1 from the next 1 Hz status on
    plant_st = _statuses(diag_log, "/plant: plant")
    before = [s for s in plant_st if s["t"] < t_warn]
    after = [s for s in plant_st if s["t"] > t_warn]
    assert before and all(s["level"] == 0 and s["values"]["timeouts"] == "0" for s in before), before
    assert after and all(s["level"] == 1 and s["message"] == "timeouts: safe command applied"
                         and s["values"]["timeouts"] == "1" for s in after), after
    assert after[0]["t"] <= t_warn + 1.5, (after[0]["t"] - t_warn)
    # the controller's statuses cross the link: none arrives while it is down
    ctrl_st = _statuses(diag_log, "/controller: servo")
    assert ctrl_st and not [s for s in ctrl_st if cut + 0.05 < s["t"] < up], [s["t"] - cut for s in ctrl_st]

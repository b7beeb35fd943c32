"""Benchmark of the ROS stack: lockstep steps/s with plant and controller in
separate processes and composed in one process (EventsExecutor and SingleThreadedExecutor),
realtime achieved rate and period jitter, resident memory per node; the in-process engine's
steps/s of the same closed loop is the same-run baseline.

    .venv/bin/python bench/bench_ros.py            # full (about 2 minutes)
    .venv/bin/python bench/bench_ros.py --quick    # shorter runs

Targets: lockstep >= 2,500 steps/s cross-process, >= 8,000 steps/s composed; realtime:
the highest rate whose p99 period jitter is below 10 % of the period. Figures are printed, never
asserted (a 2-core box shared with other work is noisy: compare within one run).
"""
from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from ifoadrc_ros.processes import ProcessGroup, ros_test_env  # noqa: E402

FINISHED = re.compile(r"finished: (\d+) steps.*?\((\d+) steps/s\)(?:.*realtime: rate ([\d.]+) Hz, period jitter "
                      r"median ([\d.]+) us, p99 ([\d.]+) us, late commands (\d+))?")


def rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except FileNotFoundError:
        pass
    return float("nan")


def run_nodes(processes: dict[str, list[str]], env: dict[str, str], timeout_s: float) -> tuple[dict, dict]:
    """Start the processes, wait for the plant's 'finished' line; -> (parsed figures, RSS MB by name)."""
    logdir = tempfile.mkdtemp(prefix="bench_ros_")
    group = ProcessGroup(env=env, cwd=str(ROOT))
    logs = {}
    try:
        for name, argv in processes.items():
            logs[name] = open(os.path.join(logdir, f"{name}.log"), "w+")
            group.start(name, argv, stdout=logs[name], stderr=logs[name])
        plant = "composed" if "composed" in processes else "plant"
        deadline = time.monotonic() + timeout_s
        rss: dict[str, float] = {}
        t_start = time.monotonic()
        while time.monotonic() < deadline:
            if any(c.popen.poll() is not None for c in group.children):
                break
            if time.monotonic() - t_start > 2.0:  # after the imports: the largest RSS seen while running
                for c in group.children:
                    r = rss_mb(c.pid)
                    if r == r:
                        rss[c.name] = max(rss.get(c.name, 0.0), r)
            time.sleep(0.1)
        group.stop(grace_s=5.0)
        text = Path(logdir, f"{plant}.log").read_text()
        m = FINISHED.search(text)
        if not m:
            errors = [line for name in processes for line in Path(logdir, f"{name}.log").read_text().splitlines()
                      if "ERROR" in line or "Error" in line]
            raise RuntimeError(f"no 'finished' line from {plant}; errors: {errors[:3]}")
        out = {"steps": int(m.group(1)), "steps_per_s": int(m.group(2))}
        if m.group(3):
            out.update(rate_hz=float(m.group(3)), jitter_median_us=float(m.group(4)),
                       jitter_p99_us=float(m.group(5)), late=int(m.group(6)))
        return out, rss
    finally:
        group.stop(grace_s=1.0)
        for f in logs.values():
            f.close()


def node(module: str, *params: str) -> list[str]:
    argv = [sys.executable, "-m", f"ifoadrc_ros.{module}", "--ros-args"]
    for p in params:
        argv += ["-p", p]
    return argv


def in_process_steps_per_s(duration_s: float) -> float:
    from ifoadrc_core.plants import PMSM, SensorParams
    from ifoadrc_core.controllers import SpeedServo
    from ifoadrc_core.presets import section6_servo_config
    from ifoadrc_core.simulation import Step, simulate

    cfg = section6_servo_config("ifo")
    plant = PMSM(None, SensorParams(speed_filter_tc_s=0.01), cfg.ts_s)
    servo = SpeedServo(cfg)
    t0 = time.perf_counter()
    tr = simulate(plant, servo, Step(0.0, 0.0, 1000.0), duration_s)
    return len(tr) / (time.perf_counter() - t0)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    sim_s = 0.5 if args.quick else 1.0
    env = ros_test_env(90 + os.getpid() % 10)
    ref = "reference.values_rpm:=[1000.0]"
    print(f"# bench_ros: {os.cpu_count()} cores, load {os.getloadavg()[0]:.2f}; lockstep runs of {sim_s:g} s "
          f"simulated ({round(sim_s * 16000)} steps at 16 kHz), IFO-ADRC step to 1000 r/min")
    base = in_process_steps_per_s(sim_s)
    print(f"in-process engine (no ROS, same loop):            {base:8.0f} steps/s")
    rows = []
    for label, procs, extra_env in (
        ("lockstep, 2 processes, EventsExecutor", {"controller": node("controller", ref),
                                                    "plant": node("plant", f"duration_s:={sim_s}")}, {}),
        ("lockstep, 2 processes, SingleThreadedExecutor", {"controller": node("controller", ref),
                                                           "plant": node("plant", f"duration_s:={sim_s}")},
         {"IFOADRC_EXECUTOR": "single"}),
        ("lockstep, composed (1 process), EventsExecutor", {"composed": node("composed", ref,
                                                                             f"duration_s:={sim_s}")}, {}),
        ("lockstep, composed (1 process), SingleThreaded", {"composed": node("composed", ref, f"duration_s:={sim_s}")},
         {"IFOADRC_EXECUTOR": "single"}),
        ("  same, 2 processes, Events, estimates_every:=0", {"controller": node("controller", ref, "estimates_every:=0"),
                                                          "plant": node("plant", f"duration_s:={sim_s}")}, {}),
        ("  same, composed, Events, estimates_every:=0", {"composed": node("composed", ref, f"duration_s:={sim_s}",
                                                                         "estimates_every:=0")}, {}),
    ):
        fig, rss = run_nodes(procs, {**env, **extra_env}, timeout_s=120)
        rows.append((label, fig, rss))
        mem = ", ".join(f"{k} {v:.0f} MB" for k, v in rss.items())
        print(f"{label:<48} {fig['steps_per_s']:8d} steps/s  ({fig['steps_per_s'] / base:.2f} x in-process; "
              f"RSS {mem})", flush=True)
    cross = rows[0][1]["steps_per_s"]
    main_steps = 9 * 0.5 * 16000
    print(f"README main job estimate (9 step responses x 0.5 s at 16 kHz = {main_steps:.0f} steps): "
          f"{main_steps / cross:.0f} s cross-process, {main_steps / rows[2][1]['steps_per_s']:.0f} s composed "
          f"(+ about 3 s start-up per fresh stack)")
    print("\n# realtime (plant thread with absolute deadlines at rate_hz; jitter = |period - 1/rate|; late = the "
          "command for the latest measurement not there at the next tick; controller: divider 1, current-loop "
          "bandwidth 500 rad/s; plant/controller SCHED_FIFO priorities as given)")
    rt_s = 2.0 if args.quick else 3.0
    for prio in (0, 50):
        for rate in (1000, 2000, 4000, 8000):
            ctrl = node("controller", ref, f"rate_hz:={float(rate)}", "speed_loop_divider:=1",
                        "current_loop.bandwidth_rad_s:=500.0", f"realtime.priority:={max(0, prio - 10)}",
                        # at 1 kHz the accurate IFO loop (omega_o = 700 rad/s) is unstable: the paper's observer
                        *(["preset:=paper"] if rate == 1000 else []))
            plant = node("plant", "timing:=realtime", f"rate_hz:={float(rate)}", f"duration_s:={rt_s}",
                         f"realtime.priority:={prio}")
            sched = f"SCHED_FIFO {prio}/{prio - 10}" if prio else "normal sched."
            try:
                fig, rss = run_nodes({"controller": ctrl, "plant": plant}, env, timeout_s=60)
            except RuntimeError as exc:
                print(f"realtime {rate:5d} Hz, {sched:<16}: FAILED: {exc}", flush=True)
                continue
            period_us = 1e6 / rate
            ok = "yes" if fig["jitter_p99_us"] < 0.1 * period_us and fig["rate_hz"] > 0.99 * rate else "no"
            print(f"realtime {rate:5d} Hz, {sched:<16}: achieved {fig['rate_hz']:7.1f} Hz, jitter median "
                  f"{fig['jitter_median_us']:6.1f} us, p99 {fig['jitter_p99_us']:7.1f} us "
                  f"({100 * fig['jitter_p99_us'] / period_us:6.1f} % of the period; < 10 %: {ok:>3}), late commands "
                  f"{fig['late']}/{fig['steps']}", flush=True)
    print(f"# load average at the end: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

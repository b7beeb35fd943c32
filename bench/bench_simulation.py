"""Benchmark of the PMSM closed-loop engine. Prints figures, asserts nothing.

    .venv/bin/python bench/bench_simulation.py [--quick] [--repeat N]

1. real-time factor of one full-stack scenario in-process (PMSM + dq PI current loop 16 kHz +
   IO/FO/IFO-ADRC speed loop 8 kHz, 0 -> 1000 r/min step, 1 s of motor time) on the compiled loop
   (``simulation/_compiled_engine``), against the former Python engine in the same run
   (``simulate(engine="python")`` with the pure-Python ADRC kernels); target >= 10x for IFO-ADRC
   with the estimates logged;
2. per-part cost (plant step, servo tick) in µs;
3. batch throughput (scenarios and ticks per second: plain loop, 2 worker processes, and the
   numpy-vectorized batch);
4. side by side, in the same run: the same pure-Python PI cascade (speed PI 8 kHz, dq PI
   16 kHz) driving this project's PMSM and gym-electric-motor 3.0.3's ``Cont-SC-PMSM-v0``
   (Euler solver, dq action wrapper, same motor, 62.5 µs), wall time per simulated second and
   their ratio. gym-electric-motor is a benchmark-only dependency: when it cannot be imported
   here, the row runs in the interpreter named by ``IFOADRC_BENCH_GEM_PYTHON`` (for example a
   separate venv: ``python3.11 -m venv /tmp/benchvenv && /tmp/benchvenv/bin/pip install
   gym-electric-motor==3.0.3``), else it is skipped with a message;
5. the Section VI batch: 10,000 scenarios of 0.6 s (gains, observer bandwidth,
   inertia) on the compiled loop in 2 processes, against the former Python engine and the
   vectorized batch on a sample of them in the same run.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# ---------------------------------------------------------------------------------------------
# the common controller of the side-by-side row: plain Python, no project import (it also runs
# inside the gym-electric-motor interpreter)

MOTOR = dict(rs_ohm=11.6, ld_H=0.022, lq_H=0.022, psi_f_Wb=0.05, pole_pairs=4, j_kg_m2=1.0026982e-04,
             b_N_m_s=3.8283017e-03, u_dc_V=311.0, j_rotor_kg_m2=0.17e-4)
TS = 62.5e-6


class Cascade:
    """Speed PI (every 2nd tick, r/min -> A) and dq PI current loop with decoupling (V)."""

    def __init__(self, m=MOTOR, ts=TS, bw=5000.0, kp_w=3.0 / 1200, ki_w=60.0 / 1200, imax=6.36):
        self.m, self.ts, self.imax = m, ts, imax
        self.kp_i, self.ki_i = bw * m["lq_H"], bw * m["rs_ohm"]
        self.kp_w, self.ki_w = kp_w, ki_w
        self.umax = m["u_dc_V"] / math.sqrt(3)
        self.k = 0
        self.xw = self.xd = self.xq = 0.0
        self.iq_ref = 0.0

    def step(self, ref_rpm, speed_rpm, i_d, i_q, omega_e):
        if self.k % 2 == 0:
            e = ref_rpm - speed_rpm
            u = self.kp_w * e + self.xw
            ul = max(-self.imax, min(self.imax, u))
            if ul == u:
                self.xw += self.ki_w * 2 * self.ts * e
            self.iq_ref = ul
        self.k += 1
        m = self.m
        ed, eq = -i_d, self.iq_ref - i_q
        ud = self.kp_i * ed + self.xd - omega_e * m["lq_H"] * i_q
        uq = self.kp_i * eq + self.xq + omega_e * (m["ld_H"] * i_d + m["psi_f_Wb"])
        g = math.hypot(ud, uq)
        if g > self.umax:
            ud, uq = ud * self.umax / g, uq * self.umax / g
        else:
            self.xd += self.ki_i * self.ts * ed
            self.xq += self.ki_i * self.ts * eq
        return ud, uq


def gem_row(duration_s: float, ref_rpm: float = 1000.0) -> dict:
    """Wall time of the cascade on gym-electric-motor's PMSM (Euler, dq actions)."""
    import warnings

    import numpy as np
    import gym_electric_motor as gem
    import gym_electric_motor.physical_systems as ps
    from gym_electric_motor.physical_system_wrappers import DqToAbcActionProcessor
    from gym_electric_motor.reference_generators import ConstReferenceGenerator

    warnings.filterwarnings("ignore")
    m = MOTOR
    motor = dict(motor_parameter=dict(p=m["pole_pairs"], r_s=m["rs_ohm"], l_d=m["ld_H"], l_q=m["lq_H"],
                                      psi_p=m["psi_f_Wb"], j_rotor=m["j_rotor_kg_m2"]),
                 limit_values=dict(omega=4000 * math.pi / 30, i=20.0, u=m["u_dc_V"]),
                 nominal_values=dict(omega=3000 * math.pi / 30, i=6.36, u=m["u_dc_V"]))
    load = dict(load_parameter=dict(a=0.0, b=m["b_N_m_s"], c=0.0, j_load=m["j_kg_m2"] - m["j_rotor_kg_m2"]))
    env = gem.make("Cont-SC-PMSM-v0", motor=motor, load=load, supply=dict(u_nominal=m["u_dc_V"]), tau=TS,
                   ode_solver=ps.EulerSolver(), physical_system_wrappers=(DqToAbcActionProcessor.make("PMSM"),),
                   reference_generator=ConstReferenceGenerator("omega", 0.25), constraints=(), visualization=None)
    (state, _), _ = env.reset()
    names = list(env.get_wrapper_attr("state_names"))
    limits = env.get_wrapper_attr("limits")
    iw, isd, isq = names.index("omega"), names.index("i_sd"), names.index("i_sq")
    lw, ld, lq = limits[iw], limits[isd], limits[isq]
    u_half = m["u_dc_V"] / 2  # B6 bridge: phase amplitude = action * u_sup / 2
    ctrl = Cascade()
    n = int(round(duration_s / TS))
    rpm = 30 / math.pi
    t0 = time.perf_counter()
    for _ in range(n):
        w = state[iw] * lw
        ud, uq = ctrl.step(ref_rpm, w * rpm, state[isd] * ld, state[isq] * lq, m["pole_pairs"] * w)
        (state, _), _, _, _, _ = env.step(np.array([ud / u_half, uq / u_half]))
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "ticks": n, "final_speed_rpm": float(state[iw] * lw * rpm)}


def ours_cascade_row(duration_s: float, ref_rpm: float = 1000.0) -> dict:
    """Wall time of the same cascade on ifoadrc's PMSM."""
    sys.path.insert(0, str(ROOT))
    from ifoadrc_core.plants import MOTOR_60ST_M00630C
    from ifoadrc_core.plants import PMSM, SensorParams, VoltageCommand

    plant = PMSM(MOTOR_60ST_M00630C, SensorParams(speed_filter_tc_s=0.0))
    ctrl = Cascade()
    n = int(round(duration_s / TS))
    pp_per_rpm = MOTOR["pole_pairs"] * math.pi / 30
    t0 = time.perf_counter()
    for _ in range(n):
        ms = plant.measure()
        ud, uq = ctrl.step(ref_rpm, ms.speed_rpm, ms.i_d_A, ms.i_q_A, pp_per_rpm * ms.speed_raw_rpm)
        plant.step(VoltageCommand(ud, uq))
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "ticks": n, "final_speed_rpm": plant.speed_rpm}


# ---------------------------------------------------------------------------------------------


def best_wall(fn, repeat: int) -> float:
    """Shortest of ``repeat`` runs (the least disturbed by other load on the machine)."""
    return min(fn() for _ in range(repeat))


def full_stack(repeat: int, duration_s: float) -> None:
    sys.path.insert(0, str(ROOT))
    from ifoadrc_core.presets import section6_scenario
    from ifoadrc_core.simulation import simulate

    print(f"\n1) full stack, in-process: 0 -> 1000 r/min step, {duration_s:g} s of motor time "
          f"(best of {repeat}; objects built outside the timing, build time shown)")
    print(f"   {'speed loop':<10} {'estimates':<9} {'build (s)':>9} {'run (s)':>8} {'cpu (s)':>8} "
          f"{'real-time factor':>17} {'us/tick':>8} {'former Python engine (s)':>25} {'speed-up':>9}")
    from ifoadrc_core.controllers import ADRCController

    def best_run(sc, engine: str = "auto") -> tuple[float, float, float]:
        walls, cpus, builds = [], [], []
        for _ in range(repeat):
            t0 = time.perf_counter()
            plant, ctrl = sc.build()
            builds.append(time.perf_counter() - t0)
            t0, c0 = time.perf_counter(), time.process_time()
            simulate(plant, ctrl, sc.speed_ref_rpm, sc.duration_s, engine=engine)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
        return min(walls), min(cpus), min(builds)

    target = None
    for alg in ("io", "fo", "ifo"):
        for est in (False, True):
            sc = section6_scenario(alg, duration_s=duration_s).with_(log_estimates=est)
            ticks = int(round(duration_s / sc.servo.ts_s))
            wall, cpu, build = best_run(sc)
            # the same run on the former Python engine: the Python loop of _engine (engine="python")
            # with the former pure-Python kernel of the speed loop (controllers/_reference)
            former = sc.with_(speed_controller_factory=lambda cfg=sc.servo.speed_loop: ADRCController(cfg, engine="auto"))
            wall_py = best_run(former, engine="python")[0]
            if (alg, est) == ("ifo", True):
                target = wall_py / wall
            print(f"   {alg + '-adrc':<10} {'logged' if est else 'off':<9} {build:9.3f} "
                  f"{wall:8.3f} {cpu:8.3f} {duration_s / wall:16.2f}x {wall / ticks * 1e6:8.2f} "
                  f"{wall_py:25.3f} {wall_py / wall:8.2f}x")
    print(f"   target: IFO-ADRC, estimates logged, >= 10x the Python engine: "
          f"{'met' if target >= 10.0 else 'NOT met'} ({target:.2f}x; compiled loop: simulation/_compiled_engine)")


def parts(repeat: int) -> None:
    import timeit

    sys.path.insert(0, str(ROOT))
    from ifoadrc_core.plants import PMSM, VoltageCommand
    from ifoadrc_core.controllers import SpeedServo
    from ifoadrc_core.presets import section6_servo_config

    plant = PMSM()
    cmd = VoltageCommand(20.0, 80.0)
    n = 20000
    us = min(timeit.repeat(lambda: plant.step(cmd), number=n, repeat=repeat)) / n * 1e6
    print("\n2) per-part cost (best of", repeat, "x", n, "calls)")
    print(f"   plant.step (ETD2, 16 kHz)              {us:6.2f} us")
    us = min(timeit.repeat(plant.measure, number=n, repeat=repeat)) / n * 1e6
    print(f"   plant.measure                          {us:6.2f} us")
    for alg in ("io", "ifo"):
        servo = SpeedServo(section6_servo_config(alg))
        m = plant.measure()
        us = min(timeit.repeat(lambda: servo.step(m, 500.0), number=n, repeat=repeat)) / n * 1e6
        print(f"   servo.step, {alg}-adrc (mean of 2 ticks)   {us:6.2f} us")


def batch(repeat: int, count: int, duration_s: float) -> None:
    sys.path.insert(0, str(ROOT))
    from ifoadrc_core.plants import MOTOR_60ST_M00630C
    from ifoadrc_core.presets import section6_scenario
    from ifoadrc_core.simulation import run_batch

    scs = [section6_scenario(("io", "fo", "ifo")[i % 3], gain_scale=(0.6, 1.0, 1.4)[(i // 3) % 3],
                             duration_s=duration_s, plant_motor=MOTOR_60ST_M00630C.scaled(j_kg_m2=0.5 + i / count))
           .with_(log_estimates=False) for i in range(count)]
    ticks = sum(int(round(s.duration_s / s.servo.ts_s)) for s in scs)
    print(f"\n3) batch: {count} scenarios (IO/FO/IFO x K x J) of {duration_s:g} s each (best of {repeat}, "
          f"including building the objects)")
    for label, kw in (("loop, 1 process", dict(processes=1)), ("loop, 2 processes", dict(processes=2)),
                      ("vectorized (numpy)", dict(vectorize=True))):
        def once() -> float:
            t0 = time.perf_counter()
            run_batch(scs, **kw)
            return time.perf_counter() - t0
        wall = best_wall(once, repeat)
        print(f"   {label:<20} {wall:6.2f} s, {count / wall:6.2f} scenarios/s, {ticks / wall / 1e3:7.1f} k "
              f"scenario-ticks/s, {count * duration_s / wall:5.2f} motor-s/s")


def _section6_batch_scenarios(indices) -> list:
    """Scenario i of the Section VI robustness batch: algorithm, gain scale, observer bandwidth
    and inertia from i (a 3 x 8 x 7 x 60 grid walked in order), 0 -> 1000 r/min, 0.6 s."""
    from ifoadrc_core.plants import MOTOR_60ST_M00630C
    from ifoadrc_core.presets import section6_scenario

    out = []
    for i in indices:
        alg = ("io", "fo", "ifo")[i % 3]
        k = 0.6 + 0.1 * ((i // 3) % 8)
        wo = 500.0 + 50.0 * ((i // 24) % 7)
        j = 0.5 + 2.5 * ((i // 168) % 60) / 59
        out.append(section6_scenario(alg, k, duration_s=0.6, omega_o_rad_s=wo,
                                     plant_motor=MOTOR_60ST_M00630C.scaled(j_kg_m2=j)).with_(log_estimates=False))
    return out


_BATCH: list = []  # the scenarios of section6_batch, made before the worker processes fork


def _section6_batch_part(bounds: tuple[int, int]) -> tuple[int, float]:
    """Run scenarios lo..hi-1 of ``_BATCH`` (a worker process): count and the sum of final speeds."""
    from ifoadrc_core.simulation import run_scenario

    lo, hi = bounds
    return hi - lo, sum(float(run_scenario(_BATCH[i]).speed_rpm[-1]) for i in range(lo, hi))


def section6_batch(count: int, sample: int) -> None:
    """A batch of ``count`` Section VI scenarios (gains, observer bandwidth,
    inertia) on both cores against the former Python engine (per-scenario Python loop with the
    pure-Python ADRC kernels, and the numpy-vectorized batch the sweeps used) on a sample. Rates
    include building the plant and controller objects, not making the ``Scenario`` records."""
    import multiprocessing as mp

    sys.path.insert(0, str(ROOT))
    from ifoadrc_core.controllers import ADRCController
    from ifoadrc_core.simulation import run_batch, run_scenario, simulate

    print(f"\n5) Section VI batch: {count} scenarios of 0.6 s (IO/FO/IFO x gain x omega_o x inertia), 0 -> 1000 r/min")
    t0 = time.perf_counter()
    _BATCH[:] = _section6_batch_scenarios(range(count))
    print(f"   making the {count} Scenario objects: {time.perf_counter() - t0:.1f} s (not in the rates below)")
    sample_scs = _BATCH[::max(1, count // sample)][:sample]
    run_scenario(sample_scs[0])  # load the kernels

    def rate(fn) -> float:
        t0 = time.perf_counter()
        fn()
        return len(sample_scs) / (time.perf_counter() - t0)

    def former(sc):
        sc = sc.with_(speed_controller_factory=lambda cfg=sc.servo.speed_loop: ADRCController(cfg, engine="auto"))
        plant, ctrl = sc.build()
        return simulate(plant, ctrl, sc.speed_ref_rpm, sc.duration_s, engine="python")

    r_py = rate(lambda: [former(sc) for sc in sample_scs])
    r_vec = rate(lambda: run_batch(sample_scs, vectorize=True))
    r_c1 = rate(lambda: [run_scenario(sc) for sc in sample_scs])
    print(f"   sample of {len(sample_scs)}, 1 process: former Python engine {r_py:7.1f} scenarios/s, "
          f"vectorized numpy batch {r_vec:7.1f}, compiled loop {r_c1:7.1f} ({r_c1 / r_py:.1f}x the Python engine)")
    ctx = mp.get_context("fork")  # the workers inherit _BATCH and the loaded kernels
    half = count // 2
    t0 = time.perf_counter()
    with ctx.Pool(2) as pool:
        done = pool.map(_section6_batch_part, [(0, half), (half, count)])
    wall = time.perf_counter() - t0
    n_done = sum(n for n, _ in done)
    r_c2 = n_done / wall
    print(f"   all {n_done}, compiled loop on 2 processes: {wall:6.1f} s, {r_c2:7.1f} scenarios/s "
          f"(mean final speed {sum(t for _, t in done) / n_done:.1f} r/min)")
    print(f"   target: >= 10x the Python engine's scenarios/s: {'met' if r_c2 >= 10 * r_py else 'NOT met'} "
          f"({r_c2 / r_py:.1f}x the 1-process Python engine, {r_c2 / (2 * r_py):.1f}x twice its rate; "
          f"{r_c2 / r_vec:.1f}x the vectorized batch)")


def side_by_side(duration_s: float, repeat: int) -> None:
    print(f"\n4) same PI cascade, 0 -> 1000 r/min, {duration_s:g} s of motor time, 62.5 us ticks (best of {repeat})")
    ours = min((ours_cascade_row(duration_s) for _ in range(repeat)), key=lambda r: r["wall_s"])
    gem = None
    try:
        import gym_electric_motor  # noqa: F401
        gem = min((gem_row(duration_s) for _ in range(repeat)), key=lambda r: r["wall_s"])
        where = "in-process"
    except ImportError:
        py = os.environ.get("IFOADRC_BENCH_GEM_PYTHON")
        if py:
            runs = []
            for _ in range(repeat):
                out = subprocess.run([py, __file__, "--gem-row", str(duration_s)], capture_output=True, text=True)
                if out.returncode != 0:
                    print(f"   gym-electric-motor row failed in {py}: {out.stderr.strip().splitlines()[-1:]}")
                    break
                runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
            if runs:
                gem = min(runs, key=lambda r: r["wall_s"])
                where = f"via {py}"
        else:
            print("   gym-electric-motor is not installed (benchmark-only dependency gym-electric-motor==3.0.3);"
                  " set IFOADRC_BENCH_GEM_PYTHON to an interpreter that has it; row skipped")
    per_s = ours["wall_s"] / duration_s
    print(f"   ifoadrc PMSM (ETD2)               {per_s:8.3f} s per motor-second "
          f"({ours['wall_s'] / ours['ticks'] * 1e6:6.1f} us/tick), final {ours['final_speed_rpm']:.1f} r/min")
    if gem is not None:
        gper = gem["wall_s"] / duration_s
        print(f"   gym-electric-motor 3.0.3 (Euler)  {gper:8.3f} s per motor-second "
              f"({gem['wall_s'] / gem['ticks'] * 1e6:6.1f} us/tick), final {gem['final_speed_rpm']:.1f} r/min "
              f"[{where}]")
        print(f"   ratio gym-electric-motor / ifoadrc: {gper / per_s:.1f}x")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--gem-row", type=float, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.gem_row is not None:
        print(json.dumps(gem_row(args.gem_row)))
        return 0
    rep = 1 if args.quick else args.repeat
    dur = 0.25 if args.quick else 1.0
    print(f"bench_simulation: python {sys.version.split()[0]}, {os.cpu_count()} cores")
    full_stack(rep, dur)
    parts(rep)
    batch(rep, 12 if args.quick else 48, 0.25)
    side_by_side(0.25 if args.quick else 0.5, rep)
    section6_batch(600 if args.quick else 10000, 30 if args.quick else 60)
    return 0


if __name__ == "__main__":
    sys.exit(main())

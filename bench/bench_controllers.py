"""Benchmark of the ADRC controllers: median microseconds per controller step for
IO-, FO- and IFO-ADRC (Section V configuration, IRID order 7, 8 kHz) and scenario-steps per second
of a batch of 1000 scenarios with different gains, each against baselines timed in the same run.
Prints a Markdown table.

    .venv/bin/python bench/bench_controllers.py            # full (about a minute)
    .venv/bin/python bench/bench_controllers.py --quick    # smaller repeats
    .venv/bin/python bench/bench_controllers.py --batch-only --batch-threads 1   # the batch on one thread

Baselines: the former pure-Python engine (``ADRCController(cfg, engine="auto")``: generated float
code for K <= 8, the fused numpy product above; ``controllers/_reference``), naive numpy stepping,
pyadrc 0.6.1's ``StateSpace`` (IO only) and, for the batch, ``BatchADRC`` + ``BatchLTIPlant``.

Targets: IFO-ADRC step <= 0.5x the Python engine's time; IO-ADRC step >= 5x
faster than pyadrc's StateSpace; compiled batch closed loop (the structured kernel of
``run_lti_batch``) >= 3x the BatchADRC closed loop (scenario-steps/s, both cores).
"""
from __future__ import annotations

import argparse
import gc
import os
import statistics
import sys
import time
from pathlib import Path

# OpenBLAS worker threads spin for 2^28 cycles (~0.1 s) after each of BatchADRC's products before
# they sleep, so in this one process they took one of the two cores from the compiled batch timed
# next (two threads then ran slower than one: IO 1.8-2.7x vs 3.8x). 2^4 cycles: they sleep at once.
# Set before numpy loads OpenBLAS; BatchADRC's own figures do not change beyond run-to-run noise.
os.environ.setdefault("OPENBLAS_THREAD_TIMEOUT", "4")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from ifoadrc_core.controllers import ADRCConfig, ADRCController, BatchADRC, pd_gains  # noqa: E402
from ifoadrc_core.controllers._adrc import _Realization  # noqa: E402
from ifoadrc_core.observers import ESOConfig  # noqa: E402
from ifoadrc_core.plants import BatchLTIPlant, LTIPlant, LTIPlantParams  # noqa: E402

TS = 1.0 / 8000.0
A_O, B0, WO, G = 26.08, 383.635, 700.0, 0.75


def config(kind: str, omega_o: float = WO, gain_scale: float = 1.0, engine_method: str = "irid") -> ADRCConfig:
    eso = ESOConfig(kind=kind, b0=B0, ts_s=TS, omega_o_rad_s=omega_o, gamma=None if kind == "io" else G,
                    method=engine_method, order=7)
    if kind == "io":
        kp, kd = pd_gains(1559.83 * gain_scale, 0.0199)
        return ADRCConfig(eso=eso, kp=kp, kd=kd)
    return ADRCConfig(eso=eso, kp=356.0 * gain_scale)


# ----------------------------------------------------------------------------- baselines (single)

class NaiveComposed:
    """The composed state space stepped the obvious way: u = c x + d e; x = A x + B e (allocating)."""

    def __init__(self, real: _Realization) -> None:
        self.A, self.B, self.c, self.d = real.A, real.B[:, :3], real.c_u, real.d_u[:2]
        self.x = np.zeros(real.K)

    def step(self, r: float, y: float) -> float:
        u = float(self.c @ self.x + self.d @ np.array([r, y]))
        self.x = self.A @ self.x + self.B @ np.array([r, y, u])
        return u


class PerFilter:
    """Every filter of the block diagram stepped on its own (numpy per block); the feedthrough loops
    solved each sample with the precomputed loop inverse (the structure before composition)."""

    def __init__(self, real: _Realization) -> None:
        so, sc = real.open, real.closed
        self.blocks = [tuple(np.array(m) for m in b) for b in so.blocks]
        self.xs = [np.zeros(b[0].shape[0]) for b in self.blocks]
        self.Kx, self.Ke, _, _ = so.gains()
        _, _, px, pe = sc.gains()
        self.px, self.pe = px[0, :so.Cb.shape[0]], pe[0, :2]

    def step(self, r: float, y: float) -> float:
        xo = np.concatenate([b[2] @ x for b, x in zip(self.blocks, self.xs)])
        u = float(self.px @ xo + self.pe @ np.array([r, y]))
        v = self.Kx @ xo + self.Ke[:, :3] @ np.array([r, y, u])
        new, iv = [], 0
        for b, x in zip(self.blocks, self.xs):
            kv = b[1].shape[1]
            new.append(b[0] @ x + b[1] @ v[iv:iv + kv])
            iv += kv
        self.xs = new
        return u


class PythonComposed:
    """The composed state space as generated straight-line pure-Python float code (any K)."""

    def __init__(self, real: _Realization) -> None:
        from ifoadrc_core.controllers._reference import _PythonKernel

        self.k = _PythonKernel(real.A, real.B, real.c_u, real.d_u, 1.0, -np.inf, np.inf, None)
        self.step = self.k.step


def pyadrc_step(cfg: ADRCConfig):
    """pyadrc 0.6.1 ``StateSpace`` (second order, the same b0, ts and observer bandwidth; closed-loop
    bandwidth from kp = w_cl^2) as ``step(r, y) -> u`` (the previous u fed back, as pyadrc expects)."""
    import pyadrc

    adrc = pyadrc.StateSpace(order=2, delta=cfg.ts_s, b0=cfg.eso.b0, w_cl=float(np.sqrt(cfg.kp)),
                             k_eso=cfg.eso.omega_o_rad_s / np.sqrt(cfg.kp))
    last = [0.0]

    def step(r: float, y: float) -> float:
        last[0] = adrc(y, last[0], r)
        return last[0]

    return step


def closed_loop_y(cfg: ADRCConfig, n: int) -> list[float]:
    """Measurements of a closed-loop unit-step run (Section V plant, step disturbance at half time):
    replaying them into a fresh controller reproduces that run, so every timed step is realistic
    (bounded signals; an open-loop drive lets the integrators overflow, and inf/nan is slow)."""
    from ifoadrc_core.presets import section5_plant

    ctrl = ADRCController(cfg)
    plant = section5_plant(TS)
    ys = []
    for k in range(n):
        y = plant.output
        ys.append(y)
        plant.step(ctrl.step(1.0, y), 0.2 * B0 if k >= n // 2 else 0.0)
    return ys


def time_per_call(step, ys: list[float], n_block: int) -> float:
    """Median over consecutive blocks of n_block samples of the mean time per call step(1.0, y), us
    (the best block is kept in ``time_per_call.best``)."""
    out = []
    gc.disable()
    try:
        for i in range(0, len(ys) - n_block + 1, n_block):
            block = ys[i:i + n_block]
            t0 = time.perf_counter()
            for y in block:
                step(1.0, y)
            out.append((time.perf_counter() - t0) / n_block * 1e6)
    finally:
        gc.enable()
    time_per_call.best = min(out)
    return statistics.median(out)


# ----------------------------------------------------------------------------- batch

def batch_closed_loop(bat: BatchADRC, plants: BatchLTIPlant, n_steps: int, block: int):
    """Closed-loop batch run; returns (controller-only, closed-loop) median (best) scenario-steps/s over blocks."""
    S = bat.S
    r = np.ones(S)
    ctrl_rates, loop_rates = [], []
    gc.disable()
    try:
        for _ in range(0, n_steps, block):
            t_ctrl = 0.0
            t0 = time.perf_counter()
            for _ in range(block):
                y = plants.output
                t1 = time.perf_counter()
                u = bat.step(r, y)
                t_ctrl += time.perf_counter() - t1
                plants.step(u)
            loop_rates.append(S * block / (time.perf_counter() - t0))
            ctrl_rates.append(S * block / t_ctrl)
    finally:
        gc.enable()
    return (statistics.median(ctrl_rates), max(ctrl_rates)), (statistics.median(loop_rates), max(loop_rates))


def compiled_batch_rate(cfgs, params, n_steps: int, block: int, kernel: str,
                        threads: int | None = None) -> tuple[float, float]:
    """Scenario-steps/s of the compiled closed loop on all cores (``run_lti_batch``'s kernels,
    ``kernel`` "structured" or "dense"): median (best) over blocks of ``block`` samples of one
    n_steps run, each block a call that continues the scenarios' state (as ``batch_closed_loop``
    times blocks); after one warm-up run that compiles or loads the kernel, packing excluded."""
    from ifoadrc_core.simulation import _compiled_batch as cb

    cb.run_lti_batch(cfgs[:2], params[:2], 10, kernel=kernel)
    S = len(cfgs)
    if kernel == "dense":
        cbufs = cb._stack([ADRCController(c)._kernel.buf for c in cfgs])
        pbufs = cb._stack([LTIPlant(p)._buf for p in params])
        b = np.array([p.b for p in params])
    else:
        groups = cb.pack_lanes(cfgs, params, threads=threads)
    r, d = np.ones(block), np.zeros((S, block))
    out = []
    for _ in range(0, n_steps, block):
        Y, U = np.zeros((S, block)), np.zeros((S, block))
        t0 = time.perf_counter()
        if kernel == "dense":
            cb.run_loop(cbufs, pbufs, b, r, d, Y, U, threads)
        else:
            cb.run_lanes(groups, r, d, Y, U, threads)
        out.append(S * block / (time.perf_counter() - t0))
    return statistics.median(out), max(out)


def replay_rate(step_fn, Y: np.ndarray, block: int) -> float:
    """Median scenario-steps/s of step_fn(r, Y[k]) over blocks of the recorded measurements."""
    S = Y.shape[1]
    r = np.ones(S)
    out = []
    gc.disable()
    try:
        for i in range(0, Y.shape[0] - block + 1, block):
            t0 = time.perf_counter()
            for k in range(i, i + block):
                step_fn(r, Y[k])
            out.append(S * block / (time.perf_counter() - t0))
    finally:
        gc.enable()
    return statistics.median(out), max(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer samples")
    ap.add_argument("--scenarios", type=int, default=1000)
    ap.add_argument("--kinds", default="io,fo,ifo", help="comma-separated algorithms (default io,fo,ifo)")
    ap.add_argument("--batch-only", action="store_true", help="only the batch table (skip the single steps)")
    ap.add_argument("--batch-threads", type=int, default=None,
                    help="threads of the compiled batch (default: one per CPU)")
    args = ap.parse_args(argv)
    n_block = 100
    n_samples = 8000 if args.quick else 24000
    import os

    print(f"# bench_controllers  (numpy {np.__version__}, Python {sys.version.split()[0]}, {os.cpu_count()} CPUs, "
          f"load average at start {os.getloadavg()[0]:.2f})\n")
    kinds = [k.strip() for k in args.kinds.split(",")]
    if not args.batch_only:
        print("## Single controller step (Section V, IRID order 7, 8 kHz), median us per step\n")
        print(f"Replay of the measurements of a closed-loop step run ({n_samples} samples, blocks of {n_block}).\n")
        print("| algorithm | states | compiled (ours) | Python engine (former) | compiled / Python | "
              "naive composed numpy | per-filter stepping | pure-Python composed | pyadrc StateSpace | "
              "pyadrc / compiled |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        single = {}
        for kind in kinds:
            cfg = config(kind)
            ys = closed_loop_y(cfg, n_samples)
            ctrl = ADRCController(cfg)
            real = ctrl._real
            former = ADRCController(cfg, engine="auto")
            # the former engine's per-instance step (the generated closure ADRCController.step was bound to)
            former_step = former._kernel.step
            third = ys[:n_samples // 3]
            t_ours = time_per_call(ctrl.step, ys, n_block)
            best = time_per_call.best
            t_former = time_per_call(former_step, ys, n_block)
            t_naive = time_per_call(NaiveComposed(real).step, third, n_block)
            t_filt = time_per_call(PerFilter(real).step, third, n_block)
            t_py = time_per_call(PythonComposed(real).step, third, n_block)
            t_pyadrc = time_per_call(pyadrc_step(cfg), third, n_block) if kind == "io" else float("nan")
            single[kind] = (t_ours, t_former, t_pyadrc)
            print(f"| {kind.upper()}-ADRC | {real.K} | {t_ours:.2f} (best {best:.2f}) | "
                  f"{t_former:.2f} ({former.engine}) | "
                  f"{t_ours / t_former:.2f}x | {t_naive:.2f} | {t_filt:.2f} | {t_py:.2f} | "
                  + (f"{t_pyadrc:.2f} | {t_pyadrc / t_ours:.1f}x |" if kind == "io" else "- | - |"))
        if "ifo" in single:
            t_ours, t_former, _ = single["ifo"]
            met = "met" if t_ours <= 0.5 * t_former else "NOT met"
            print(f"\nIFO-ADRC step target <= 0.5x the Python engine: {met} "
                  f"({t_ours / t_former:.2f}x: {t_ours:.2f} vs {t_former:.2f} us)")
        if "io" in single:
            t_ours, _, t_pyadrc = single["io"]
            met = "met" if t_pyadrc >= 5 * t_ours else "NOT met"
            print(f"IO-ADRC step target >= 5x faster than pyadrc StateSpace: {met} "
                  f"({t_pyadrc / t_ours:.1f}x: {t_ours:.2f} vs {t_pyadrc:.2f} us)\n")

    S = args.scenarios
    rng = np.random.default_rng(0)
    n_steps, block = (100, 10) if args.quick else (400, 20)
    n_comp = 10 * n_steps  # the structured kernel: 10x the samples in blocks of 10x the size (ms each)
    print(f"## Batch of {S} scenarios with different gains (omega_o in [400, 1000] rad/s, gains x [0.8, 1.2]) "
          f"and plants (a_o x [0.5, 2], b x [0.8, 1]: the IFO loop is unstable for b > 1.063 b0), "
          f"scenario-steps/s\n")
    print(f"Closed-loop unit step, {n_steps} samples in blocks of {block}: median (best) block; the per-scenario "
          f"loop and the dense engine replay the recorded measurements; the compiled loops run on "
          f"{args.batch_threads or os.cpu_count()} threads in blocks of {10 * block} samples (the structured one "
          f"{n_comp} samples).\n")
    print("| algorithm | BatchADRC (auto): controller | closed loop incl. BatchLTIPlant | dense engine | "
          "per-scenario loop (100 ADRCController) | compiled dense (O(K^2)) | compiled structured (run_lti_batch) | "
          "structured / BatchADRC closed loop |")
    print("|---|---|---|---|---|---|---|---|")
    rates = {}
    for kind in kinds:
        cfgs = [config(kind, omega_o=rng.uniform(400.0, 1000.0), gain_scale=rng.uniform(0.8, 1.2))
                for _ in range(S)]
        params = [LTIPlantParams(a=(0.0, A_O * rng.uniform(0.5, 2.0)), b=B0 * rng.uniform(0.8, 1.0), ts_s=TS)
                  for _ in range(S)]
        bat = BatchADRC(cfgs)
        plants = BatchLTIPlant(params)
        Y = np.zeros((n_steps, S))
        for k in range(n_steps):  # record the measurements (also warms up)
            Y[k] = plants.output
            plants.step(bat.step(np.ones(S), Y[k]))
        bat.reset()
        plants.reset()
        r_ctrl, r_loop = batch_closed_loop(bat, plants, n_steps, block)
        dense = BatchADRC(cfgs, engine="dense")
        r_dense = replay_rate(dense.step, Y[:max(n_steps // 4, block)], block)
        ctrls = [ADRCController(c) for c in cfgs[:100]]
        Ys = Y[:, :100]

        def loop(r, y, ctrls=ctrls):
            return [c.step(1.0, yi) for c, yi in zip(ctrls, y.tolist())]

        r_loop_sc = replay_rate(loop, Ys, block)
        r_cdense = compiled_batch_rate(cfgs, params, n_steps, 10 * block, "dense", args.batch_threads)
        r_comp = compiled_batch_rate(cfgs, params, n_comp, 10 * block, "structured", args.batch_threads)
        rates[kind] = (r_loop[0], r_comp[0])
        f = lambda m: f"{m[0]:.3g} ({m[1]:.3g})"  # noqa: E731
        print(f"| {kind.upper()}-ADRC | {f(r_ctrl)} | {f(r_loop)} | {f(r_dense)} | {f(r_loop_sc)} | {f(r_cdense)} | "
              f"{f(r_comp)} | {r_comp[0] / r_loop[0]:.1f}x |")
    print(f"\nload average at the end {__import__('os').getloadavg()[0]:.2f} (other processes share the CPUs: "
          f"compare the columns of one run, not runs)")
    ok = all(c >= 3.0 * b for b, c in rates.values())
    print(f"\nbatch target: compiled structured closed loop >= 3x the BatchADRC closed loop (median blocks): "
          f"{'met' if ok else 'NOT met'} ("
          + ", ".join(f"{k.upper()} {c / b:.1f}x" for k, (b, c) in rates.items()) + ")")
    return 0


if __name__ == "__main__":
    sys.exit(main())

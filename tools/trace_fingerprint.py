#!/usr/bin/env python3
"""Fingerprints (SHA-256 of the raw float64 bytes) of the traces of a fixed scenario set.

Used to check that a change which should not change behaviour (a restructuring, a faster
implementation of the same arithmetic) leaves every trace bit-identical::

    .venv/bin/python tools/trace_fingerprint.py --out before.json      # on the old commit
    .venv/bin/python tools/trace_fingerprint.py --out after.json       # on the new commit
    .venv/bin/python tools/trace_fingerprint.py --compare before.json after.json

Scenarios: the Section VI servo (IO/FO/IFO-ADRC, K = 0.6/1.0/1.4, 0 -> 1000 r/min; the
integral realization, the ideal current loop), the PMSM with a load step and parameter changes of
plant and controller (gain, observer bandwidth, algorithm switch), the Section V LTI loop, and
with ``--stack`` the ROS stack in lockstep (two runs of the Section VI protocol through
``ifoadrc experiment``: the decoded bag columns).
"""
from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from ifoadrc_core import simulation as S
from ifoadrc_core.bags import open_bag
from ifoadrc_core.controllers import ADRCConfig, ADRCServo, pd_gains
from ifoadrc_core.observers import ESOConfig
from ifoadrc_core.plants import MOTOR_60ST_M00630C as MOTOR
from ifoadrc_core.plants import LTIPlant, LTIPlantParams, LTIPlantTick
from ifoadrc_core.presets import PAPER_SECTION6_OBSERVER, section6_scenario, section6_servo_config
from ifoadrc_core.simulation import ScheduledChange

INERTIA = "j_kg_m2"


def _digest(columns: dict[str, np.ndarray]) -> dict[str, str]:
    out = {}
    for name in sorted(columns):
        a = np.ascontiguousarray(np.asarray(columns[name], dtype=np.float64))
        out[name] = hashlib.sha256(a.tobytes()).hexdigest()[:20] + f":{a.size}"
    return out


def _trace(tr) -> dict[str, str]:
    return _digest({"t_s": tr.t_s, **{c: tr[c] for c in tr.columns}})


#: every trace is pinned to an explicit configuration (the paper's IRID-5 observer), not to the
#: defaults, so that a change of the defaults does not change the fingerprints
PAPER6 = PAPER_SECTION6_OBSERVER
IRID5 = {k: v for k, v in PAPER6.items() if k != "realization"}


def pmsm_scenarios() -> dict[str, dict[str, str]]:
    res: dict[str, dict[str, str]] = {}
    for alg in ("io", "fo", "ifo"):
        for k in (0.6, 1.0, 1.4):
            res[f"section6/{alg}/K{k}"] = _trace(S.run_scenario(section6_scenario(alg, k, duration_s=0.3, **PAPER6)))
        res[f"section6-integral/{alg}"] = _trace(S.run_scenario(
            section6_scenario(alg, 1.0, duration_s=0.2, **(PAPER6 if alg == "io" else {**IRID5, "realization": "integral"}))))
        res[f"section6-ideal-cl/{alg}"] = _trace(S.run_scenario(
            section6_scenario(alg, 1.0, duration_s=0.2, ideal_current_loop=True, **PAPER6)))
        changes = (
            ScheduledChange(0.15, "controller", {"omega_o_rad_s": 600.0}),
            ScheduledChange(0.25, "plant", {INERTIA: 2.0 * getattr(MOTOR, INERTIA)}),
        )
        sc = S.Scenario(servo=section6_servo_config(alg, 1.0, **PAPER6), duration_s=0.35,
                        speed_ref_rpm=S.Step(0.0, 0.0, 1000.0),
                        load_torque_N_m=S.Step(0.2, 0.0, 0.3), changes=changes, name=f"load+changes {alg}")
        res[f"pmsm-load-changes/{alg}"] = _trace(S.run_scenario(sc))
    # bumpless algorithm switch during a run
    sc = S.Scenario(servo=section6_servo_config("ifo", 1.0, **PAPER6), duration_s=0.3,
                    changes=(ScheduledChange(0.12, "controller", {"kind": "fo"}),), name="switch ifo->fo")
    res["pmsm-switch/ifo-fo"] = _trace(S.run_scenario(sc))
    return res


def section5_scenarios() -> dict[str, dict[str, str]]:
    res = {}
    for alg in ("io", "fo", "ifo"):
        for k in (0.8, 1.0, 1.2):
            ts = 1.0 / 8000.0
            plant = LTIPlantTick(LTIPlant(LTIPlantParams(a=(0.0, 26.08), b=383.635, ts_s=ts)))
            eso = ESOConfig(kind=alg, b0=383.635, ts_s=ts, omega_o_rad_s=700.0,
                            gamma=None if alg == "io" else 0.75, plant_order=2, method="irid", order=7,
                            fractional_options=(), realization="faithful")
            kp, kd = pd_gains(k * 1559.83, 0.0199) if alg == "io" else (k * 356.0, ())
            servo = ADRCServo(ADRCConfig(eso=eso, kp=kp, kd=kd))
            plant.reset(), servo.reset()
            res[f"section5/{alg}/K{k}"] = _trace(S.simulate(plant, servo, 1.0, 0.5))
    return res


def stack_runs(python: str) -> dict[str, dict[str, str]]:
    """Two lockstep runs of the Section VI protocol on the ROS stack, decoded from the bags."""
    res: dict[str, dict[str, str]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        proto = Path(tmp) / "p.yaml"
        text = Path("config/experiment_section6.yaml").read_text()
        text = text.replace("duration_s: 0.61", "duration_s: 0.31").replace(
            "steps: []", "steps: [{t_s: 0.2, value: 0.3}]").replace(
            "  preset: accurate", "  preset: paper")
        text = text.split("\ncompare:", 1)[0] + "\n"  # no comparison columns (they need a load-free step)
        proto.write_text(text)
        out = Path(tmp) / "out"
        cmd = [python, "-m", "ifoadrc_ros.cli", "experiment", str(proto), "--out", str(out), "--force",
               "--no-figures", "--only", "_fo_K1.4", "--only", "ifo_K1.0"]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        for bag_dir in sorted(p.parent for p in out.rglob("metadata.yaml")):
            with open_bag(bag_dir) as bag:
                # the data topics (diagnostics, parameter events and snapshots carry wall-clock values)
                for topic in sorted(t for t in bag.topics if t in ("/clock", "/command", "/estimates", "/measurement")):
                    s = bag.series(topic)
                    cols = {k: v for k, v in s.fields.items() if v.dtype.kind in "fiu"}
                    # from 5 ms on (the first samples at rest may precede the recorder's subscription)
                    prefix = "clock" if topic == "/clock" else "header.stamp"
                    keep_t = s.stamp_ns(prefix) >= 5_000_000
                    cols = {k: v[keep_t] for k, v in cols.items()}
                    if topic == "/estimates":  # drop the controller's wall-clock timing columns
                        names = list(s.fields["name"][0])
                        keep = [i for i, n in enumerate(names) if n not in ("compute_us", "period_us")]
                        cols["position"] = cols["position"][:, keep]
                    res[f"stack/{bag_dir.name}{topic}"] = _digest(cols)
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", help="write the fingerprints to this JSON file")
    ap.add_argument("--stack", action="store_true", help="also run the ROS stack in lockstep")
    ap.add_argument("--compare", nargs=2, metavar=("A", "B"), help="compare two fingerprint files")
    args = ap.parse_args(argv)
    if args.compare:
        a, b = (json.loads(Path(p).read_text()) for p in args.compare)
        bad = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
        for k in bad:
            print(f"DIFFERS: {k}: {a.get(k)} != {b.get(k)}")
        print(f"{len(set(a) | set(b)) - len(bad)} equal, {len(bad)} differ")
        return 1 if bad else 0
    res = {**pmsm_scenarios(), **section5_scenarios()}
    if args.stack:
        res.update(stack_runs(sys.executable))
    text = json.dumps(res, indent=1, sort_keys=True)
    if args.out:
        Path(args.out).write_text(text + "\n")
    print(f"{len(res)} scenarios fingerprinted", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

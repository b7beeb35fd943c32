"""Linear discrete loops (controller linear_realization at 8 kHz + ZOH plant, no limits) by
state-space simulation: the pure discretization distance, Section VI (eq_45) and Section V.
Usage: lin.py 6|5  -> lin6.jsonl / lin5.jsonl"""
import json, sys, time
from dataclasses import replace
import numpy as np
from scipy import signal
from ifoadrc_core import analysis as A
from ifoadrc_core.controllers import ADRCController
from ifoadrc_core.metrics import step_metrics
from ifoadrc_core.reports._section5_config import Section5Config, controller_config
import common as C

sec = sys.argv[1]
if sec == "6":
    KS, T_END, TS = C.KS, 0.6, C.TS
    plant_b, plant_a = C.B, C.A_PLANT
    def ctrl(alg, K, method, order, real, opts):
        return C.adrc6(alg, K, method, order, real, opts)
    def loop(alg, K):
        return C.loop6(alg, K)
else:
    cfg5 = Section5Config()
    KS, T_END, TS = cfg5.gain_scales, 1.0, cfg5.ts_s
    plant_b, plant_a = cfg5.b, (0.0, cfg5.a_o)
    def ctrl(alg, K, method, order, real, opts):
        c = controller_config(replace(cfg5, order=order), alg, K, method, real)
        if opts and alg != "io":
            c = replace(c, eso=replace(c.eso, fractional_options=tuple(sorted(opts.items()))))
        return c
    def loop(alg, K):
        return cfg5.loop(alg, K)

pz = A.plant_ss_zoh(plant_b, plant_a, TS)


def simulate(c, alg, K):
    lin = ADRCController(c).linear_realization()
    cl = A.feedback_compose(lin, A.plant_with_disturbance_zoh(loop(alg, K), TS))
    Acl, Bcl, Ccl, Dcl = cl
    n = int(round(T_END / TS)) + 1
    _, y, _ = signal.dlsim((Acl, Bcl[:, :1], Ccl[:1], Dcl[:1, :1], TS), np.ones(n))
    t = np.arange(n) * TS
    m = step_metrics(t, y[:, 0], 1.0)
    ss = A.discrete_steady_state(lin, loop(alg, K), TS)
    st = A.discrete_loop_stability(lin, pz)
    return dict(overshoot_pct=m.overshoot_pct, settling_time_s=m.settling_time_s,
                settling_time_5pct_s=m.settling_time_5pct_s, rise_time_s=m.rise_time_s, peak=m.peak,
                steady_state_error=m.steady_state_error, ref_gain=ss.reference_gain,
                one_minus_y_over_r=ss.steady_state_error, dist_gain=ss.disturbance_gain,
                spectral_radius=st.spectral_radius, states=int(lin[0].shape[0]))

CONFIGS = []
import os
REDUCED = os.environ.get("R12RED") == "1"
for order in ((3, 5, 7, 9, 12) if REDUCED else range(3, 13)):
    for real in ("faithful", "integral"):
        CONFIGS += [("oustaloup", {"band": (1e-2, 1e4)}, order, real), ("oustaloup", {"band": (1e-3, 2e4)}, order, real),
                    ("irid", {"window": 200}, order, real), ("irid", {"window": 800}, order, real),
                    ("irid", {"window": 3200}, order, real)]
        if REDUCED:
            CONFIGS = [c for c in CONFIGS if not (c[0] == "irid" and c[1]["window"] == 800) and not (c[0] == "oustaloup" and c[1]["band"][0] == 1e-3)]
done = set()
if os.path.exists(f"lin{sec}.jsonl"):
    for l in open(f"lin{sec}.jsonl"):
        d = json.loads(l); done.add(json.dumps([d["alg"], d["K"], d.get("method"), d.get("opts"), d.get("order"), d.get("realization")]))
f = open(f"lin{sec}.jsonl", "a")
for K in (KS if not done else ()):
    d = dict(alg="io", K=K, **simulate(ctrl("io", K, "irid", 7, "faithful", None), "io", K))
    f.write(json.dumps(d, default=float) + "\n")
    print(d)
for method, opts, order, real in CONFIGS:
    for alg in ("fo", "ifo"):
        for K in KS:
            base = dict(alg=alg, K=K, method=method, opts=opts, order=order, realization=real)
            if json.dumps([alg, K, method, json.loads(json.dumps(opts)), order, real]) in done:
                continue
            try:
                d = dict(base, **simulate(ctrl(alg, K, method, order, real, opts), alg, K))
            except Exception as exc:
                d = dict(base, error=f"{type(exc).__name__}: {str(exc)[:200]}")
            f.write(json.dumps(d, default=float) + "\n"); f.flush()
print("done")

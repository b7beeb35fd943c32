"""Claim 4 (robustness): truth and discrete servo with the true inertia x0.5 / x2 (controller nominal), K = 1."""
import json, sys
from common import *
from ifoadrc_core.motors import speed_loop_plant
out = {"truth": {}, "servo": {}, "margins_u": {}}
for alg in ("io", "fo", "ifo"):
    m = A.loop_margins(loop6(alg, 1.0), at="u")
    out["margins_u"][alg] = dict(b_over_b0=[m.gain_margin_lower, m.gain_margin_upper], pm=m.phase_margin_deg, wc=m.omega_c_rad_s)
    print("continuous b/b0 range", alg, out["margins_u"][alg])
for name, fj in (("J x 0.5", 0.5), ("J x 2", 2.0)):
    num, den = speed_loop_plant(MOTOR_60ST_M00630C.scaled(j_kg_m2=fj))
    b, a = num[0], (den[2], den[1])
    for alg in ("io", "fo", "ifo"):
        lp = loop6(alg, 1.0, b=b, a=a)
        if alg == "ifo":
            from ifoadrc_core.reports._observers_study_loops import continuous_stability_b
            stable = bool(continuous_stability_b(lp).stable)
        else:
            mu = A.loop_margins(lp, at="u")
            stable = bool(mu.gain_margin_lower < 1.0 < mu.gain_margin_upper)
        if stable:
            t, y = A.step_response(lp, 0.6)
            mt = metrics(t, y)
        else:
            mt = {}
        out["truth"][f"{name}|{alg}"] = dict(mt, stable=stable, b_over_b0=b / B0)
        print("truth", name, alg, f"b/b0={b / B0:.3f}", {k: v for k, v in mt.items()}, "stable", stable, flush=True)
CFGS = {"IRID-5 faithful (paper)": ("irid", 5, "faithful", {}), "IRID-5 integral": ("irid", 5, "integral", {})}
for extra in sys.argv[1:]:
    meth, N, real, lo, hi = extra.split(",")
    CFGS[f"{meth}-{N} [{lo},{hi}] {real}"] = (meth, int(N), real, {"band": (float(lo), float(hi))})
for cname, (meth, N, real, opts) in CFGS.items():
    for name, fj in (("nominal", 1.0), ("J x 0.5", 0.5), ("J x 2", 2.0)):
        for alg in ("io", "fo", "ifo"):
            if alg == "io" and cname != "IRID-5 faithful (paper)":
                continue
            c = adrc6(alg, 1.0, meth, N, real, opts)
            tr = run6(c, alg, 1.0, plant_motor=MOTOR_60ST_M00630C.scaled(j_kg_m2=fj))
            d = trace_metrics(tr)
            num, den = speed_loop_plant(MOTOR_60ST_M00630C.scaled(j_kg_m2=fj))
            from ifoadrc_core.controllers import ADRCController
            lin = ADRCController(c).linear_realization()
            d["spectral_radius_lin"] = A.discrete_loop_stability(lin, A.plant_ss_zoh(num[0], (den[2], den[1]), TS)).spectral_radius
            out["servo"][f"{cname}|{name}|{alg}"] = d
            print("servo", cname, name, alg, f"os {d['overshoot_pct']:.2f} ts {d['settling_time_s']} sse {d['steady_state_error']:.4f} rho {d['spectral_radius_lin']:.6f}", flush=True)
json.dump(out, open("robust6.json", "w"), indent=1, default=float)

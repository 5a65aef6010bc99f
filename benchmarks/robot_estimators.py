"""The robot loop's must-show numbers: 'exact' (exact deadbeat + exact predictor) on the
thesis robot plant (TD-SLIP, 1 kHz encoders, 0.2 mm per count, 0.2 mm noise, no mismatch)
with the estimators newton (3.8), rls and ekf, over seeded runs.

Per run, averaged over strides 30-60: SSE_a (%, the *true* apex against the goal), SSE_k,
SSE_d (%); the stride-to-stride jitter of p_hat (standard deviation of its differences);
for rls/ekf whether the 95 % interval of the last stride covers the true k and d.
Then the leg-mass cases: leg mass 10 % of m in the plant only, and in plant and predictor.

    python benchmarks/robot_estimators.py [--runs 10]
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from tqdm import tqdm

import slipcas
from slipcas.control import AdaptiveController, simulate
from slipcas.control.plants import RobotPlant

GOAL = np.array([0.3, 1.5])


def run(est, seed, p_true, p0, m_leg_plant=0.0, m_leg_pred=0.0, strides=61):
    pred_model = slipcas.TdSlip(m_leg=m_leg_pred)
    ctl = AdaptiveController(pred_model, p0, predictor="exact", deadbeat="exact", estimator=est)
    plant = RobotPlant(slipcas.TdSlip(), p_true, m_leg=m_leg_plant, seed=seed, tau_max=np.inf)
    res = simulate(ctl, plant, GOAL, goals=GOAL, strides=strides)
    if res.status != "ok":
        return None
    ph = res.p_hat[30:61]
    Xt = np.array(plant.X_true)[31:62]
    out = dict(
        sse_a=float(np.mean(100 * np.linalg.norm(Xt - GOAL, axis=1) / np.linalg.norm(GOAL))),
        sse_k=float(np.mean(100 * np.abs(ph[:, 0] - p_true[0]) / p_true[0])),
        sse_d=float(np.mean(100 * np.abs(ph[:, 1] - p_true[1]) / p_true[1])),
        jit_k=float(np.std(np.diff(ph[:, 0]))), jit_d=float(np.std(np.diff(ph[:, 1]))))
    sd = np.sqrt(np.diag(res.p_cov[-1]))
    if np.all(np.isfinite(sd)):
        out["cover"] = bool(np.all(np.abs(res.p_hat[-1] - p_true) <= 1.96 * sd))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10, help="seeded runs per estimator")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    cases = []
    for i in range(args.runs):  # true parameters in Table 3.3's range, start 10 % off
        p_true = np.array([rng.uniform(4200, 5400), rng.uniform(3, 15)])
        cases.append((i, p_true, p_true * rng.choice([0.9, 1.1], 2)))
    t0 = time.time()
    for label, mp, mq in (("no mismatch", 0.0, 0.0), ("leg mass 10 % in plant only", 0.4, 0.0),
                          ("leg mass 10 % in plant and predictor", 0.4, 0.4)):
        print(f"\n== {label} ==")
        for est in ("newton", "rls", "ekf"):
            rows = [r for r in (run(est, s, pt, p0, mp, mq) for s, pt, p0 in tqdm(cases, desc=est, leave=False))
                    if r is not None]
            a = {k: np.array([r[k] for r in rows]) for k in rows[0]} if rows else {}
            cover = f", 95 % cover {100 * a['cover'].mean():.0f} %" if "cover" in a else ""
            print(f"{est:7s} runs ok {len(rows)}/{len(cases)}: SSE_a {a['sse_a'].mean():.4f} +- "
                  f"{a['sse_a'].std():.4f} %, SSE_k {a['sse_k'].mean():.4f} +- {a['sse_k'].std():.4f} %, "
                  f"SSE_d {a['sse_d'].mean():.4f} +- {a['sse_d'].std():.4f} %, jitter k {a['jit_k'].mean():.3f} "
                  f"N/m, d {a['jit_d'].mean():.4f} N s/m{cover}")
    print(f"\n{time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()

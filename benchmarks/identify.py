"""Time the full identification pipeline on 150 synthetic hop logs: Ipopt NLP vs scipy.

    python benchmarks/identify.py [--logs 150] [--seed 0]

Generates ``--logs`` drop experiments (thesis Table 4.2 values, m_leg = 0.3 kg, default
measurement chain) into a temporary directory (not timed), then times

- ours:  ``identify()`` = read CSV + filter/segment + two-stage weighted Ipopt NLP;
- scipy: the same reading, segmentation, initial guess and two-stage weighting, with
  ``scipy.optimize.least_squares(method="trf")`` (lsqcurvefit's algorithm) on the same
  residuals and exact Jacobian instead of Ipopt.

Prints both times, their ratio and the largest relative difference of the estimates.
Target: ours under 5 s for 150 logs.

    python benchmarks/identify.py --recovery 40

instead repeats, for three parameter sets, 40 independent experiments of 5 logs each and
prints the worst and mean recovery errors and how often the 95 % intervals cover the truth
(with and without bottom heights).
"""
from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from slipcas.identification import identify, synthesize_hop_log
from slipcas.identification.fit import build_problem

TRUTH = dict(k=2350.0, d=6.09, m=2.58)
M_LEG, RHO0 = 0.3, 0.225


def scipy_pipeline(paths):
    prob = build_problem(paths, RHO0, M_LEG)
    x = prob.initial_guess()
    kw = dict(jac=prob.jacobian, method="trf", x_scale="jac", xtol=1e-15, ftol=1e-15,
              gtol=1e-15, bounds=(1e-6, np.inf))
    x = least_squares(prob.residuals, x, **kw).x
    prob.set_group_weights(x)
    return least_squares(prob.residuals, x, **kw).x


SETS = {"table42": (2350.0, 6.09, 2.58, 0.3), "stiff_heavy": (4800.0, 10.0, 4.0, 0.5),
        "soft_light": (1500.0, 3.0, 1.8, 0.25)}


def recovery(reps: int) -> None:
    from slipcas.identification.log_io import HopLog

    print(f"{'set':<12}{'strides':>8}  {'max |error| % (k, d, m)':<26}{'mean error %':<26}"
          f"{'95% coverage':<20}{'apex-only: median rel. s.e. %, coverage'}")
    for name, (k, d, m, ml) in SETS.items():
        truth = np.array([k, d, m])
        errs, cov, cov_a, rse_a, ns = [], [], [], [], []
        for rep in range(reps):
            logs = []
            for i in range(5):
                s = synthesize_hop_log(k=k, d=d, m=m, m_leg=ml, apex0=0.36 + 0.02 * i,
                                       seed=1000 * rep + i)
                logs.append(HopLog(path=f"mem{i}", t=s.t, z=s.z, rows=np.arange(s.t.size) + 2))
            r = identify(logs, rho0=RHO0, m_leg=ml)
            a = identify(logs, rho0=RHO0, m_leg=ml, use_bottom=False)
            ns.append(r.n_strides)
            errs.append((r.theta - truth) / truth * 100)
            cov.append((r.ci95[:, 0] <= truth) & (truth <= r.ci95[:, 1]))
            cov_a.append((a.ci95[:, 0] <= truth) & (truth <= a.ci95[:, 1]))
            rse_a.append(a.stderr / a.theta * 100)
        e = np.array(errs)
        fmt = lambda v, p: "(" + ", ".join(f"{x:.{p}f}" for x in v) + ")"  # noqa: E731
        print(f"{name:<12}{int(np.median(ns)):>8}  {fmt(np.abs(e).max(0), 2):<26}"
              f"{fmt(e.mean(0), 3):<26}{fmt(np.mean(cov, 0), 2):<20}"
              f"{fmt(np.median(rse_a, 0), 1)}, {fmt(np.mean(cov_a, 0), 2)}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--logs", type=int, default=150)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--recovery", type=int, default=0, metavar="N",
                    help="run the recovery study with N repetitions instead of the timing")
    args = ap.parse_args()
    if args.recovery:
        recovery(args.recovery)
        return
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        paths = [synthesize_hop_log(Path(tmp) / f"log{i:03d}.csv", m_leg=M_LEG, **TRUTH,
                                    apex0=0.34 + 0.1 * ((i * 7919) % 100) / 100,
                                    seed=args.seed * 10000 + i).path for i in range(args.logs)]
        print(f"generated {args.logs} logs in {time.perf_counter() - t0:.2f} s (not timed)")
        identify(paths[:2], rho0=RHO0, m_leg=M_LEG)  # warm-up: imports, small CasADi builds
        times = {"ours": [], "scipy": []}
        for _ in range(2):  # first round cold (builds the CasADi Functions), second warm
            t0 = time.perf_counter()
            res = identify(paths, rho0=RHO0, m_leg=M_LEG)
            times["ours"].append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            x_scipy = scipy_pipeline(paths)
            times["scipy"].append(time.perf_counter() - t0)
    truth = np.array([TRUTH["k"], TRUTH["d"], TRUTH["m"]])
    err = (res.theta - truth) / truth * 100
    print(f"{res.n_strides} strides from {res.n_logs} logs")
    (o_cold, o_warm), (s_cold, s_warm) = times["ours"], times["scipy"]
    print("times, s (cold = first call incl. building the CasADi Functions for this size; "
          "scipy's cold call already reuses the residual Functions ours built)")
    print(f"  ours  (read + segment + Ipopt NLP):          cold {o_cold:6.3f}  warm {o_warm:6.3f}"
          f"  (warm NLP {res.solver['nlp_time']:.3f} s, {res.solver['iterations']} Ipopt iterations)")
    print(f"  scipy (read + segment + least_squares trf):  cold {s_cold:6.3f}  warm {s_warm:6.3f}")
    print(f"  ratio scipy / ours (warm): {s_warm / o_warm:.2f}")
    t_ours = o_cold
    print(f"max relative difference of the estimates: "
          f"{np.max(np.abs(res.theta - x_scipy) / np.abs(x_scipy)):.2e}")
    print(f"estimates k={res.k:.1f} N/m, d={res.d:.4f} N s/m, m={res.m:.4f} kg; "
          f"errors vs truth {err[0]:+.2f} %, {err[1]:+.2f} %, {err[2]:+.2f} %")
    print(f"target (< 5 s for 150 logs): {'met' if t_ours < 5 else 'MISSED'}")


if __name__ == "__main__":
    main()

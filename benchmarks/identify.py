"""Time the identification pipeline end to end on 150 realistic drop-test logs: ours vs scipy.

    python benchmarks/identify.py [--logs 150] [--seed 0] [--source reference|synthetic]

Generates ``--logs`` CSV logs into a temporary folder (not timed).  ``reference``
(default): the independent solve_ivp generator of ``tests/hoplog_reference.py``, cycling
through its realistic cases (held then released, several drops with hand lifts, a
sensor glitch, ms/mm columns, encoder counts in us, 500 Hz with jitter and a gap,
resting at the end), each with the read options its file needs; ``synthetic``: the
package's ``synthesize_hop_log`` (thrown-up starts, 1 kHz).

Then times, per log as an engineer would call it, ``identify(path, rho0, m_leg,
**read_options)`` = read CSV + segment + two-stage weighted fit + intervals + checks,
with three solvers on the very same residual Functions and initial guesses:

- ``lm``     ours: bounded Levenberg-Marquardt on one CasADi call returning residuals
  and exact Jacobian (Gauss-Newton Hessian);
- ``scipy``  ``scipy.optimize.least_squares(method="trf")`` with the same residuals
  and exact Jacobian (separate calls), tolerances ``xtol=1e-10, ftol=1e-12, gtol=1e-10``;
- ``ipopt``  Ipopt with the exact Hessian (the previous default).

Each log goes through the three pipelines back to back, in ``--rounds`` rounds (the
first is cold: the first calls build the CasADi Functions and, on a fresh cache, compile
them); reported are the cold sums and, per log, the fastest of the later rounds, summed
(the machine is shared: this is the least disturbed time).  Prints times, the ratio scipy/ours, and the largest relative
difference of the estimates between the solvers.  Targets: 150 logs in <= 5 s, ours no
slower than scipy.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from slipcas.identification import identify, synthesize_hop_log

ROOT = Path(__file__).resolve().parents[1]
TRUTH = np.array([2350.0, 6.09, 2.58])
M_LEG, RHO0 = 0.3, 0.225


def make_logs(n: int, seed: int, source: str, folder: Path) -> list[tuple[str, dict]]:
    """``n`` (path, read_options) pairs."""
    out = []
    if source == "reference":
        sys.path.insert(0, str(ROOT / "tests"))
        from hoplog_reference import CASES, make_case

        for i in range(n):
            path, truth = make_case(CASES[i % len(CASES)], seed * 10000 + i, directory=folder)
            out.append((str(path), dict(truth.read_options)))
    else:
        for i in range(n):
            s = synthesize_hop_log(folder / f"log{i:03d}.csv", m_leg=M_LEG,
                                   apex0=0.34 + 0.1 * ((i * 7919) % 100) / 100,
                                   seed=seed * 10000 + i)
            out.append((s.path, {}))
    return out


SOLVERS = ("lm", "scipy", "ipopt")


def run_round(logs):
    """One round: every log through the three pipelines back to back (interleaved, so a
    change of machine load hits all three alike); per-solver times (s) per log."""
    t = {s: np.empty(len(logs)) for s in SOLVERS}
    res = {s: [] for s in SOLVERS}
    for i, (p, opts) in enumerate(logs):
        for s in SOLVERS:
            t0 = time.perf_counter()
            res[s].append(identify(p, rho0=RHO0, m_leg=M_LEG, solver=s, **opts))
            t[s][i] = time.perf_counter() - t0
    return t, res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--logs", type=int, default=150)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--source", choices=("reference", "synthetic"), default="reference")
    ap.add_argument("--rounds", type=int, default=3, help="timing rounds (first = cold)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        logs = make_logs(args.logs, args.seed, args.source, Path(tmp))
        print(f"generated {len(logs)} {args.source} logs in {time.perf_counter() - t0:.1f} s "
              f"(not timed)")
        identify(logs[0][0], rho0=RHO0, m_leg=M_LEG, **logs[0][1])  # imports, first builds
        rounds = [run_round(logs) for _ in range(args.rounds)]
    results = rounds[-1][1]
    cold = {s: rounds[0][0][s].sum() for s in SOLVERS}
    # per log the fastest of the later rounds, summed: the least disturbed time per log
    best = {s: np.min([r[0][s] for r in rounds[1:]] or [rounds[0][0][s]], axis=0).sum()
            for s in SOLVERS}
    ours = results["lm"]
    th = np.array([r.theta for r in ours])
    ok = np.array([r.identified for r in ours])
    n_str = sum(r.n_strides for r in ours)
    print(f"{n_str} strides from {len(ours)} logs; {ok.sum()} identified, "
          f"{(~ok).sum()} not identified")
    if ok.any():
        err = np.abs(th[ok] / TRUTH - 1) * 100
        print(f"identified logs: max |error| k {err[:, 0].max():.2f} %, d {err[:, 1].max():.2f} %, "
              f"m {err[:, 2].max():.2f} %")
    for solver in ("scipy", "ipopt"):
        other = np.array([r.theta for r in results[solver]])
        both = np.isfinite(other).all(1) & np.isfinite(th).all(1)
        diff = np.max(np.abs(other[both] - th[both]) / np.abs(th[both]))
        same = sum(a.identified == b.identified for a, b in zip(ours, results[solver]))
        print(f"  {solver}: max relative difference of the estimates vs ours {diff:.1e}; "
              f"same verdict on {same}/{len(ours)} logs")
    nlp = {s: sum(r.solver["nlp_time"] for r in results[s]) for s in results}
    status = {s: sorted({r.solver["status"] for r in results[s]}) for s in results}
    print(f"  solver statuses: {status}")
    print(f"times for all {len(ours)} logs, s (end to end: read + segment + fit + intervals + "
          f"checks); cold = first round; best = per log the fastest of rounds 2..{args.rounds}, "
          f"summed")
    for solver, label in (("lm", "ours  (bounded LM, one r+J call)"),
                          ("scipy", "scipy (least_squares trf)       "),
                          ("ipopt", "ipopt (exact Hessian)           ")):
        print(f"  {label}  cold {cold[solver]:6.3f}  best {best[solver]:6.3f}"
              f"   of which solver (last round) {nlp[solver]:.3f}")
    print(f"  ratio scipy / ours (best, end to end): {best['scipy'] / best['lm']:.2f};  "
          f"solver time only: {nlp['scipy'] / nlp['lm']:.2f}")
    print(f"target (<= 5 s for {len(ours)} logs, cold): {'met' if cold['lm'] <= 5 else 'MISSED'} "
          f"({cold['lm']:.2f} s)")


if __name__ == "__main__":
    main()

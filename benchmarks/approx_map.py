"""Benchmark: approximate analytic map (AAS) vs the exact map, same run, same machine.

For each model (SLIP, TD-SLIP) and each map, times

* one evaluation of ``X_next`` (a Python call of the Function restricted to that
  output; Python call overhead, a few microseconds, is included in both),
* one evaluation of ``X_next`` and its Jacobian with respect to ``p = [k, d]``
  (``model.map(kind).jacobian(("p",))``: CasADi AD on the inlined map; for the exact map
  this is differentiation through the rootfinders),
* 10,000 points through ``Function.map`` (serial), per point,

and prints the exact/AAS time ratios. Target: AAS evaluation + Jacobian >= 20x cheaper.

Run: ``python benchmarks/approx_map.py [--points 10000] [--repeat 200]``.
"""
from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np

from slipcas.models.slip import Slip
from slipcas.models.tdslip import TdSlip

CASES = {
    "slip": (Slip, [1.5, 2.0], [-0.15, 0.95, 1.0], [1400.0, 9.0]),
    "tdslip": (TdSlip, [0.3, 1.5], [-0.3, 3.0, 0.09], [4800.0, 9.0]),
}


def best_time(fn, repeat: int) -> float:
    """Median wall time (s) of ``fn()`` over ``repeat`` calls after a warm-up."""
    fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts))


def time_map(rmap, X, u, p, points: int, repeat: int, rng) -> dict:
    """Times (s) of one evaluation, one evaluation + Jacobian wrt p, and per map point."""
    f = rmap.function
    only = f.factory(f"{f.name()}_next", ["X", "u", "p"], ["X_next"])
    jac = rmap.jacobian(("p",))  # the inlined map, only the p block (ReturnMap, VM)
    Xd, ud, pd = ca.DM(X), ca.DM(u), ca.DM(p)
    t_eval = best_time(lambda: only(Xd, ud, pd), repeat)
    t_jac = best_time(lambda: jac(Xd, ud, pd), repeat)
    Xs = np.tile(np.asarray(X, float)[:, None], (1, points))
    Xs[0] *= rng.uniform(0.98, 1.02, points)
    us = np.tile(np.asarray(u, float)[:, None], (1, points))
    ps = np.tile(np.asarray(p, float)[:, None], (1, points))
    ps[0] *= rng.uniform(0.9, 1.1, points)
    fm = f.map(points)
    t0 = time.perf_counter()
    out = fm(Xs, us, ps)
    t_map = (time.perf_counter() - t0) / points
    valid = float(np.mean(np.asarray(out[8]).ravel() > 0.5))
    return {"eval": t_eval, "jac": t_jac, "map": t_map, "valid": valid}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--points", type=int, default=10000, help="points through Function.map")
    ap.add_argument("--repeat", type=int, default=200, help="repetitions per single-call timing")
    args = ap.parse_args(argv)
    rng = np.random.default_rng(0)
    print(f"casadi {ca.__version__}; times are medians over {args.repeat} calls, "
          f"map over {args.points} points")
    print(f"{'model':<7} {'map':<7} {'eval (us)':>10} {'eval+jac_p (us)':>16} {'map/point (us)':>15} valid")
    for name, (cls, X, u, p) in CASES.items():
        model = cls()
        res = {}
        for kind in ("exact", "approx"):
            res[kind] = time_map(model.map(kind), X, u, p, args.points, args.repeat, rng)
            r = res[kind]
            print(f"{name:<7} {kind:<7} {1e6*r['eval']:10.1f} {1e6*r['jac']:16.1f} "
                  f"{1e6*r['map']:15.2f} {100*r['valid']:4.0f}%")
        e, a = res["exact"], res["approx"]
        print(f"{name:<7} ratio   {e['eval']/a['eval']:10.1f}x {e['jac']/a['jac']:15.1f}x "
              f"{e['map']/a['map']:14.1f}x   (exact / approx)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

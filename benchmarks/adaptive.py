"""Adaptive control: time per adapted stride for each configuration, and the AD Jacobian
of the predictor against the thesis' numerical differentiation, in the same run.

Per model and configuration (nonadaptive, aas, esm, exact) it runs the fig3.3 / fig3.10
setup (20 % initial error, constant goal) and reports the mean wall time per stride of
control (deadbeat) + plant (exact map, 16 steps, CasADi VM) + update (prediction,
Jacobian, (3.8)), and each part separately.

Then, for the predictor maps (AAS and exact), over random valid strides: time and accuracy
of ``dg/dp`` by CasADi AD (our compiled/VM Function) against central finite differences
of the same map (4 extra map evaluations, the thesis' method), with ratios. The accuracy
reference is a Richardson-extrapolated central difference at two step sizes.

    python benchmarks/adaptive.py [--strides 18] [--cases 20] [--compiled]

``--compiled`` compiles the exact predictor to C first (10-50 s per model, then cached).
"""
from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np

import slipcas
from slipcas.control import AdaptiveController
from slipcas.control.adaptive.controller import CONFIGURATIONS
from slipcas.control.simulation.plants import plant_from_model
from slipcas.maps.reference import central_differences
from slipcas.models.sampling import valid_strides

SETUP = {"slip": (np.array([1200.0, 8.0]), np.array([1.5, 2.0])),
         "tdslip": (np.array([4800.0, 9.0]), np.array([0.30, 1.5]))}


def _fd(f, X, u, p, rel):
    """Central differences of a map Function wrt p (the thesis' procedure)."""
    return central_differences(lambda q: f(X, u, q)[0], p, rel)


class Timed:
    """Wrap a callable and accumulate its wall time."""

    def __init__(self, fn):
        self.fn, self.total, self.calls = fn, 0.0, 0

    def __call__(self, *a, **k):
        t0 = time.perf_counter()
        try:
            return self.fn(*a, **k)
        finally:
            self.total += time.perf_counter() - t0
            self.calls += 1


def time_strides(model, config, strides, compiled):
    p, goal = SETUP[model.name]
    ctl = AdaptiveController.from_config(config, model, 1.2 * p, compiled=compiled)
    plant = plant_from_model(model, p, steps=16)
    ctl.control(goal, goal)  # build the deadbeat outside the timing
    X = goal.copy()
    ctrl, obs, pl = Timed(ctl.control), Timed(ctl.observe), Timed(plant)
    for _ in range(strides):
        u = ctrl(X, goal)
        Xn = pl(X, u)
        obs(X, u, Xn)
        X = Xn
    s = ctl.p
    err = 100 * np.abs(s - p) / p
    n = strides
    return dict(total=(ctrl.total + obs.total + pl.total) / n, control=ctrl.total / n, plant=pl.total / n,
                update=obs.total / n, backend=ctl.backend, sse_k=err[0], sse_d=err[1])


def jacobian_rows(model, cases, compiled):
    rows = []
    for kind in ("approx", "exact"):
        ctl = AdaptiveController(model, SETUP[model.name][0], predictor=kind, compiled=compiled)
        f = model.approx_map(**ctl.approx_options) if kind == "approx" else model.exact_map(**ctl.exact_options)
        if ctl.backend == "c":
            from slipcas.backends.compiled import NativeFunction

            nat = NativeFunction(f)

            def fmap(X, u, p, nat=nat):
                return nat(X, u, p)
        else:
            def fmap(X, u, p, f=f):
                return f(X, u, p)
        reps = 20 if ctl.backend == "c" else 3
        t0 = time.perf_counter()
        for _ in range(reps):
            for X, u, p in cases:
                ctl.predict(X, u, p)
        t_ad = (time.perf_counter() - t0) / (reps * len(cases))
        t0 = time.perf_counter()
        for _ in range(reps):
            for X, u, p in cases:
                fmap(X, u, p)
                _fd(fmap, X, u, p, 1e-6)
        t_fd = (time.perf_counter() - t0) / (reps * len(cases))
        e_ad, e_fd = [], []
        for X, u, p in cases:
            J1, J2 = _fd(fmap, X, u, p, 1e-3), _fd(fmap, X, u, p, 5e-4)
            J_ref = (4 * J2 - J1) / 3  # Richardson: O(h^4)
            J_ad = ctl.predict(X, u, p)[1]
            J_fd = _fd(fmap, X, u, p, 1e-6)
            e_ad.append(np.linalg.norm(J_ad - J_ref) / np.linalg.norm(J_ref))
            e_fd.append(np.linalg.norm(J_fd - J_ref) / np.linalg.norm(J_ref))
        rows.append((model.name, kind, ctl.backend, t_ad, t_fd, max(e_ad), max(e_fd)))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strides", type=int, default=18, help="adapted strides timed per configuration")
    ap.add_argument("--cases", type=int, default=20, help="random strides for the Jacobian comparison")
    ap.add_argument("--compiled", action="store_true", help="compile the exact predictor too (slow once)")
    args = ap.parse_args()
    compiled = True if args.compiled else "auto"
    print(f"casadi {ca.__version__}; times in microseconds per stride / per Jacobian")
    print("\n1) per adapted stride: control (deadbeat) + plant (exact map, 16 steps, VM) + update (3.8)")
    print(f"{'model':7} {'config':12} {'backend':7} {'total':>9} {'control':>9} {'plant':>9} {'update':>9}"
          f" {'SSE_k %':>9} {'SSE_d %':>9}")
    for model in (slipcas.Slip(), slipcas.TdSlip()):
        for config in CONFIGURATIONS:
            r = time_strides(model, config, args.strides, compiled)
            print(f"{model.name:7} {config:12} {r['backend']:7} {1e6 * r['total']:9.0f} {1e6 * r['control']:9.0f}"
                  f" {1e6 * r['plant']:9.0f} {1e6 * r['update']:9.0f} {r['sse_k']:9.2e} {r['sse_d']:9.2e}")
    print("\n2) predictor Jacobian dg/dp: AD (ours, with the prediction) vs central differences of the")
    print("   same map (prediction + 4 evaluations, h = 1e-6 p), accuracy vs Richardson-extrapolated FD")
    print(f"{'model':7} {'map':7} {'backend':7} {'AD us':>9} {'FD us':>9} {'FD/AD':>7} {'AD err':>9} {'FD err':>9}")
    for model in (slipcas.Slip(), slipcas.TdSlip()):
        cases = valid_strides(model, args.cases, seed=3)
        for name, kind, backend, t_ad, t_fd, e_ad, e_fd in jacobian_rows(model, cases, compiled):
            print(f"{name:7} {kind:7} {backend:7} {1e6 * t_ad:9.1f} {1e6 * t_fd:9.1f} {t_fd / t_ad:7.1f}"
                  f" {e_ad:9.1e} {e_fd:9.1e}")


if __name__ == "__main__":
    main()

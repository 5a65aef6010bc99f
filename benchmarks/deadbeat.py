"""Deadbeat benchmark: success rate, accuracy, time per solve, the thesis' procedure,
and the table-build rate.

    python benchmarks/deadbeat.py [--draws 200] [--no-table] [--no-compiled]

For each model, ``--draws`` random ``(X, X_goal, p)`` over Table 3.1 / 3.3 with goals
within +-5 % of the current apex:

* approx deadbeat: success rate, failures' reasons, error on ``approx_map``;
* exact deadbeat: success rate, error on the exact map and on the independent scipy
  plant :func:`slipcas.maps.reference.reference_stride`;
* the approx deadbeat's control applied to the exact plant (scipy reference): the
  one-stride error of the non-adaptive controller (thesis' error source), distribution;
* time per solve: approx and exact, each by the CasADi VM and compiled through
  ``NativeFunction``;
* the thesis' procedure ((3.10)/(3.22) energy balance, then 1-D minimisation (3.11)/(3.23)
  of the speed error with scipy, damping loss (3.12) added, repeated once) on the same
  draws: time and the apex error it leaves on ``approx_map``;
* a 10,000-cell table per model (10 points per axis): build time and rate.
"""
from __future__ import annotations

import argparse
import collections
import math
import time

import numpy as np
from scipy.optimize import minimize_scalar

from slipcas import Slip, TdSlip
from slipcas.control import Deadbeat, InfeasibleGoal, build_table
from slipcas.maps.reference import reference_stride
from slipcas.models.sampling import random_goal_cases


def rel(a, b):
    return float(np.linalg.norm(np.asarray(a) - b) / np.linalg.norm(b))


def pct(a):
    a = np.asarray(a)
    return f"median {np.median(a):.3g}, p95 {np.percentile(a, 95):.3g}, max {np.max(a):.3g}"


class ThesisDeadbeat:
    """The thesis' procedure on the AAS (sections 3.2.1 / 3.3.1): energy balance for the
    leg command (SLIP: (3.10); TD-SLIP: (3.22), ramp work ``tau0 dtheta/2``), then the
    touchdown angle by bounded 1-D minimisation of the squared speed error (3.11)/(3.23)
    (scipy ``minimize_scalar``), then the damping / leftover-spring loss (3.12)/(3.19) of
    that stride added to the balance and both steps repeated once."""

    def __init__(self, model):
        self.m = model
        self.f = model.approx_map()

    def _eval(self, X, u, p):
        out = self.f(X, u, p)
        return np.asarray(out[0]).ravel(), out

    def _energy(self, X):
        return self.m.m * self.m.g * X[0] + 0.5 * self.m.m * X[1] ** 2

    def _controls(self, theta, cmd):
        m = self.m
        if m.name == "slip":
            s = cmd
            return np.array([theta, m.rho0 - max(s, 0.0), m.rho0 - max(-s, 0.0)])
        return np.array([theta, cmd[0], cmd[1]])

    def __call__(self, X, Xg, p):
        m = self.m
        k = p[0]
        dE = self._energy(Xg) - self._energy(X)
        loss = 0.0
        t_f = math.pi * math.sqrt(m.m / k)
        sweep = 0.6
        theta = -0.2
        for _ in range(2):
            need = dE + loss
            if m.name == "slip":
                cmd = math.copysign(math.sqrt(2 * abs(need) / k), need)
            else:
                cmd = (2 * need / max(sweep, 0.05), t_f)

            def cost(th):
                Xn, out = self._eval(X, self._controls(th, cmd), p)
                return (Xg[1] - Xn[1]) ** 2 if int(out[9]) == 0 else 1e3

            theta = minimize_scalar(cost, bounds=(-1.2, 0.3), method="bounded",
                                    options={"xatol": 1e-10}).x
            _, out = self._eval(X, self._controls(theta, cmd), p)
            x_lo = np.asarray(out[7]).ravel()
            x_td = np.asarray(out[5]).ravel()
            loss = x_lo[4] + 0.5 * k * (m.rho0 - x_lo[2]) ** 2
            if m.name == "slip":  # the leftover spring energy is part of the latch balance
                loss = x_lo[4] + (0.5 * k * (m.rho0 - x_lo[2]) ** 2 if cmd >= 0 else 0.0)
            sweep = x_lo[0] - x_td[0]
            t_f = float(out[3])
        u = self._controls(theta, cmd)
        return u, self._eval(X, u, p)[0]


def ms_per_solve(db, draws) -> float:
    """Milliseconds per ``db.solve`` over ``draws`` (an infeasible goal counts as a solve)."""
    t0 = time.perf_counter()
    for X, Xg, p in draws:
        try:
            db.solve(X, Xg, p)
        except InfeasibleGoal:
            pass
    return 1e3 * (time.perf_counter() - t0) / len(draws)


def solve_times(model, kind, db_vm, draws, compiled, vm_draws=None) -> str:
    """``VM x ms, compiled (NativeFunction) y ms`` for the ``kind`` deadbeat on ``draws``
    (the VM on the first ``vm_draws`` only, when given: the exact VM is slow)."""
    line = f"VM {ms_per_solve(db_vm, draws[:vm_draws]):.3f} ms"
    if compiled:
        try:
            dbc = Deadbeat(model, map=kind, compiled=True)
            dbc.solve(*draws[0])  # compile (exact: up to a minute, once; cached on disk) / load
            line += f", compiled (NativeFunction) {ms_per_solve(dbc, draws):.3f} ms"
        except RuntimeError as e:  # no compiler
            line += f", compiled: unavailable ({e})"
    return line


def bench_model(model, n, compiled=True):
    print(f"\n=== {model.name}: {n} draws, goals within +-5 % of the apex (Table "
          f"{'3.1' if model.name == 'slip' else '3.3'} ranges) ===")
    D = random_goal_cases(model, n, seed=11)
    res = {}
    for kind in ("approx", "exact"):
        db = Deadbeat(model, map=kind)
        f = model.approx_map() if kind == "approx" else model.exact_map()
        fails, errs, ref_errs, us, methods = collections.Counter(), [], [], [], collections.Counter()
        t0 = time.perf_counter()
        sols = []
        for X, Xg, p in D:
            try:
                sols.append(db.solve(X, Xg, p))
            except InfeasibleGoal as e:
                sols.append(e)
        dt = (time.perf_counter() - t0) / n
        for (X, Xg, p), s in zip(D, sols):
            if isinstance(s, InfeasibleGoal):
                fails[s.reason.split(";")[0]] += 1
                us.append(None)
                continue
            methods[s.method] += 1
            us.append(s.u)
            errs.append(rel(np.asarray(f(X, s.u, p)[0]).ravel(), Xg))
            if kind == "exact":
                ref_errs.append(rel(reference_stride(model, X, s.u, p).X_next, Xg))
        ok = n - sum(fails.values())
        print(f"{kind:6s} deadbeat: success {ok}/{n} ({100 * ok / n:.1f} %) {dict(methods)}; "
              f"time/solve {1e3 * dt:.3f} ms (CasADi VM, incl. fallbacks)")
        if fails:
            print(f"        failures: {dict(fails)}")
        print(f"        relative apex error on its own map: {pct(errs)}")
        if ref_errs:
            print(f"        relative apex error on the scipy reference plant: {pct(ref_errs)}")
        res[kind] = (db, us)
    # approx control on the exact plant: the non-adaptive error source
    e_z, e_y, e_n = [], [], []
    for (X, Xg, p), u in zip(D, res["approx"][1]):
        if u is None:
            continue
        try:
            Xn = reference_stride(model, X, u, p).X_next
        except Exception:  # noqa: BLE001 - a failed exact stride is counted below
            continue
        e_z.append(abs(Xn[0] - Xg[0]) / Xg[0])
        e_y.append(abs(Xn[1] - Xg[1]) / Xg[1])
        e_n.append(rel(Xn, Xg))
    print(f"approx deadbeat on the exact (scipy) plant, one stride, {len(e_n)} strides:")
    print(f"        |X-X*|/|X*| {pct(e_n)}")
    print(f"        z: {pct(e_z)};  ydot: {pct(e_y)}")
    # timing of the Newton path alone (repeat the same solves)
    ok_draws = [d for d, u in zip(D, res["approx"][1]) if u is not None][:100]
    print("approx solve (Newton path, Python call incl. checks): "
          + solve_times(model, "approx", res["approx"][0], ok_draws, compiled))
    print("exact solve: " + solve_times(model, "exact", res["exact"][0], ok_draws, compiled, vm_draws=30))
    # thesis' procedure
    th = ThesisDeadbeat(model)
    t0 = time.perf_counter()
    errs = []
    for X, Xg, p in D:
        _, Xn = th(X, Xg, p)
        errs.append(rel(Xn, Xg))
    t_th = (time.perf_counter() - t0) / n
    print(f"thesis procedure (energy balance + scipy minimize_scalar of (3.11)/(3.23), 2 rounds): "
          f"{1e3 * t_th:.2f} ms/solve; relative apex error left on approx_map: {pct(errs)}")


def bench_table(model):
    r = model.ranges
    t0 = time.perf_counter()
    tab = build_table(model, z=(*r["z"], 10), ydot=(*r["ydot"], 10), z_goal=(*r["z"], 10),
                      ydot_goal=(*r["ydot"], 10), map="approx", progress=False)
    dt = time.perf_counter() - t0
    i = tab.info
    print(f"{model.name} table 10x10x10x10 = {i['cells']} cells (approx, full Table ranges, defaults k, d): "
          f"{dt:.2f} s ({i['cells'] / dt:.0f} cells/s); {i['newton']} newton, {i['nlp']} nlp, "
          f"{i['infeasible']} infeasible within the default limits")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--draws", type=int, default=200)
    ap.add_argument("--no-table", action="store_true")
    ap.add_argument("--no-compiled", action="store_true")
    a = ap.parse_args()
    for model in (Slip(), TdSlip()):
        bench_model(model, a.draws, compiled=not a.no_compiled)
    if not a.no_table:
        print()
        for model in (Slip(), TdSlip()):
            bench_table(model)


if __name__ == "__main__":
    main()

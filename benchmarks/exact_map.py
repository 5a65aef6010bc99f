"""Exact return map: our CasADi map (VM and compiled C) against scipy solve_ivp.

Prints, per model, the time per evaluation and per Jacobian dX_next/dp for
- ours: the CasADi map evaluated by CasADi's virtual machine, and compiled to C
  (CasADi codegen, gcc -O3 -march=native, called through ``slipcas.backends.compiled.NativeFunction``),
  Jacobian ``model.map("exact", backend=...).jacobian(("p",))`` (the map's forward
  tangents, :meth:`~slipcas.models.base.HopperModel.exact_tangent`), compiled one called
  through ``ReturnMap.jacobian_eval``;
- CasADi's AD of the inlined map built with ``event_jacobian="ad"`` (exact; what ``jacobian``
  was before the tangents), compiled,
  against the tangents in the same run: per column of a 64-column ``Function.map``, for
  ``J_p`` (2 columns), ``J_u`` (3) and all 7;
- scipy: DOP853 with terminal events at rtol = atol = 1e-10, Jacobian by central
  finite differences (4 strides);
with the accuracy of each against scipy at rtol = atol = 1e-12, and the ratios; for our
default step count and for the fewest RK8 steps that are at least as accurate as scipy
at 1e-10 ("at equal or better accuracy").

    python benchmarks/exact_map.py [--strides 40]
"""
from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np

import slipcas
from slipcas.backends.compiled import NativeFunction
from slipcas.maps.exact import DEFAULT_STEPS, build_exact_map
from slipcas.maps.reference import reference_jacobian, reference_stride
from slipcas.models.sampling import valid_strides


def per_call(fn, cases, repeat=1):
    t0 = time.perf_counter()
    for _ in range(repeat):
        for c in cases:
            fn(*c)
    return (time.perf_counter() - t0) / (repeat * len(cases))


def jacobian_function(model, steps, looped):
    """The public fast path: ``ReturnMap.jacobian(("p",))`` (the inlined map, only the p
    block); the VM Function (``compiled=False``)."""
    return model.map("exact", steps=steps, looped=looped).jacobian(("p",))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strides", type=int, default=40, help="random valid strides per model")
    args = ap.parse_args()
    rows = []
    tight = dict(rtol=1e-10, atol=1e-10)
    for model in (slipcas.Slip(), slipcas.TdSlip()):
        cases = valid_strides(model, args.strides, seed=1)
        truth = [reference_stride(model, *c).X_next for c in cases]

        def err(values):
            return max(np.max(np.abs(np.ravel(v) - t) / np.abs(t)) for v, t in zip(values, truth))

        t_sp = per_call(lambda *c: reference_stride(model, *c, **tight), cases)
        t_fd = per_call(lambda *c: reference_jacobian(model, *c, **tight), cases[: max(5, len(cases) // 4)])
        e_sp = err([reference_stride(model, *c, **tight).X_next for c in cases])
        sub = cases[:5]
        J_true = [reference_jacobian(model, *c, rel=1e-4) for c in sub]
        e_jfd = max(np.linalg.norm(reference_jacobian(model, *c, **tight) - Jt) / np.linalg.norm(Jt)
                    for c, Jt in zip(sub, J_true))
        # our default, and the fewest steps at least as accurate as scipy at 1e-10
        default = DEFAULT_STEPS
        matched = next(s for s in range(3, default + 1)
                       if err([np.asarray(model.exact_map(s)(*c)[0]) for c in cases]) <= e_sp)
        for steps in sorted({default, matched}, reverse=True):
            f = model.exact_map(steps)
            fc = NativeFunction(f)
            jacs = {lp: jacobian_function(model, steps, lp) for lp in (False, True)}
            rmaps = {lp: model.map("exact", compiled=True, steps=steps, looped=lp) for lp in (False, True)}
            jcs = {lp: (lambda *c, r=r: r.jacobian_eval(*c, wrt=("p",))) for lp, r in rmaps.items()}
            for j in jcs.values():  # compile or load the library (hashing a big Function) before timing
                j(*cases[0])
            t_vm = per_call(lambda *c: f(*c), cases, 3)
            t_c = per_call(lambda *c: fc(*c), cases, 20)
            t_jvm = per_call(lambda *c: jacs[False](*c), cases, 3)
            t_jc = {lp: per_call(lambda *c, j=j: j(*c), cases, 20) for lp, j in jcs.items()}
            e_ours = err([fc(*c)[0] for c in cases])
            e_jad = max(np.linalg.norm(jcs[False](*c)["J_p"] - Jt) / np.linalg.norm(Jt) for c, Jt in zip(sub, J_true))
            rows.append(dict(model=model.name, steps=steps, t_vm=t_vm, t_c=t_c, t_sp=t_sp, t_jvm=t_jvm,
                             t_jc=min(t_jc.values()), t_jc_u=t_jc[False], t_jc_l=t_jc[True], t_fd=t_fd,
                             e_ours=e_ours, e_sp=e_sp, e_jad=e_jad, e_jfd=e_jfd))

    print(f"casadi {ca.__version__}; times per call in microseconds; errors relative to scipy DOP853 at 1e-12")
    print(f"{'model':7} {'steps':>5} {'map VM':>7} {'map C':>7} {'scipy':>7} {'ratio':>7} | {'jac VM':>7} "
          f"{'jac C':>7} {'FD':>7} {'ratio':>7} | {'err ours':>9} {'err scipy':>9} {'jac err AD':>10} {'FD':>9}")
    for r in rows:
        print(f"{r['model']:7} {r['steps']:5d} {r['t_vm']*1e6:7.0f} {r['t_c']*1e6:7.1f} {r['t_sp']*1e6:7.0f} "
              f"{r['t_sp']/r['t_c']:6.1f}x | {r['t_jvm']*1e6:7.0f} {r['t_jc']*1e6:7.1f} {r['t_fd']*1e6:7.0f} "
              f"{r['t_fd']/r['t_jc']:6.1f}x | {r['e_ours']:9.1e} {r['e_sp']:9.1e} {r['e_jad']:10.1e} {r['e_jfd']:9.1e}")
    print("jac C is the faster of the unrolled and the looped (mapaccum) construction (same numbers):")
    for r in rows:
        print(f"  {r['model']:7} {r['steps']} steps: unrolled {r['t_jc_u']*1e6:7.1f}  looped {r['t_jc_l']*1e6:7.1f}")
    tangents_against_ad()


def tangents_against_ad(width: int = 64) -> None:
    """Forward tangents against CasADi's AD of the map, compiled, ``width`` columns."""
    print(f"forward tangents vs CasADi AD of the map, compiled, per column of a {width}-column map "
          f"(microseconds; each with the map's X_next; F = the map alone; largest difference relative "
          f"to AD, over the strides where both are defined):")
    for model in (slipcas.Slip(), slipcas.TdSlip()):
        cases = valid_strides(model, width, seed=7)
        A = [np.column_stack([np.ravel(c[i]) for c in cases]) for i in range(3)]
        f = model.exact_map(energy=False)
        # the peer: AD of the map whose event Newton takes AD's derivative (exact, as the tangents)
        f_ad = build_exact_map(model, energy=False, event_jacobian="ad")
        X, u, p = ca.MX.sym("X", 2), ca.MX.sym("u", 3), ca.MX.sym("p", 2)
        o = f(X, u, p)
        o_ad = f_ad(X, u, p)
        fns = {"F": ca.Function("bench_F", [X, u, p], [o[0]])}
        blocks = {"J_p": (5, 7), "J_u": (2, 5), "all": (0, 7)}
        for name, (a, b) in blocks.items():
            k = b - a
            I = np.eye(7)[:, a:b]
            ft = model.exact_tangent(k, energy=False)
            t = dict(zip(ft.name_out(), ft(X, u, p, ca.DM(I[0:2]), ca.DM(I[2:5]), ca.DM(I[5:7]))))
            w = ca.vertcat(X, u, p)[a:b]
            fns[f"tangent {name}"] = ca.Function(f"bench_T_{name}", [X, u, p], [t["X_next"], t["dX_next"]])
            fns[f"AD {name}"] = ca.Function(f"bench_AD_{name}", [X, u, p], [o_ad[0], ca.jacobian(o_ad[0], w)])
        native = {k: NativeFunction(v.map(width)) for k, v in fns.items()}
        out = {k: fn(*A) for k, fn in native.items()}
        best = {}
        for _ in range(5):
            for k, fn in native.items():
                t0 = time.perf_counter()
                for _ in range(20):
                    fn(*A)
                best[k] = min(best.get(k, np.inf), (time.perf_counter() - t0) / 20 / width)
        line = f"  {model.name:7} F {best['F']*1e6:6.1f}"
        for name in blocks:
            T, J = np.asarray(out[f"tangent {name}"][1]), np.asarray(out[f"AD {name}"][1])
            assert np.array_equal(np.isnan(T), np.isnan(J)), "tangents and AD disagree on where they are defined"
            diff = np.nanmax(np.abs(T - J) / (1 + np.abs(J)))
            line += (f" | {name}: tangents {best[f'tangent {name}']*1e6:6.1f}, AD {best[f'AD {name}']*1e6:6.1f} "
                     f"({best[f'AD {name}'] / best[f'tangent {name}']:.2f}x, diff {diff:.0e})")
        print(line)


if __name__ == "__main__":
    main()

"""Exact return map: our CasADi map (VM and compiled C) against scipy solve_ivp.

Prints, per model, the time per evaluation and per Jacobian dX_next/dp for
- ours: the CasADi map evaluated by CasADi's virtual machine, and compiled to C
  (CasADi codegen, gcc -O2, called through ``slipcas.compiled.NativeFunction``),
  Jacobian by AD;
- scipy: DOP853 with terminal events at rtol = atol = 1e-10, Jacobian by central
  finite differences (4 strides);
with the accuracy of each against scipy at rtol = atol = 1e-12, and the ratios.

    python benchmarks/exact_map.py [--strides 40]
"""
from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np

import slipcas
from slipcas.compiled import NativeFunction
from slipcas.reference import reference_stride
from slipcas.sampling import valid_strides


def per_call(fn, cases, repeat=1):
    t0 = time.perf_counter()
    for _ in range(repeat):
        for c in cases:
            fn(*c)
    return (time.perf_counter() - t0) / (repeat * len(cases))


def fd_jacobian(model, X, u, p, rel=1e-5, **kw):
    J = np.zeros((2, 2))
    for j in range(2):
        h = rel * p[j]
        pp, pm = p.copy(), p.copy()
        pp[j] += h
        pm[j] -= h
        J[:, j] = (reference_stride(model, X, u, pp, **kw).X_next - reference_stride(model, X, u, pm, **kw).X_next) / (2 * h)
    return J


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--strides", type=int, default=40, help="random valid strides per model")
    args = ap.parse_args()
    rows = []
    for model in (slipcas.Slip(), slipcas.TdSlip()):
        cases = valid_strides(model, args.strides, seed=1)
        f = model.exact_map()
        X, u, p = ca.MX.sym("X", 2), ca.MX.sym("u", 3), ca.MX.sym("p", 2)
        Xn = f(X, u, p)[0]
        jac = ca.Function(f"{model.name}_exact_jac_p", [X, u, p], [Xn, ca.jacobian(Xn, p)])
        Xl = model.exact_map(looped=True)(X, u, p)[0]
        jac_l = ca.Function(f"{model.name}_exact_jac_p_looped", [X, u, p], [Xl, ca.jacobian(Xl, p)])
        fc, jc, jlc = NativeFunction(f), NativeFunction(jac), NativeFunction(jac_l)
        truth = [reference_stride(model, *c).X_next for c in cases]
        tight = dict(rtol=1e-10, atol=1e-10)

        def err(values):
            return max(np.max(np.abs(np.ravel(v) - t) / np.abs(t)) for v, t in zip(values, truth))

        t_vm = per_call(lambda *c: f(*c), cases, 3)
        t_c = per_call(lambda *c: fc(*c), cases, 20)
        t_jvm = per_call(lambda *c: jac(*c), cases, 3)
        t_jc = per_call(lambda *c: jc(*c), cases, 20)
        t_jlc = per_call(lambda *c: jlc(*c), cases, 20)
        t_sp = per_call(lambda *c: reference_stride(model, *c, **tight), cases)
        t_fd = per_call(lambda *c: fd_jacobian(model, *c, **tight), cases[: max(5, len(cases) // 4)])
        e_ours = err([np.asarray(fc(*c)[0]) for c in cases])
        e_sp = err([reference_stride(model, *c, **tight).X_next for c in cases])
        # Jacobian accuracy: ours (AD) and scipy-1e-10 FD against FD of the 1e-12 reference
        sub = cases[:5]
        J_true = [fd_jacobian(model, *c, rel=1e-4) for c in sub]
        e_jad = max(np.linalg.norm(np.asarray(jc(*c)[1]) - Jt) / np.linalg.norm(Jt) for c, Jt in zip(sub, J_true))
        e_jfd = max(np.linalg.norm(fd_jacobian(model, *c, **tight) - Jt) / np.linalg.norm(Jt) for c, Jt in zip(sub, J_true))
        rows.append((model.name, t_vm, t_c, t_sp, t_jvm, min(t_jc, t_jlc), t_fd, e_ours, e_sp, e_jad, e_jfd,
                     t_jc, t_jlc))

    print(f"casadi {ca.__version__}; times per call in microseconds; errors relative to scipy DOP853 at 1e-12")
    hdr = f"{'model':7} {'map VM':>8} {'map C':>8} {'scipy':>8} {'ratio C':>8} | {'jac VM':>8} {'jac C':>8} {'FD':>8} {'ratio C':>8}"
    print(hdr)
    for r in rows:
        name, t_vm, t_c, t_sp, t_jvm, t_jc, t_fd = r[:7]
        print(f"{name:7} {t_vm*1e6:8.0f} {t_c*1e6:8.1f} {t_sp*1e6:8.0f} {t_sp/t_c:7.1f}x | "
              f"{t_jvm*1e6:8.0f} {t_jc*1e6:8.1f} {t_fd*1e6:8.0f} {t_fd/t_jc:7.1f}x")
    print("jac C = the faster of the unrolled and the looped (mapaccum) construction:")
    for r in rows:
        print(f"  {r[0]:7} unrolled {r[11]*1e6:7.1f}  looped {r[12]*1e6:7.1f}")
    print(f"{'model':7} {'map err ours':>13} {'map err scipy1e-10':>19} {'jac err AD':>11} {'jac err FD1e-10':>16}")
    for r in rows:
        print(f"{r[0]:7} {r[7]:13.2e} {r[8]:19.2e} {r[9]:11.2e} {r[10]:16.2e}")


if __name__ == "__main__":
    main()

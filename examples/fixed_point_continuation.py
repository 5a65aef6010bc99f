"""A periodic gait: its fixed point, its Floquet multipliers and a continuation.

    MPLBACKEND=Agg python examples/fixed_point_continuation.py [OUT.png]

The damped SLIP (m = 1 kg, rho0 = 1 m, k = 1400 N/m, d = 9 N s/m) hops periodically through
the apex z = 1.5 m, ydot = 2 m/s with the controls the exact deadbeat finds for that apex.
``find_fixed_point`` solves ``map(X, u, p) = X`` by Newton's method from a start 5 cm and
0.1 m/s away; its Floquet multipliers are the eigenvalues of the map's AD Jacobian, here
checked against central differences of the scipy reference stride (a separate
implementation of the stride).  ``continuation`` then follows the gait along the touchdown
angle.  Checks the fixed point to 1e-8, the multipliers to 1e-4 and that the continuation
passes through the first gait; exits non-zero otherwise.
"""
from __future__ import annotations

import sys

import matplotlib.pyplot as plt
import numpy as np

import slipcas
from slipcas.analysis import continuation, find_fixed_point
from slipcas.control import Deadbeat
from slipcas.maps.reference import reference_stride


def main(out: str = "fixed_point_continuation.png") -> int:
    slip = slipcas.Slip()
    X, p = np.array([1.5, 2.0]), np.array([1400.0, 9.0])  # m, m/s; N/m, N s/m
    u = Deadbeat(slip, map="exact")(X, X, p)  # theta_td (rad), rho_td, rho_lo (m)
    rmap = slip.map("exact")
    fp = find_fixed_point(rmap, u, p, X0=[1.55, 1.9])
    print(fp.summary())
    # independent multipliers: central differences of the scipy stride at the fixed point
    h = 1e-5
    J = np.column_stack([(reference_stride(slip, fp.X + e, u, p).X_next
                          - reference_stride(slip, fp.X - e, u, p).X_next) / (2 * h)
                         for e in (np.array([h, 0.0]), np.array([0.0, h]))])
    lam_ref = np.sort_complex(np.linalg.eigvals(J).astype(complex))
    lam = np.sort_complex(np.asarray(fp.multipliers, dtype=complex))
    def fmt(a):
        return ", ".join(f"{z.real:.6f}{z.imag:+.6f}j" for z in a)

    print(f"fixed point {fp.X} (goal {X}), multipliers {fmt(lam)}; "
          f"scipy central differences {fmt(lam_ref)}; stable: {fp.stable}")
    ok = np.allclose(fp.X, X, atol=1e-8) and np.allclose(lam, lam_ref, atol=1e-4)

    thetas = np.linspace(u[0] - 0.02, u[0] + 0.02, 9)
    res = continuation(rmap, u, p, "theta_td", thetas, X0=X)
    print(res.summary())
    i = int(np.argmin(np.abs(res.values - u[0])))
    ok = ok and np.allclose(res.X[i], X, atol=1e-6)
    mods = np.abs(np.asarray(res.multipliers, dtype=complex))
    print("theta_td (rad)  z* (m)   ydot* (m/s)  |lambda_1|  |lambda_2|")
    for v, x, m in zip(res.values, res.X, mods):
        print(f"{v:13.5f}  {x[0]:.4f}  {x[1]:10.4f}  {m.max():10.4f}  {m.min():10.4f}")

    plt.rcParams.update({"font.size": 20, "axes.titlesize": 22, "axes.titleweight": "bold",
                         "lines.linewidth": 3.5, "lines.markersize": 9, "legend.fontsize": 15})
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    ax.plot(res.values, mods.max(axis=1), "o-", lw=2, ms=7, label="|largest multiplier|")
    ax.plot(res.values, mods.min(axis=1), "s-", lw=2, ms=7, label="|smallest multiplier|")
    ax.axhline(1.0, color="k", ls="--", lw=1.5, label="stability limit")
    ax.axvline(u[0], color="0.5", ls=":", lw=1.5)
    ax.set_xlabel("touchdown angle theta_td (rad)")
    ax.set_ylabel("Floquet multiplier modulus")
    ax.set_title("gait multipliers")
    ax.legend(loc="center right", frameon=False)
    ax.locator_params(nbins=4)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    print(f"wrote {out}")
    print("OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))

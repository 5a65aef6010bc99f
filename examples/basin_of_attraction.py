"""The basin of attraction of the adaptive controller: from which apexes does it reach
its goal, and in how many strides?

    MPLBACKEND=Agg python examples/basin_of_attraction.py [OUT.png]

The damped SLIP (m = 1 kg, k = 1400 N/m, d = 9 N s/m) under the exact adaptive controller
(exact-map predictor and deadbeat, gain 0.5) that starts every run from a 20 % stiffness
error; goal z = 1.5 m, ydot = 2 m/s.  ``basin`` runs it from every initial apex of a 7 x 7
grid for 12 strides and records after how many strides the apex stays within 0.1 % of the
goal.  Checks two cells again with a loop written here on the scipy reference stride (a
separate implementation of the plant): a converged cell must converge there too, within
one stride of the count; exits non-zero otherwise.
"""
from __future__ import annotations

import sys

import matplotlib.pyplot as plt
import numpy as np

import slipcas
from slipcas.analysis import basin
from slipcas.control import AdaptiveController
from slipcas.maps.reference import reference_stride


def strides_on_scipy(ctrl, X, goal, p_true, p_hat, strides, tol):
    """Strides until the apex stays within ``tol`` of ``goal``, on the scipy plant."""
    ctrl.p = np.array(p_hat, dtype=float)
    errs = []
    for _ in range(strides):
        u = ctrl.control(X, goal)
        X_next = reference_stride(ctrl.model, X, u, p_true).X_next
        ctrl.observe(X, u, X_next)
        X = X_next
        errs.append(float(np.linalg.norm((X - goal) / goal)))
    errs = np.array(errs)
    bad = np.flatnonzero(errs > tol)
    return 0 if bad.size == 0 else (int(bad[-1]) + 2 if bad[-1] < strides - 1 else -1)


def main(out: str = "basin_of_attraction.png") -> int:
    slip = slipcas.Slip()
    goal, p = np.array([1.5, 2.0]), np.array([1400.0, 9.0])
    p_hat = p * [1.2, 1.0]
    ctrl = AdaptiveController(slip, p_hat, predictor="exact", deadbeat="exact", compiled=False)
    zs, vs = np.linspace(1.0, 2.2, 9), np.linspace(0.5, 3.5, 9)
    res = basin(ctrl, goal, p, zs, vs, p_hat=p_hat, strides=12, tol=1e-3, progress=False)
    print(res.summary())
    n = res.strides_to_converge
    print("strides to converge (rows: z, columns: ydot; -1 never):")
    print("        " + " ".join(f"{v:5.2f}" for v in vs))
    for z, row in zip(zs, n):
        print(f"z {z:.2f} " + " ".join(f"{int(c):5d}" for c in row))
    ok = bool(res.converged.any())
    conv = np.argwhere(res.converged)
    for i, j in conv[[0, len(conv) // 2]]:
        ns = strides_on_scipy(ctrl, np.array([zs[i], vs[j]]), goal, p, p_hat, 12, 1e-3)
        print(f"z = {zs[i]:.2f} m, ydot = {vs[j]:.2f} m/s: {int(n[i, j])} strides on the map, {ns} on scipy")
        ok = ok and ns >= 0 and abs(ns - int(n[i, j])) <= 1

    plt.rcParams.update({"font.size": 20, "axes.titlesize": 22, "axes.titleweight": "bold",
                         "lines.linewidth": 3.5, "lines.markersize": 9, "legend.fontsize": 15})
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    img = np.where(res.converged, n, np.nan).astype(float)
    cmap = plt.get_cmap("viridis_r").copy()
    cmap.set_bad("0.8")
    m = ax.pcolormesh(vs, zs, np.ma.masked_invalid(img), cmap=cmap, shading="nearest", vmin=0, vmax=12)
    fig.colorbar(m, ax=ax, label="strides to the goal")
    ax.plot(goal[1], goal[0], "r*", ms=20, label="goal")
    ax.set_xlabel("initial speed ydot (m/s)")
    ax.set_ylabel("initial apex z (m)")
    ax.set_title("basin of attraction")
    ax.legend(loc="lower right")
    ax.locator_params(nbins=4)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    print(f"wrote {out}")
    print("OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))

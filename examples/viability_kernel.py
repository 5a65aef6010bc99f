"""The viability kernel of the SLIP: from which apex heights can it keep running?

    MPLBACKEND=Agg python examples/viability_kernel.py [OUT.png]

vibly's SLIP setting (m = 80 kg, rho0 = 1 m, k = 8200 N/m, no damping) at the energy of
the apex z = 0.85 m, ydot = 5.5 m/s: the states are apex heights at that energy, the actions
touchdown angles.  ``viability`` evaluates every state x action cell once with the batched
compiled map and iterates the kernel (a pair stays viable while its next apex lands between
viable heights).  This grid is coarse (36 heights x 41 angles) to run in seconds; the guide
shows vibly's 180 x 161.  Checks a few cells' next apex against the scipy reference stride
(a separate implementation) to 1e-6 m and that the kernel holds the apex z = 0.85 m, and
that falls really fall; exits non-zero otherwise.
"""
from __future__ import annotations

import sys

import matplotlib.pyplot as plt
import numpy as np

import slipcas
from slipcas import StepError
from slipcas.analysis import apex_speed, viability
from slipcas.maps.reference import reference_stride


def main(out: str = "viability_kernel.png") -> int:
    heavy = slipcas.Slip(m=80.0)
    p = np.array([8200.0, 0.0])  # N/m, N s/m
    E = 80.0 * 5.5**2 / 2 + 80.0 * 9.81 * 0.85  # J
    z = np.linspace(0.1, 1.0, 37)[:-1] * E / (80.0 * 9.81)  # apex heights (m) below the energy's top
    th = np.sort(-np.radians(np.linspace(-10.0, 70.0, 41)))  # touchdown angles (rad)
    res = viability(heavy, z, th, p, E, compiled=False, progress=False)
    print(res.summary())
    ok = True
    rng = np.random.default_rng(0)
    idx = [(i, j) for i in range(z.size) for j in range(th.size) if not res.failed[i, j]]
    for i, j in [idx[k] for k in rng.choice(len(idx), 5, replace=False)]:
        X = np.array([z[i], float(apex_speed(heavy, z[i], E))])
        ref = reference_stride(heavy, X, [th[j], 1.0, 1.0], p).X_next[0]
        print(f"cell z = {z[i]:.3f} m, theta_td = {th[j]:+.3f} rad: next apex {res.z_next[i, j]:.7f} m, "
              f"scipy {ref:.7f} m")
        ok = ok and abs(res.z_next[i, j] - ref) < 1e-6
    fails = [(i, j) for i in range(z.size) for j in range(th.size) if res.failed[i, j]][:: 97][:3]
    for i, j in fails:
        X = np.array([z[i], float(apex_speed(heavy, z[i], E))])
        try:
            Xn = reference_stride(heavy, X, [th[j], 1.0, 1.0], p).X_next
            fell = Xn[1] <= 0
        except StepError:
            fell = True
        ok = ok and fell
    i85 = int(np.argmin(np.abs(z - 0.85)))
    print(f"viable states: {res.kernel.sum()} of {z.size}; z = {z[i85]:.3f} m viable: {bool(res.kernel[i85])}")
    ok = ok and bool(res.kernel[i85])

    plt.rcParams.update({"font.size": 20, "axes.titlesize": 22, "axes.titleweight": "bold",
                         "lines.linewidth": 3.5, "lines.markersize": 9, "legend.fontsize": 15})
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    img = np.where(res.failed, 0, np.where(res.viable, 2, 1))
    ax.pcolormesh(np.degrees(th), z, img, cmap=plt.matplotlib.colors.ListedColormap(["0.75", "#f4d58d", "#2a6fb0"]),
                  shading="nearest", vmin=0, vmax=2)
    ax.set_xlabel("touchdown angle theta_td (deg)")
    ax.set_ylabel("apex height z (m)")
    ax.set_title("viability kernel")
    ax.text(0.02, 0.02, "grey: falls   yellow: not viable", transform=ax.transAxes, fontsize=12)
    ax.locator_params(nbins=4)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    print(f"wrote {out}")
    print("OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))

"""Export the controller to C, build it for the host and run it in a control loop.

    MPLBACKEND=Agg python examples/codegen_host_loop.py [OUT.png]

``slipcas.codegen.generate`` writes the TD-SLIP robot's apex controller as plain C (the AAS
deadbeat and the adaptive update of (3.8), no malloc, only libm) with its ``Makefile``;
``make lib`` builds it for this machine (the same sources ``make cortex-m4`` cross-compiles
for the robot).  The shared library is loaded with ctypes and runs 16 strides of adaptive
control: C deadbeat -> robot (here the exact map, with a leg 15 % stiffer than the
controller's first guess) -> C update.  The Python ``AdaptiveController`` with the same
(AAS) predictor and deadbeat runs beside it on the same apexes.  Checks that the C loop's
controls and estimates are the Python ones (to 1e-8, relative), that the apex tracks the
goal within 0.1 % and that the estimate settles; exits non-zero otherwise.  (The AAS
predictor settles a few per cent above the true k on an exact plant: its model error, which
the exact-map predictor removes.)  Needs gcc and make.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import slipcas
from slipcas.codegen import generate
from slipcas.codegen.native import NativeExport
from slipcas.control import AdaptiveController
from slipcas.control.adaptive.update_law import default_bounds


def main(out: str = "codegen_host_loop.png") -> int:
    model = slipcas.TdSlip()  # m = 4 kg, rho0 = 0.225 m
    p_true = np.array([4800.0, 9.0])  # N/m, N s/m: the robot
    p_hat = np.array([4800.0 / 1.15, 9.0])  # the controller's first guess
    goal = np.array([0.30, 1.5])  # m, m/s
    work = Path(tempfile.mkdtemp(prefix="slipcas-c-"))
    try:
        gen = generate(model, work, functions=("deadbeat", "adaptive_update"))
        make = subprocess.run(["make", "-C", str(work), "lib"], capture_output=True, text=True)
        if make.returncode != 0:
            print(make.stdout[-2000:], make.stderr[-2000:])
            print("FAILED: make lib")
            return 1
        lib = next(work.glob("lib*.so"))
        print(f"generated {len(list(work.glob('*.c')))} C files, built {lib.name} "
              f"({lib.stat().st_size // 1024} kB) with make lib")
        c = NativeExport(gen, lib)
        py = AdaptiveController(model, p_hat, predictor="approx", deadbeat="approx", gain=0.5)
        X = np.array([0.29, 1.45])
        apex, k_hat, diff = [X], [p_hat[0]], 0.0
        for stride in range(16):
            (u,), s_db = c.call("deadbeat", X, goal, p_hat)
            u_py = py.control(X, goal)
            X_next = model.step(X, u, p_true)  # the robot
            outs, s_up = c.call("adaptive_update", X, u, X_next, p_hat, default_bounds(p_hat))
            py.observe(X, u, X_next)
            p_hat = outs[0]
            diff = max(diff, float(np.max(np.abs(u - u_py) / np.maximum(np.abs(u_py), 1e-3))),
                       float(np.max(np.abs(p_hat - py.p) / np.abs(py.p))))
            X = X_next
            apex.append(X)
            k_hat.append(p_hat[0])
            print(f"stride {stride:2d}: apex [{X[0]:.4f} m, {X[1]:.4f} m/s], k_hat {p_hat[0]:7.1f} N/m, "
                  f"d_hat {p_hat[1]:.3f} N s/m, status deadbeat {s_db} update {s_up}")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    apex = np.array(apex)
    settle = abs(k_hat[-1] / k_hat[-4] - 1)
    z_err = float(np.max(np.abs(apex[-4:] - goal) / goal))
    print(f"C vs Python controller: max relative difference {diff:.1e}")
    print(f"k_hat settles at {k_hat[-1]:.1f} N/m ({100 * (k_hat[-1] / p_true[0] - 1):+.2f} % vs the "
          f"robot's {p_true[0]:g}; last 3 strides change it by {100 * settle:.3f} %); last 4 apexes "
          f"within {100 * z_err:.3f} % of the goal")
    ok = diff < 1e-8 and settle < 1e-3 and z_err < 1e-3

    plt.rcParams.update({"font.size": 20, "axes.titlesize": 22, "axes.titleweight": "bold",
                         "lines.linewidth": 3.5, "lines.markersize": 9, "legend.fontsize": 15})
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    ax.plot(np.arange(len(k_hat)), k_hat, "o-", ms=7, lw=2, label="k_hat (C update)")
    ax.axhline(p_true[0], color="k", ls="--", lw=1.5, label="robot's k")
    ax.axhline(k_hat[0], color="0.5", ls=":", lw=1.5, label="first guess")
    ax.set_xlabel("stride")
    ax.set_ylabel("k (N/m)")
    ax.set_title("C controller in the loop")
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

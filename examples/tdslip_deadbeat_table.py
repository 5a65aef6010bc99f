"""Build a TD-SLIP deadbeat control table for the thesis' robot (chapter 4: body mass
4 kg, leg rest length 0.225 m; Table 3.3 goal ranges, k = 4800 N/m, d = 9 N s/m), plot
it, save it, load it back and check it: controls interpolated at random off-grid points
must land the exact (scipy) plant within 2 % of the goal (the table inverts the exact map),
and so must every stride of a 12-stride control loop that looks the loaded table up at
each apex.

    MPLBACKEND=Agg python examples/tdslip_deadbeat_table.py [--out DIR] [--points NX NG]

``--points`` sets the grid points per axis of the start apex (default 4) and of the goal
(default 7); fewer build faster (the test suite uses 2 and 4) and interpolate coarser.
"""
from __future__ import annotations

# sphinx_gallery_thumbnail_number = 2
import argparse
from pathlib import Path

import numpy as np

from slipcas import TdSlip
from slipcas.control import DeadbeatTable, build_table
from slipcas.maps.reference import reference_stride


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=".", help="output folder for tdslip_table.{csv,npz,png}")
    ap.add_argument("--points", type=int, nargs=2, default=(4, 7), metavar=("NX", "NG"),
                    help="grid points per axis: start apex (default 4), goal (default 7); each >= 2")
    a = ap.parse_args(argv)
    nx, ng = a.points
    if min(nx, ng) < 2:
        ap.error(f"argument --points: need at least 2 points per axis, got {nx} {ng}")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    robot = TdSlip(m=4.0, rho0=0.225)
    p = (4800.0, 9.0)
    # the robot near its operating point: apex 0.29-0.31 m, 1.45-1.55 m/s; goals in a wider box
    table = build_table(robot, z=(0.29, 0.31, nx), ydot=(1.45, 1.55, nx), z_goal=(0.27, 0.33, ng),
                        ydot_goal=(1.3, 1.7, ng), p=p, map="exact", progress=True)
    csv_path, npz_path = table.save(out / "tdslip_table.csv")
    table.plot(out / "tdslip_table.png")
    info = table.info
    print(f"{info['cells']} cells in {table.build_seconds:.1f} s: {info['newton']} newton, "
          f"{info['nlp']} nlp, {info['infeasible']} infeasible; wrote {csv_path}, {npz_path}, "
          f"{out / 'tdslip_table.png'}")
    lookup = DeadbeatTable.load(npz_path)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(10):
        X = np.array([rng.uniform(0.29, 0.31), rng.uniform(1.45, 1.55)])
        Xg = np.array([rng.uniform(0.28, 0.32), rng.uniform(1.4, 1.6)])
        u = lookup(X, Xg)
        Xn = reference_stride(robot, X, u, p).X_next
        worst = max(worst, float(np.linalg.norm(Xn - Xg) / np.linalg.norm(Xg)))
    print(f"lookup at 10 random off-grid points, exact plant: worst relative apex error {worst:.2e}")
    if worst > 0.02:
        print("CHECK FAILED: lookup error above 2 %")
        return 1
    # the loaded table as the robot's controller: one lookup per apex, 12 strides on the
    # exact (scipy) plant, the goal stepping between two apexes inside the table's box
    X = np.array([0.30, 1.50])
    goals = [np.array([0.295, 1.47]) if (i // 4) % 2 == 0 else np.array([0.305, 1.53]) for i in range(12)]
    apexes, loop_worst = [X], 0.0
    for Xg in goals:
        X = reference_stride(robot, X, lookup(X, Xg), p).X_next
        apexes.append(X)
        loop_worst = max(loop_worst, float(np.linalg.norm(X - Xg) / np.linalg.norm(Xg)))
    print(f"control loop, 12 strides on the exact plant: worst relative apex error {loop_worst:.2e}")
    _plot_loop(np.array(apexes), np.array(goals), out / "tdslip_table_loop.png")
    if loop_worst > 0.02:
        print("CHECK FAILED: loop error above 2 %")
        return 1
    print("check passed")
    return 0


def _plot_loop(apexes: np.ndarray, goals: np.ndarray, path: Path) -> None:
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 20, "axes.titlesize": 22, "axes.titleweight": "bold",
                         "lines.linewidth": 3.5, "lines.markersize": 9, "legend.fontsize": 15})
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    n = np.arange(apexes.shape[0])
    ax.plot(n, apexes[:, 0], "o-", ms=8, lw=2, label="apex height")
    ax.step(n[1:], goals[:, 0], where="mid", color="k", ls="--", lw=1.5, label="goal")
    ax.set_xlabel("stride")
    ax.set_ylabel("apex height (m)")
    ax.set_title("deadbeat table in a loop")
    ax.legend(loc="upper left")
    ax.locator_params(nbins=4)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    print(f"wrote {path}")


if __name__ == "__main__":
    raise SystemExit(main())

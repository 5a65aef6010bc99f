"""Build a TD-SLIP deadbeat control table for the thesis' robot (chapter 4: body mass
4 kg, leg rest length 0.225 m; Table 3.3 goal ranges, k = 4800 N/m, d = 9 N s/m), plot
it, and check it: controls interpolated at random off-grid points must land the exact
(scipy) plant within 2 % of the goal (the table inverts the exact map).

    MPLBACKEND=Agg python examples/tdslip_deadbeat_table.py [--out DIR] [--points NX NG]

``--points`` sets the grid points per axis of the start apex (default 4) and of the goal
(default 7); fewer build faster (the test suite uses 2 and 4) and interpolate coarser.
"""
from __future__ import annotations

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
    print("check passed")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

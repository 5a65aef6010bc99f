"""The TD-SLIP table example runs headless (on a coarse 2 x 2 x 4 x 4 grid, ``--points 2 4``),
passes its own off-grid check, and its table inverts the scipy reference: the controls
stored at grid nodes land the independent plant on the node's goal."""
import csv
import re

import numpy as np
import pytest
from _examples import PNG_MAGIC, run_example

#: the robot and parameters of the example (chapter 4; typed here, not imported from it)
ROBOT = {"m": 4.0, "rho0": 0.225}
P = (4800.0, 9.0)
#: at a node the table's controls solve the exact map; scipy DOP853 lands within 2.3e-10
#: (relative apex error, measured on these 8 nodes); 1e-6 leaves 4 orders for solver and
#: platform and fails on any wrong control, parameter or sign. The example's own off-grid
#: check (interpolation) allows 2 %
NODE_TOL = 1e-6


@pytest.mark.slow  # kept out of the fast suite's 3 minutes; python -m pytest -m slow runs it
def test_tdslip_table_example_lands_the_reference_plant(tmp_path, capsys):
    from slipcas import TdSlip
    from slipcas.maps.reference import reference_stride

    code, printed = run_example("tdslip_deadbeat_table", ["--out", str(tmp_path), "--points", "2", "4"],
                                capsys=capsys)
    assert code == 0 and "check passed" in printed, printed[-3000:]
    for name in ("tdslip_table.csv", "tdslip_table.npz", "tdslip_table.png"):
        assert (tmp_path / name).stat().st_size > 0
    assert (tmp_path / "tdslip_table.png").read_bytes()[:8] == PNG_MAGIC
    cells = re.search(r"^(\d+) cells in \S+ s: (\d+) newton, (\d+) nlp, (\d+) infeasible", printed, re.MULTILINE)
    assert cells and [int(v) for v in cells.groups()] == [64, 64, 0, 0]
    worst = float(re.search(r"worst relative apex error (\S+)", printed).group(1))
    assert worst < 0.02
    with open(tmp_path / "tdslip_table.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 64
    robot = TdSlip(**ROBOT)
    for r in rows[::9]:  # 8 nodes spread over the grid
        X = np.array([float(r["z [m]"]), float(r["ydot [m/s]"])])
        goal = np.array([float(r["z_goal [m]"]), float(r["ydot_goal [m/s]"])])
        u = [float(r["theta_td [rad]"]), float(r["tau0 [N m]"]), float(r["t_f [s]"])]
        assert (float(r["k [N/m]"]), float(r["d [N s/m]"])) == P and r["method"] == "newton"
        X_next = reference_stride(robot, X, u, P).X_next
        assert np.linalg.norm(X_next - goal) / np.linalg.norm(goal) < NODE_TOL, (r, X_next)

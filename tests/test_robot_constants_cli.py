"""The robot's constants reach the CLI's controller and tables: ``--m-leg`` (and
``--torque-profile``) on ``slipcas codegen`` and ``slipcas table``. A robot with 9 % leg
mass run on a table or an export built without it misses its goals by percent; built with
it, the goal is reached on the leg-mass model's own exact map (the reference is that map,
whose leg-mass collision tests/test_leg_mass.py checks against scipy)."""
from __future__ import annotations

import shutil

import numpy as np
import pytest

import slipcas
from slipcas.cli import main
from slipcas.control import Deadbeat
from slipcas.control.deadbeat.table import DeadbeatTable

M_LEG = 0.36  # kg: 9 % of the TD-SLIP's 4 kg
X, GOAL, P = [0.30, 1.50], [0.31, 1.56], [4800.0, 9.0]


def _miss(model, u):
    return np.linalg.norm(model.step(X, u, P) - np.array(GOAL)) / np.linalg.norm(GOAL)


def test_table_with_leg_mass_reaches_the_goal_of_the_robot(tmp_path, capsys):
    out = tmp_path / "td.csv"
    args = ["table", "--model", "tdslip", "--map", "exact", "--z", "0.29", "0.31", "3", "--ydot", "1.45", "1.55", "3",
            "--z-goal", "0.30", "0.32", "3", "--ydot-goal", "1.52", "1.60", "3", "--k", str(P[0]), "--d", str(P[1]),
            "--quiet", "--out"]
    assert main(args + [str(out), "--m-leg", str(M_LEG)]) == 0
    table = DeadbeatTable.load(out.with_suffix(".npz"))
    robot = slipcas.TdSlip(m_leg=M_LEG)
    assert table.model.m_leg == M_LEG and table.constants["m_leg"] == M_LEG
    u = table(X, GOAL)
    # the goal [0.31, 1.56] and the start are table nodes: the exact deadbeat of the robot
    assert _miss(robot, u) < 1e-8
    assert main(args + [str(tmp_path / "massless.csv")]) == 0
    u0 = DeadbeatTable.load(tmp_path / "massless.npz")(X, GOAL)
    assert _miss(robot, u0) > 1e-3  # the leg mass matters at this size


@pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
def test_codegen_with_leg_mass_is_the_robots_deadbeat(tmp_path, capsys):
    from slipcas.codegen.native import NativeExport, compile_objects, link_shared
    from slipcas.codegen.spec import GeneratedCode

    out = tmp_path / "c"
    assert main(["codegen", "--model", "tdslip", "--functions", "deadbeat", "--m-leg", str(M_LEG),
                 "--out", str(out)]) == 0
    robot = slipcas.TdSlip(m_leg=M_LEG)
    from slipcas.codegen import build_exports

    gen = GeneratedCode(out, [], build_exports(robot, ["deadbeat"]), {}, "tdslip")
    objs, _ = compile_objects(gen)
    native = NativeExport(gen, link_shared(gen, objs))
    (u,), status = native.call("deadbeat", X, GOAL, P)
    assert status == 0
    py = Deadbeat(robot, map="approx")(X, GOAL, P)
    np.testing.assert_allclose(u, py, rtol=1e-12, atol=1e-12)
    assert abs(u[1] - Deadbeat(slipcas.TdSlip(), map="approx")(X, GOAL, P)[1]) > 1e-3  # not the massless one


@pytest.mark.parametrize("argv, word", [
    (["codegen", "--model", "tdslip", "--m-leg", "-0.1"], "--m-leg"),
    (["codegen", "--model", "tdslip", "--m-leg", "nan"], "--m-leg"),
    (["table", "--model", "slip", "--m-leg", "inf"], "--m-leg"),
    (["table", "--model", "slip", "--torque-profile", "constant"], "--torque-profile"),
    (["codegen", "--model", "slip", "--torque-profile", "constant"], "--torque-profile"),
])
def test_bad_robot_constants_are_one_line(tmp_path, capsys, argv, word):
    out = tmp_path / ("t.csv" if argv[0] == "table" else "o")
    target = ["--out", str(out)]
    assert main(argv + target) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0] and "Traceback" not in err[0]
    assert not out.exists()

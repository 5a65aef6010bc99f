"""Deadbeat control: the control found by inverting a map makes that map — and, for the
exact map, the independent scipy plant — land on the goal; limits, infeasible goals and
bad inputs are reported, never passed on silently."""
from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest

from slipcas import Slip, TdSlip
from slipcas.control import Deadbeat, DeadbeatLimits, InfeasibleGoal
from slipcas.control.deadbeat.solver import DeadbeatStatus
from slipcas.maps.reference import reference_stride
from slipcas.models.sampling import random_goal_cases


@pytest.fixture(scope="module", params=["slip", "tdslip"])
def model(request):
    return Slip() if request.param == "slip" else TdSlip()


def rel_err(a, b):
    return float(np.linalg.norm(np.asarray(a) - b) / np.linalg.norm(b))


def check_control_form(model, u):
    if model.name == "slip":
        assert u[1] == model.rho0 or u[2] == model.rho0  # one of rho_td, rho_lo is rho0
        assert u[1] <= model.rho0 and u[2] <= model.rho0
    else:
        assert u[2] > 0


def run_approx(model, n, seed):
    db = Deadbeat(model, map="approx")
    fails = []
    for X, Xg, p in random_goal_cases(model, n, seed):
        try:
            res = db.solve(X, Xg, p)
        except InfeasibleGoal as e:
            fails.append(e.reason)
            continue
        check_control_form(model, res.u)
        X_next = model.step(X, res.u, p, approx=True)
        assert rel_err(X_next, Xg) < 1e-10
        if model.name == "tdslip":  # the ramp ends at the predicted liftoff
            t_lo = model.evaluate(X, res.u, p, kind="approx").t_lo
            assert abs(res.u[2] - t_lo) < 1e-9
    return fails


def run_exact(model, n, seed):
    db = Deadbeat(model, map="exact")
    fails = []
    for X, Xg, p in random_goal_cases(model, n, seed):
        try:
            res = db.solve(X, Xg, p)
        except InfeasibleGoal as e:
            fails.append(e.reason)
            continue
        check_control_form(model, res.u)
        assert rel_err(model.step(X, res.u, p), Xg) < 1e-9
        ref = reference_stride(model, X, res.u, p)
        assert rel_err(ref.X_next, Xg) < 1e-9  # the independent Cartesian scipy plant
        if model.name == "tdslip":
            assert abs(res.u[2] - ref.t_lo) < 1e-8
    return fails


def test_approx_deadbeat_hits_goal(model):
    fails = run_approx(model, 40, seed=1)
    assert len(fails) <= 2, fails


def test_exact_deadbeat_hits_goal_on_reference_plant(model):
    fails = run_exact(model, 8, seed=2)
    assert not fails, fails


@pytest.mark.slow
def test_deadbeat_200_draws(model):
    fa = run_approx(model, 200, seed=3)
    fe = run_exact(model, 200, seed=3)
    assert len(fa) <= 10 and len(fe) <= 10, (fa, fe)


def test_slip_branches_are_continuous():
    """Sweeping the goal height down moves the signed leg command through 0 (from a
    short touchdown length to a short latch) without a jump; both branches hit the
    goal on the reference plant."""
    m = Slip()
    db = Deadbeat(m, map="exact")
    X, p = np.array([1.6, 2.5]), np.array([1500.0, 4.0])
    s, prev = [], None
    for zg in np.linspace(1.414, 1.402, 13):
        res = db.solve(X, [zg, 2.5], p)
        s.append(res.command[1])
        assert res.branch == ("inject" if res.command[1] >= 0 else "remove")
        ref = reference_stride(m, X, res.u, p)
        assert rel_err(ref.X_next, [zg, 2.5]) < 1e-9
        if prev is not None:
            assert abs(res.command[1] - prev) < 0.004  # s ~ sqrt(energy) near 0: steep, no jump
        prev = res.command[1]
    assert s[0] > 0 > s[-1]
    assert np.all(np.diff(s) < 0)  # lower goal, less energy: monotone command


def test_remove_branch_latches_short():
    m = Slip()
    res = Deadbeat(m).solve([1.75, 2.75], [1.3, 2.0], [1500.0, 4.0])
    assert res.branch == "remove" and res.u[1] == m.rho0 and res.u[2] < m.rho0 - 0.05


def test_tdslip_braking_torque_for_lower_goal():
    m = TdSlip()
    res = Deadbeat(m).solve([0.34, 1.7], [0.31, 1.45], [4800.0, 5.0])
    assert res.u[1] < 0 and res.branch == "remove"


@pytest.mark.parametrize("name", ["slip", "tdslip"])
def test_unreachable_goal_raises_with_closest_apex(name):
    m = Slip() if name == "slip" else TdSlip()
    X = np.array([1.5, 2.0]) if name == "slip" else np.array([0.3, 1.5])
    p = np.array([1200.0, 8.0]) if name == "slip" else np.array([4800.0, 8.0])
    # far above what the leg shortening (rho_min) / torque limit (tau_max) gives
    goal = X * ([10.0, 1.0] if name == "slip" else [2.5, 1.0])
    db = Deadbeat(m)
    with pytest.raises(InfeasibleGoal) as info:
        db(X, goal, p)
    e = info.value
    assert isinstance(e, ValueError)
    assert e.closest_X is not None and np.all(np.isfinite(e.closest_X))
    assert X[0] < e.closest_X[0] < goal[0]  # got higher, not to the goal
    assert e.error > 1e-3
    # the closest apex is what the map gives for the closest control, within limits
    assert rel_err(m.step(X, e.closest_u, p, approx=True), e.closest_X) < 1e-12
    L = db.limits
    if name == "tdslip":
        assert abs(e.closest_u[1]) <= L.tau_max + 1e-6
    else:
        assert e.closest_u[1] >= L.rho_min - 1e-6
    assert "not reachable" in str(e)


def test_tighter_torque_limit_makes_goal_infeasible():
    m = TdSlip()
    X, Xg, p = [0.3, 1.5], [0.31, 1.55], [4800.0, 8.0]
    u = Deadbeat(m)(X, Xg, p)
    with pytest.raises(InfeasibleGoal):
        Deadbeat(m, limits=DeadbeatLimits(tau_max=0.5 * abs(u[1])))(X, Xg, p)


def test_nlp_fallback_reaches_goal_from_a_poor_start():
    m = TdSlip()
    db = Deadbeat(m)
    X, Xg, p = np.array([0.3, 1.5]), np.array([0.31, 1.55]), np.array([4800.0, 8.0])
    res = db.fallback_solve(X, Xg, p, np.array([-0.9, 0.0, 0.25]), "forced")
    assert res.method == "nlp"
    assert rel_err(m.step(X, res.u, p, approx=True), Xg) < 1e-10


@pytest.mark.parametrize(
    "args, name",
    [
        (([np.nan, 2.0], [1.5, 2.0], [1000, 5]), "X"),
        (([1.5, 2.0, 3.0], [1.5, 2.0], [1000, 5]), "X"),
        (([1.5, 2.0], [1.5], [1000, 5]), "X_goal"),
        (([1.5, 2.0], [1.5, np.inf], [1000, 5]), "X_goal"),
        (([1.5, 2.0], [0.0, 2.0], [1000, 5]), "X_goal[z]"),
        (([1.5, 2.0], [-1.0, 2.0], [1000, 5]), "X_goal[z]"),
        (([0.0, 2.0], [1.5, 2.0], [1000, 5]), "X[z]"),
        (([1.5, 2.0], [1.5, 2.0], [0.0, 5]), "p[k]"),
        (([1.5, 2.0], [1.5, 2.0], [-10.0, 5]), "p[k]"),
        (([1.5, 2.0], [1.5, 2.0], [1000, -1]), "p[d]"),
        (([1.5, 2.0], [1.5, 2.0], [1000, np.nan]), "p"),
    ],
)
def test_bad_inputs_raise_value_error(args, name):
    db = Deadbeat(Slip())
    with pytest.raises(ValueError) as info:
        db(*args)
    assert not isinstance(info.value, InfeasibleGoal)
    assert name in str(info.value)


def test_bad_constructor_arguments():
    with pytest.raises(ValueError, match="map"):
        Deadbeat(Slip(), map="nope")
    with pytest.raises(ValueError, match="tau_max"):
        Deadbeat(TdSlip(), limits=DeadbeatLimits(tau_max=-1))
    with pytest.raises(ValueError, match="theta_min"):
        Deadbeat(Slip(), limits=DeadbeatLimits(theta_min=0.5, theta_max=0.1))
    with pytest.raises(ValueError, match="option"):
        Deadbeat(Slip(), map="approx", no_such_option=1)


def test_function_status_flags_failure(model, tmp_path):
    db = Deadbeat(model)
    f = db.function()
    assert f.name_in() == ["X", "X_goal", "p"] and f.name_out() == ["u", "status"]
    r = model.ranges
    X = np.array([np.mean(r["z"]), np.mean(r["ydot"])])
    p = np.array([np.mean(r["k"]), 8.0])
    u, status = f(X, X * 1.01, p)
    assert int(status) == DeadbeatStatus.OK
    assert rel_err(model.step(X, np.asarray(u).ravel(), p, approx=True), X * 1.01) < 1e-10
    assert int(f(X, X * [10.0, 1.0], p)[1]) != 0
    assert int(f([math.nan, X[1]], X, p)[1]) == DeadbeatStatus.INVALID_INPUT
    assert int(f(X, X, [-1.0, 1.0])[1]) == DeadbeatStatus.INVALID_INPUT
    gen = ca.CodeGenerator("deadbeat_gen.c", {"with_header": True})  # code-generatable (no Ipopt)
    gen.add(f)
    gen.generate(str(tmp_path) + "/")
    assert (tmp_path / "deadbeat_gen.c").stat().st_size > 0


def test_compiled_path_matches_goal():
    pytest.importorskip("ctypes")
    from slipcas.backends.compiled import compiler

    try:
        compiler()
    except RuntimeError:
        pytest.skip("no C compiler")
    m = Slip()
    db = Deadbeat(m, compiled=True)
    X, Xg, p = [1.5, 2.0], [1.52, 2.05], [1200.0, 8.0]
    res = db.solve(X, Xg, p)
    assert res.method == "newton"
    assert rel_err(m.step(X, res.u, p, approx=True), Xg) < 1e-10

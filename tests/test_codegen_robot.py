"""The robot-loop C exports (slipcas.codegen.robot_exports) compiled and compared with Python:
apex_estimate against slipcas.estimation.apex_from_flight, the exact deadbeat, the
exact-map update, the whole 'exact' controller step and the rls / ekf estimators against
the Python controller, to 1e-10; their statuses; example_main."""
from __future__ import annotations

import math
import shutil
import subprocess

import numpy as np
import pytest

import slipcas
from slipcas.codegen import generate
from slipcas.codegen.native import build_native
from slipcas.codegen.robot_exports import APEX_WINDOW, ApexStatus
from slipcas.estimation import apex_from_flight

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")
TOL = 1e-10


def _flight(rng, n, W=APEX_WINDOW, g=9.81):
    t = 0.2 + np.arange(W) / 1000.0 + rng.uniform(0, 1e-3)
    s = t - t[0]
    y = 3.0 + 1.4 * s + 2e-4 * rng.standard_normal(W)
    z = 0.2 + 1.0 * s - 0.5 * g * s**2 + 2e-4 * rng.standard_normal(W)
    return t, y, z


@pytest.fixture(scope="module")
def apex_native(tmp_path_factory):
    model = slipcas.TdSlip()
    gen = generate(model, tmp_path_factory.mktemp("cg_apex"), functions=("apex_estimate",), example=False)
    native, warns = build_native(gen, casadi_flags=("-std=c99", "-O1"))
    return model, native, warns


def test_apex_estimate_function_matches_python():
    """The CasADi Function the C is generated from (VM), against apex_from_flight."""
    from slipcas.codegen.robot_exports import apex_estimate_function

    f = apex_estimate_function(9.81, 32)
    rng = np.random.default_rng(8)
    for n in (6, 20, 32):
        t, y, z = _flight(rng, n, W=32)
        out = f(t=t, y=y, z=z, n=n)
        ref = apex_from_flight(t[:n], y[:n], z[:n])
        assert int(out["status"]) == 0
        assert np.max(np.abs(np.asarray(out["X"]).ravel() - ref.X)) <= TOL
    assert int(f(t=t, y=y, z=z, n=5)["status"]) == ApexStatus.TOO_FEW


@pytest.mark.slow  # the 128-sample window is 1 MB of C
def test_apex_estimate_matches_python(apex_native):
    model, native, warns = apex_native
    assert warns["slipcas_tdslip.c"] == ""
    rng = np.random.default_rng(3)
    worst, compared = 0.0, 0
    for _ in range(25):
        n = int(rng.integers(20, APEX_WINDOW + 1))
        t, y, z = _flight(rng, n)
        (X, cov, t_apex), status = native.call("apex_estimate", t, y, z, [n])
        assert status == ApexStatus.OK
        ref = apex_from_flight(t[:n], y[:n], z[:n], g=model.g)
        if ref.rejected.size:  # the C fit has no outlier rejection
            continue
        compared += 1
        worst = max(worst, np.max(np.abs(X - ref.X)), abs(t_apex[0] - ref.t_apex))
        assert np.allclose(cov.reshape(2, 2, order="F"), ref.cov, rtol=1e-9, atol=0)
    assert compared >= 20 and worst <= TOL


@pytest.mark.slow
def test_apex_estimate_statuses(apex_native):
    _, native, _ = apex_native
    rng = np.random.default_rng(4)
    t, y, z = _flight(rng, 50)
    for n, st in ((5, ApexStatus.TOO_FEW), (APEX_WINDOW + 1, ApexStatus.TOO_FEW), (0, ApexStatus.TOO_FEW)):
        (X, cov, ta), s = native.call("apex_estimate", t, y, z, [n])
        assert s == st and np.all(X == 0)
    zb = z.copy()
    zb[10] = math.nan
    assert native.call("apex_estimate", t, y, zb, [50])[1] == ApexStatus.NOT_FINITE
    assert native.call("apex_estimate", t, y, zb, [10])[1] == ApexStatus.OK  # the NaN is past n
    tb = t.copy()
    tb[20] = tb[19]
    assert native.call("apex_estimate", tb, y, z, [50])[1] == ApexStatus.BAD_TIMES


@pytest.fixture(scope="module")
def exact_native(tmp_path_factory):
    model = slipcas.TdSlip()
    gen = generate(model, tmp_path_factory.mktemp("cg_exact_robot"),
                   functions=("exact_map", "apex_estimate", "exact_deadbeat", "exact_update", "exact_step",
                              "rls_update", "ekf_update"))
    native, warns = build_native(gen, casadi_flags=("-std=c99", "-O0"))
    return model, gen, native


def _cases(model, rng, n):
    out = []
    for _ in range(n):
        p_true = np.array([rng.uniform(4200, 5400), rng.uniform(3, 15)])
        p_hat = p_true * rng.uniform(0.85, 1.15, 2)
        X = np.array([rng.uniform(0.26, 0.34), rng.uniform(1.25, 1.75)])
        goal = np.array([rng.uniform(0.26, 0.34), rng.uniform(1.25, 1.75)])
        out.append((X, goal, p_true, p_hat))
    return out


@pytest.mark.slow  # compiles the exact deadbeat, update, step and estimators (~1 min)
def test_exact_controller_in_c_matches_python(exact_native):
    from slipcas.control import AdaptiveController, Deadbeat

    model, gen, native = exact_native
    opts = {"looped": True}
    db = Deadbeat(model, map="exact", map_options=opts)
    rng = np.random.default_rng(11)
    worst, n_ok = 0.0, 0
    for X, goal, p_true, p_hat in _cases(model, rng, 12):
        bounds = np.array([[0.01 * p_hat[0], 100 * p_hat[0]], [0.0, 100 * max(p_hat[1], 1)]])
        nan_v = np.full(db.n, np.nan)
        (u, v), s = native.call("exact_deadbeat", X, goal, p_hat, nan_v)
        assert np.all(np.isfinite(u))
        if s != 0:
            assert np.all(np.isnan(v))
            continue
        n_ok += 1
        worst = max(worst, np.max(np.abs(u - db(X, goal, p_hat))))
        # warm-started from the last stride's unknowns: the same control as Python's warm start
        (u_w, v_w), s_w = native.call("exact_deadbeat", X, goal, p_hat, v)
        assert s_w == 0
        worst = max(worst, np.max(np.abs(u_w - db.solve(X, goal, p_hat, previous=v).u)), np.max(np.abs(u_w - u)))
        X_next = model.step(X, u, p_true)
        ctl = AdaptiveController(model, p_hat, predictor="exact", deadbeat="exact", exact_options=opts,
                                 bounds=bounds, compiled=False)
        outs, su = native.call("exact_update", X, u, X_next, p_hat, bounds)
        info = ctl.observe(X, u, X_next)
        assert su == 0 and info.status == "updated"
        worst = max(worst, np.max(np.abs(outs[0] - info.p_after) / np.abs(info.p_after)))
        for v_prev in (nan_v, v):  # first stride; warm start from the last stride's unknowns
            (u2, p_new, ust, v2), s2 = native.call("exact_step", X_next, goal, X, u, p_hat, bounds, v_prev)
            if s2 == 0:
                ref = db.solve(X_next, goal, info.p_after, previous=None if v_prev is nan_v else v_prev)
                worst = max(worst, np.max(np.abs(p_new - info.p_after) / np.abs(info.p_after)),
                            np.max(np.abs(u2 - ref.u)), np.max(np.abs(v2 - ref.command)))
        for kind in ("ekf", "rls"):
            R = np.diag([1e-8, 1e-6])
            est = AdaptiveController(model, p_hat, predictor="exact", exact_options=opts, bounds=bounds,
                                     estimator=kind, compiled=False)
            P0, Q = est._cov_estimator.P.copy(), est._cov_estimator.Q.copy()
            est._cov_estimator.R_X = R  # the C export takes R_X as an input
            info = est.observe(X, u, X_next, X_cov=R)
            outs, se = native.call(f"{kind}_update", X, u, X_next, R, R, p_hat, P0, bounds, Q)
            assert se == 0 and info.status == "updated"
            worst = max(worst, np.max(np.abs(outs[0] - info.p_after) / np.abs(info.p_after)),
                        np.max(np.abs(outs[1].reshape(2, 2, order="F") - info.p_cov) / np.abs(info.p_cov).max()))
    print(f"\nC vs Python: {n_ok} strides, worst relative difference {worst:.2e}")
    assert n_ok >= 8 and worst <= TOL, (n_ok, worst)


@pytest.mark.slow
def test_exact_c_statuses_and_example_main(exact_native):
    model, gen, native = exact_native
    X, goal, p = np.array([0.3, 1.5]), np.array([0.3, 1.5]), np.array([4800.0, 8.0])
    (u, v), s = native.call("exact_deadbeat", [math.nan, 1.5], goal, p, [math.nan] * 3)
    assert s != 0 and np.array_equal(u, model.fallback_control())  # finite fallback
    assert np.all(np.isnan(v))  # so that the next call starts from the AAS solution
    (u, v), s = native.call("exact_deadbeat", X, goal, p, [0.0, math.inf, 0.1])  # a bad warm start: ignored
    (u_cold, v_cold), s_cold = native.call("exact_deadbeat", X, goal, p, [math.nan] * 3)
    assert s == s_cold == 0 and np.array_equal(u, u_cold) and np.array_equal(v, v_cold)
    (u, v), s = native.call("exact_deadbeat", X, goal, p, [1.4, -50.0, 5.0])  # a warm start that fails
    assert s == 0 and np.max(np.abs(u - u_cold)) < 1e-10  # falls back to the AAS start
    bounds = np.array([[48.0, 480000.0], [0.0, 800.0]])
    bad_P = np.array([[1.0, 2.0], [2.0, 1.0]])
    outs, se = native.call("ekf_update", X, [-0.3, 3.0, 0.09], X, np.eye(2) * 1e-8, np.zeros((2, 2)), p, bad_P,
                           bounds, np.zeros((2, 2)))
    assert se == 8 and np.array_equal(outs[0], p)  # INVALID_COVARIANCE: nothing changes
    r = subprocess.run(["make", "-C", str(gen.out_dir), "example_main", "CASADI_CFLAGS=-std=c99 -O0"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    run = subprocess.run([str(gen.out_dir / "example_main")], capture_output=True, text=True)
    assert run.returncode == 0
    lines = dict(ln.split(" ", 1) for ln in run.stdout.splitlines())
    for key in ("exact_deadbeat_status", "exact_step_status", "ekf_update_status", "apex_estimate_status"):
        assert lines[key] == "0", (key, run.stdout)


def test_exact_deadbeat_export_warm_start_on_the_vm():
    """The exported exact deadbeat (CasADi VM, no compiler): warm-started from the last
    stride's unknowns it gives the cold solve's control; a non-finite v_prev is the first
    stride; a failed solve returns the fallback control and NaN unknowns, so that the next
    call does not start from them."""
    from slipcas.codegen.exports import build_exports
    from slipcas.control import Deadbeat

    model = slipcas.Slip()
    (exp,) = build_exports(model, functions=("exact_deadbeat",))
    f = exp.function
    assert [f.name_in(i) for i in range(f.n_in())] == ["X", "X_goal", "p", "v_prev"]
    assert [f.name_out(i) for i in range(f.n_out())] == ["u", "v", "status"]
    X, goal, p = np.array([1.5, 2.0]), np.array([1.55, 2.1]), np.array([1200.0, 8.0])
    u0, v0, s0 = (np.asarray(o, dtype=float).ravel() for o in f(X, goal, p, [math.nan] * 2))
    assert s0[0] == 0
    ref = Deadbeat(model, map="exact").solve(X, goal, p)
    assert np.max(np.abs(u0 - ref.u)) <= TOL
    X2 = X + np.array([0.004, -0.01])  # the next apex: start from this stride's unknowns
    u1, v1, s1 = (np.asarray(o, dtype=float).ravel() for o in f(X2, goal, p, v0))
    assert s1[0] == 0 and np.max(np.abs(u1 - Deadbeat(model, map="exact").solve(X2, goal, p).u)) <= TOL
    for bad in ([math.inf, 0.0], [math.nan, 0.05]):  # not finite: the AAS start, same numbers
        u2, v2, s2 = (np.asarray(o, dtype=float).ravel() for o in f(X2, goal, p, bad))
        assert s2[0] == 0 and np.max(np.abs(u2 - u1)) <= TOL
    u3, v3, s3 = (np.asarray(o, dtype=float).ravel() for o in f([math.nan, 2.0], goal, p, v0))
    assert s3[0] != 0 and np.array_equal(u3, model.fallback_control()) and np.all(np.isnan(v3))

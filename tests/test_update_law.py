"""The update law (3.8) of control/adaptive/update_law.py, the one copy that ``adaptive_update``
(study engine, C export) and ``AdaptiveController.observe`` both evaluate, against
references written apart from it:

* the law by hand in numpy (LAPACK SVD and solve, not the closed forms of the Function) on
  a Jacobian by central differences of the predictor map: of the scipy reference stride
  for the exact predictor, of the AAS map evaluated numerically for the AAS predictor;
* damped least squares in closed form from a constructed SVD;
* each guard triggered by a constructed input, with the expected outcome worked out by
  hand (tests/test_update_law_reference.py)."""
from __future__ import annotations

import math

import numpy as np
import pytest

import slipcas
from slipcas.control.adaptive.controller import AdaptiveController
from slipcas.control.adaptive.update_law import (
    DEFAULT_MAP_OPTIONS,
    STATUS_TEXT,
    UpdateStatus,
    default_bounds,
    update_function,
)
from slipcas.maps.reference import central_differences, reference_jacobian, reference_stride


def _strides(model, rng, n):
    """Random (X, u, X_next, p_hat): deadbeat controls for a guessed estimate, the
    measured apex from the exact map at other true parameters (independent of the
    update law under test)."""
    r = model.ranges
    ctl = AdaptiveController(model, [np.mean(r["k"]), np.mean(r["d"])], compiled=False)
    out = []
    while len(out) < n:
        X = np.array([rng.uniform(*r["z"]), rng.uniform(*r["ydot"])])
        goal = np.array([rng.uniform(*r["z"]), rng.uniform(*r["ydot"])])
        p_true = np.array([rng.uniform(*r["k"]), rng.uniform(*r["d"])])
        p_hat = p_true * rng.uniform(0.8, 1.2, 2)
        ctl.p = p_hat
        try:
            u = ctl.control(X, goal)
            X_next = model.step(X, u, p_true)
        except (ValueError, slipcas.StepError):
            continue
        out.append((X, u, X_next, p_hat))
    return out


def _hand_law(X_pred, J, X_next, p, bounds, gain=0.5, max_rel_step=0.5, rcond=1e-6):
    """(3.8) with the guards' step handling, by hand: LAPACK SVD, numpy solve."""
    e = X_next - X_pred
    scale = np.maximum(np.abs(p), 1.0)
    Js = J * scale
    s = np.linalg.svd(Js, compute_uv=False)
    if s[1] >= rcond * s[0]:
        dq, lam, status = np.linalg.solve(Js, e), 0.0, UpdateStatus.UPDATED
    else:
        lam = rcond * s[0]
        dq, status = np.linalg.solve(Js.T @ Js + lam**2 * np.eye(2), Js.T @ e), UpdateStatus.DAMPED
    step = gain * dq * scale
    ratio = np.max(np.abs(step) / (max_rel_step * np.maximum(np.abs(p), [0.0, 1.0])))
    limited = ratio > 1
    step = step / ratio if limited else step
    new = np.clip(p + step, bounds[:, 0], bounds[:, 1])
    limited = limited or bool(np.any(new != p + step))
    return {"status": status, "p_new": new, "e": e, "cond": s[0] / s[1], "damping": lam, "limited": limited}


def _check(model, predictor, cases, reference, rtol_p, **options):
    """observe() and adaptive_update, each against ``reference(X, u, p) -> (X_pred, J)``
    pushed through :func:`_hand_law`. The tolerance on ``p_new`` follows from the finite
    differences' accuracy (a Jacobian error ``dJ`` moves the step by ``dJ/J`` of itself)."""
    f = update_function(model, predictor, **options)
    for X, u, X_next, p_hat in cases:
        bounds = np.asarray(options.get("bounds", default_bounds(p_hat)), dtype=float)
        X_pred_ref, J_ref = reference(X, u, p_hat)
        law = {k: v for k, v in options.items() if k in ("gain", "max_rel_step", "rcond")}
        want = _hand_law(X_pred_ref, J_ref, X_next, p_hat, bounds, **law)
        ctl = AdaptiveController(model, p_hat, predictor=predictor, compiled=False, **options)
        info = ctl.observe(X, u, X_next)
        args = [X, u, X_next, p_hat] + ([] if "bounds" in options else [bounds])
        res = f(*args)
        got_fn = {"status": int(res[3]), "p_new": np.asarray(res[0]).ravel(), "e": np.asarray(res[1]).ravel(),
                  "J": np.asarray(res[2]), "cond": float(res[5]), "damping": float(res[6]),
                  "limited": bool(float(res[8]))}
        got_obs = {"status": info.status, "p_new": info.p_after, "e": info.error, "J": info.jacobian,
                   "cond": info.cond, "damping": info.damping, "limited": info.limited}
        for got, status in ((got_fn, int(want["status"])), (got_obs, STATUS_TEXT[want["status"]])):
            assert got["status"] == status
            np.testing.assert_allclose(got["p_new"], want["p_new"], rtol=rtol_p, atol=1e-12)
            np.testing.assert_allclose(got["e"], want["e"], rtol=1e-6, atol=1e-9)
            np.testing.assert_allclose(got["J"], J_ref, rtol=2e-5, atol=1e-9)
            assert got["cond"] == pytest.approx(want["cond"], rel=1e-4)
            assert got["damping"] == pytest.approx(want["damping"], rel=1e-4, abs=1e-15)
            assert got["limited"] == want["limited"]
        np.testing.assert_allclose(info.p_after - info.p_before, info.step, rtol=1e-12, atol=1e-12)
    return f


def _aas_reference(model):
    """The AAS map evaluated numerically; its Jacobian by central differences."""
    amap = model.approx_map(**DEFAULT_MAP_OPTIONS[model.name])

    def g(X, u, p):
        return np.asarray(amap(X=X, u=u, p=p)["X_next"]).ravel()

    return lambda X, u, p: (g(X, u, p), central_differences(lambda q: g(X, u, q), p, 1e-6))


def _scipy_reference(model):
    """The scipy ``solve_ivp`` stride at tight tolerance; its Jacobian by central differences."""
    return lambda X, u, p: (reference_stride(model, X, u, p).X_next, reference_jacobian(model, X, u, p))


@pytest.mark.parametrize("name", ["slip", "tdslip"])
def test_aas_update_is_eq_3_8_on_finite_difference_jacobian(name):
    model = slipcas.Slip() if name == "slip" else slipcas.TdSlip()
    cases = _strides(model, np.random.default_rng(1), 12)
    _check(model, "approx", cases, _aas_reference(model), rtol_p=1e-6)


def test_exact_update_is_eq_3_8_on_scipy_reference(slip):
    cases = _strides(slip, np.random.default_rng(2), 4)
    _check(slip, "exact", cases, _scipy_reference(slip), rtol_p=1e-5)


def test_guards_on_real_strides(slip):
    """adaptive_update and observe on real strides, each guard triggered, the expected
    outcome from the hand law (or, for skips, the unchanged estimate)."""
    rng = np.random.default_rng(3)
    base = _strides(slip, rng, 4)
    ref = _aas_reference(slip)
    X, u, Xn, p = base[0]
    f = update_function(slip, "approx")
    cases_nan = [(X, u, np.array([np.nan, Xn[1]]), p, UpdateStatus.SKIP_MEASUREMENT),
                 (X, u, np.array([Xn[0], np.inf]), p, UpdateStatus.SKIP_MEASUREMENT),
                 (np.array([np.nan, X[1]]), u, Xn, p, UpdateStatus.SKIP_PREDICTION),
                 (X, np.array([u[0], np.nan, u[2]]), Xn, p, UpdateStatus.SKIP_PREDICTION)]
    for X_, u_, Xn_, p_, code in cases_nan:  # skipped: the estimate is untouched, never NaN
        res = f(X_, u_, Xn_, p_, default_bounds(p_))
        assert int(res[3]) == code
        np.testing.assert_array_equal(np.asarray(res[0]).ravel(), p_)
        assert np.all(np.isnan(np.asarray(res[1])))  # no prediction error without both apexes
        info = AdaptiveController(slip, p_, compiled=False).observe(X_, u_, Xn_)
        assert info.status == STATUS_TEXT[code] and info.skipped
        np.testing.assert_array_equal(info.p_after, p_)
    # ill-conditioned Jacobian: any J is "ill-conditioned" at rcond = 0.9 -> damped step
    _check(slip, "approx", base, ref, rtol_p=1e-6, rcond=0.9)
    f = update_function(slip, "approx", rcond=0.9)
    assert {int(f(*c, default_bounds(c[3]))[3]) for c in base} == {UpdateStatus.DAMPED}
    # step cap: a large measurement error with a tiny max_rel_step
    big = [(X_, u_, Xn_ + np.array([0.05, -0.1]), p_) for X_, u_, Xn_, p_ in base]
    _check(slip, "approx", big, ref, rtol_p=1e-6, max_rel_step=0.01)
    f = update_function(slip, "approx", max_rel_step=0.01)
    assert all(float(f(*c, default_bounds(c[3]))[8]) == 1 for c in big)
    # bound clipping: a tight box around each estimate (constants built into the Function)
    for X_, u_, Xn_, p_ in big:
        b = [[p_[0] * 0.999, p_[0] * 1.001], [p_[1] * 0.999, p_[1] * 1.001]]
        f = _check(slip, "approx", [(X_, u_, Xn_, p_)], ref, rtol_p=1e-9, bounds=b)
        p_new = np.asarray(f(X_, u_, Xn_, p_)[0]).ravel()
        assert np.all(p_new >= np.array(b)[:, 0]) and np.all(p_new <= np.array(b)[:, 1])
        assert np.any(np.isclose(p_new, np.array(b)[:, 0]) | np.isclose(p_new, np.array(b)[:, 1]))


def test_disabled_reports_without_updating(tdslip):
    cases = _strides(tdslip, np.random.default_rng(4), 3)
    ref = _aas_reference(tdslip)
    f = update_function(tdslip, "approx", adapt=False)
    for X, u, Xn, p in cases:
        X_pred, J = ref(X, u, p)
        res = f(X, u, Xn, p, default_bounds(p))
        assert int(res[3]) == UpdateStatus.DISABLED
        np.testing.assert_array_equal(np.asarray(res[0]).ravel(), p)
        np.testing.assert_allclose(np.asarray(res[1]).ravel(), Xn - X_pred, rtol=1e-6, atol=1e-9)
        s = np.linalg.svd(J * np.maximum(np.abs(p), 1.0), compute_uv=False)
        assert float(res[5]) == pytest.approx(s[0] / s[1], rel=1e-4)
        assert float(res[6]) == 0.0 and float(res[8]) == 0.0
        info = AdaptiveController(tdslip, p, adapt=False, compiled=False).observe(X, u, Xn)
        assert info.status == "disabled" and info.cond == pytest.approx(s[0] / s[1], rel=1e-4)
        np.testing.assert_array_equal(info.p_after, p)


def test_code_generates_without_callbacks(slip, tmp_path):
    import casadi as ca

    f = update_function(slip, "approx", bounds=[[100.0, 5000.0], [0.0, 50.0]])
    assert f.name() == "adaptive_update"
    assert f.name_in() == ["X", "u", "X_next", "p_hat"]
    assert f.name_out()[:4] == ["p_new", "e", "J", "status"]
    gen = ca.CodeGenerator("adaptive_update.c", {"with_header": True})
    gen.add(f)
    gen.generate(str(tmp_path) + "/")
    text = (tmp_path / "adaptive_update.c").read_text()
    assert "adaptive_update" in text and "ipopt" not in text.lower()


def test_bad_options_raise(slip):
    with pytest.raises(ValueError, match="gain"):
        update_function(slip, gain=0.0)
    with pytest.raises(ValueError, match="predictor"):
        update_function(slip, predictor="nope")
    with pytest.raises(ValueError, match="bounds"):
        update_function(slip, bounds=[[1.0, 0.5], [0.0, 1.0]])


#: bounds the Python controller refuses (ValueError) and the Function reports as
#: INVALID_BOUNDS; rows k, d; columns min, max
_BAD_BOUNDS = [
    [[100.0, -1.0], [0.0, 50.0]],  # k_max < 0 (before: status 0, k_new = -1)
    [[100.0, 5000.0], [0.0, -1.0]],  # d_max < 0
    [[0.0, 5000.0], [0.0, 50.0]],  # k_min = 0
    [[6000.0, 5000.0], [0.0, 50.0]],  # k_min > k_max
    [[100.0, 5000.0], [-1.0, 50.0]],  # d_min < 0
    [[100.0, 5000.0], [20.0, 20.0]],  # d_min = d_max
    [[100.0, math.inf], [0.0, 50.0]],  # not finite
    [[100.0, 5000.0], [math.nan, 50.0]],
]


@pytest.mark.parametrize("bounds", _BAD_BOUNDS)
def test_invalid_bounds_status_like_the_controller_refuses(slip, bounds):
    X, u, X_next, p_hat = _strides(slip, np.random.default_rng(8), 1)[0]
    with pytest.raises(ValueError, match="bounds"):
        AdaptiveController(slip, p_hat, bounds=bounds, compiled=False)
    with pytest.raises(ValueError, match="bounds"):
        update_function(slip, bounds=bounds)
    f = update_function(slip, "approx")  # bounds as an input, as exported to C
    res = f(X, u, X_next, p_hat, np.array(bounds))
    assert int(res[3]) == UpdateStatus.INVALID_BOUNDS
    np.testing.assert_array_equal(np.asarray(res[0]).ravel(), p_hat)  # estimate unchanged
    assert STATUS_TEXT[int(res[3])] == "invalid_bounds"


@pytest.mark.parametrize("p_bad", [[math.nan, 5.0], [-100.0, 5.0], [1e9, 5.0], [1000.0, -1.0]])
def test_estimate_outside_bounds_is_refused(slip, p_bad):
    X, u, X_next, p_hat = _strides(slip, np.random.default_rng(8), 1)[0]
    f = update_function(slip, "approx")
    res = f(X, u, X_next, np.array(p_bad), default_bounds(p_hat))
    assert int(res[3]) == UpdateStatus.INVALID_ESTIMATE
    got = np.asarray(res[0]).ravel()
    np.testing.assert_array_equal(np.isnan(got), np.isnan(p_bad))
    np.testing.assert_array_equal(got[~np.isnan(got)], np.array(p_bad)[~np.isnan(got)])

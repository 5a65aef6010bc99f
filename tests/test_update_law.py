"""``adaptive_update`` (control/update_law.py) equals ``AdaptiveController.observe`` on
random strides and on every guard: ill-conditioned Jacobian (damped step), step cap,
bound clipping, non-finite measurement and state, disabled adaptation."""
from __future__ import annotations

import math

import numpy as np
import pytest

import slipcas
from slipcas.control.adaptive import AdaptiveController
from slipcas.control.update_law import STATUS_TEXT, UpdateStatus, default_bounds, update_function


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


def _compare(model, predictor, cases, **options):
    f = update_function(model, predictor, **options)
    for X, u, X_next, p_hat in cases:
        ctl = AdaptiveController(model, p_hat, predictor=predictor, compiled=False,
                                 **{k: v for k, v in options.items() if k != "adapt"},
                                 adapt=options.get("adapt", True))
        info = ctl.observe(X, u, X_next)
        args = [X, u, X_next, p_hat]
        if "bounds" not in options:
            args.append(default_bounds(p_hat))
        res = f(*args)
        p_new, e, J, status = (np.asarray(v.full()).ravel() if i != 2 else np.asarray(v.full())
                               for i, v in enumerate(res[:4]))
        cond, lam, limited = float(res[5]), float(res[6]), bool(float(res[8]))
        assert STATUS_TEXT[int(status[0])] == info.status
        np.testing.assert_allclose(p_new, info.p_after, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(e, info.error, rtol=1e-7, atol=1e-13, equal_nan=True)
        if np.all(np.isfinite(info.jacobian)):
            np.testing.assert_allclose(J, info.jacobian, rtol=1e-8, atol=1e-14)
        if math.isfinite(info.cond):
            assert cond == pytest.approx(info.cond, rel=1e-6)
        assert lam == pytest.approx(info.damping, rel=1e-9, abs=1e-15)
        assert limited == info.limited
    return f


@pytest.mark.parametrize("name", ["slip", "tdslip"])
def test_random_strides_match_observe(name):
    model = slipcas.Slip() if name == "slip" else slipcas.TdSlip()
    cases = _strides(model, np.random.default_rng(1), 12)
    _compare(model, "approx", cases)


def test_exact_predictor_matches_observe(slip):
    cases = _strides(slip, np.random.default_rng(2), 4)
    _compare(slip, "exact", cases)


def test_guards_match_observe(slip):
    rng = np.random.default_rng(3)
    base = _strides(slip, rng, 4)
    X, u, Xn, p = base[0]
    cases_nan = [(X, u, np.array([np.nan, Xn[1]]), p), (X, u, np.array([Xn[0], np.inf]), p),
                 (np.array([np.nan, X[1]]), u, Xn, p), (X, np.array([u[0], np.nan, u[2]]), Xn, p)]
    f = _compare(slip, "approx", cases_nan)
    codes = [int(f(X_, u_, Xn_, p_, default_bounds(p_))[3]) for X_, u_, Xn_, p_ in cases_nan]
    assert codes == [UpdateStatus.SKIP_MEASUREMENT] * 2 + [UpdateStatus.SKIP_PREDICTION] * 2
    for X_, u_, Xn_, p_ in cases_nan:  # skipped: the estimate is untouched, never NaN
        np.testing.assert_array_equal(np.asarray(f(X_, u_, Xn_, p_, default_bounds(p_))[0]).ravel(), p_)
    # ill-conditioned Jacobian: any J is "ill-conditioned" at rcond = 0.9 -> damped step
    f = _compare(slip, "approx", base, rcond=0.9)
    assert {int(f(*c, default_bounds(c[3]))[3]) for c in base} == {UpdateStatus.DAMPED}
    # step cap: a large measurement error with a tiny max_rel_step
    big = [(X_, u_, Xn_ + np.array([0.05, -0.1]), p_) for X_, u_, Xn_, p_ in base]
    f = _compare(slip, "approx", big, max_rel_step=0.01)
    assert all(float(f(*c, default_bounds(c[3]))[8]) == 1 for c in big)
    # bound clipping: a tight box around each estimate (constants built into the Function)
    for X_, u_, Xn_, p_ in big:
        b = [[p_[0] * 0.999, p_[0] * 1.001], [p_[1] * 0.999, p_[1] * 1.001]]
        f = _compare(slip, "approx", [(X_, u_, Xn_, p_)], bounds=b)
        p_new = np.asarray(f(X_, u_, Xn_, p_)[0]).ravel()
        assert np.all(p_new >= np.array(b)[:, 0]) and np.all(p_new <= np.array(b)[:, 1])
        assert np.any(np.isclose(p_new, np.array(b)[:, 0]) | np.isclose(p_new, np.array(b)[:, 1]))


def test_disabled_reports_without_updating(tdslip):
    cases = _strides(tdslip, np.random.default_rng(4), 3)
    f = _compare(tdslip, "approx", cases, adapt=False)
    for c in cases:
        res = f(*c, default_bounds(c[3]))
        assert int(res[3]) == UpdateStatus.DISABLED
        np.testing.assert_array_equal(np.asarray(res[0]).ravel(), c[3])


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

"""The update law (control/adaptive/update_law.py ``law_function``) on constructed 2 x 2 inputs whose
outcome is worked out by hand: the plain step (3.8) with a diagonal Jacobian, damped least
squares from a Jacobian built from its own SVD (closed form ``V diag(s/(s^2+lam^2)) U' e``),
each guard, the step cap and the bounds. Every case runs through the law Function and
through ``AdaptiveController.observe`` with a stub predictor (the mapping to ``UpdateInfo``)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from slipcas.control.adaptive.controller import AdaptiveController
from slipcas.control.adaptive.update_law import STATUS_TEXT, UpdateStatus, law_function

X = np.array([1.5, 2.0])
U = np.array([-0.06, 0.93, 1.0])
P = np.array([1200.0, 8.0])  # relative scale max(|p|, 1) = P
BOUNDS = np.array([[12.0, 120000.0], [0.0, 800.0]])  # default box of P
X_PRED = np.array([1.5, 2.0])


def _rot(a):
    return np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])


class _Stub:
    backend = "stub"

    def __init__(self, X_pred, J, valid):
        self.out = (np.asarray(X_pred, float), np.asarray(J, float), float(valid))

    def __call__(self, X, u, p):
        return self.out[0].copy(), self.out[1].copy(), self.out[2]


def _run(J, X_next, X_pred=X_PRED, valid=1.0, X_=X, u=U, p=P, bounds=BOUNDS, gain=0.5,
         max_rel_step=0.5, rcond=1e-6, adapt=True):
    """The law Function's outputs (dict) and observe()'s UpdateInfo for one constructed case."""
    res = law_function()(X_, u, X_pred, J, valid, X_next, p, bounds, gain, max_rel_step, rcond,
                         1.0 if adapt else 0.0)
    names = law_function().name_out()
    out = {n: float(v) if v.numel() == 1 else np.asarray(v.full()) for n, v in zip(names, res)}
    ctl = AdaptiveController(_slip(), p, predictor="approx", bounds=bounds, gain=gain,
                             max_rel_step=max_rel_step, rcond=rcond, adapt=adapt, compiled=False)
    ctl._predict = _Stub(X_pred, J, valid)
    return out, ctl.observe(X_, u, X_next)


def _slip():
    import slipcas

    return slipcas.Slip()


def _expect(out, info, status, p_new, limited=False, damping=0.0):
    assert int(out["status"]) == status
    assert info.status == STATUS_TEXT[status]
    for got in (out["p_new"].ravel(), info.p_after):
        np.testing.assert_allclose(got, p_new, rtol=1e-12, atol=0)
    assert bool(out["limited"]) == limited == info.limited
    assert float(out["damping"]) == pytest.approx(damping, rel=1e-12, abs=0) == info.damping


def test_plain_step_diagonal_jacobian():
    J = np.diag([2e-4, -3e-3])  # dz/dk, dydot/dd
    e = np.array([1e-3, 6e-3])
    out, info = _run(J, X_PRED + e)
    # (3.8): p + K_e J^-1 e = [1200 + 0.5 * 5, 8 + 0.5 * (-2)]
    _expect(out, info, UpdateStatus.UPDATED, [1202.5, 7.0])
    np.testing.assert_allclose(info.error, e, rtol=1e-12)
    # relative Jacobian diag(2e-4 * 1200, 3e-3 * 8) = diag(0.24, 0.024): cond 10
    assert float(out["cond"]) == pytest.approx(10.0, rel=1e-12) == info.cond


@pytest.mark.parametrize("s2", [0.0, 1e-9])
def test_damped_least_squares_closed_form(s2):
    """J diag(P) = R(a) diag(s1, s2) R(b)'; s2 / s1 < rcond -> damped step with lam = rcond s1:
    dq = R(b) diag(s / (s^2 + lam^2)) R(a)' e, step = K_e dq P."""
    a, b, s1, rcond = 0.3, -1.1, 0.5, 1e-3
    Ua, Vb = _rot(a), _rot(b)
    Js = Ua @ np.diag([s1, s2]) @ Vb.T
    J = Js / P  # columns divided by the relative scale
    e = np.array([2e-4, -1e-4])
    lam = rcond * s1
    s = np.array([s1, s2])
    dq = Vb @ (s / (s**2 + lam**2) * (Ua.T @ e))
    p_new = P + 0.5 * dq * P
    out, info = _run(J, X_PRED + e, rcond=rcond)
    _expect(out, info, UpdateStatus.DAMPED, p_new, damping=lam)
    cond = math.inf if s2 == 0 else s1 / s2
    assert float(out["cond"]) == pytest.approx(cond, rel=1e-6) == info.cond


def test_step_cap_scales_the_whole_step():
    J = np.diag([1e-6, 1e-6])
    e = np.array([1e-3, -2e-3])
    # raw step 0.5 J^-1 e = [500, -1000]; caps 0.5 |p| = [600, 4]: ratio max(500/600, 1000/4) = 250
    out, info = _run(J, X_PRED + e)
    _expect(out, info, UpdateStatus.UPDATED, P + np.array([500.0, -1000.0]) / 250.0, limited=True)


def test_step_cap_on_small_damping_uses_floor_one():
    p = np.array([1200.0, 0.0])  # d = 0: its cap is max_rel_step * 1 N s/m
    J = np.diag([1e-4, 1e-3])
    e = np.array([0.0, 2e-3])  # raw step [0, 0.5 * 2] = [0, 1]; cap [600, 0.5]: ratio 2
    out, info = _run(J, X_PRED + e, p=p, bounds=np.array([[12.0, 1.2e5], [0.0, 100.0]]))
    _expect(out, info, UpdateStatus.UPDATED, [1200.0, 0.5], limited=True)


def test_bounds_clip_the_estimate():
    J = np.diag([1e-4, 1e-3])
    e = np.array([1e-3, 1e-3])  # step [5, 0.5] -> [1205, 8.5], box k <= 1203, d <= 8.2
    out, info = _run(J, X_PRED + e, bounds=np.array([[1000.0, 1203.0], [5.0, 8.2]]))
    _expect(out, info, UpdateStatus.UPDATED, [1203.0, 8.2], limited=True)


@pytest.mark.parametrize("X_next", [[np.nan, 2.0], [1.5, np.inf], [-np.inf, np.nan]])
def test_measurement_not_finite_is_skipped(X_next):
    out, info = _run(np.eye(2) * 1e-4, np.array(X_next))
    _expect(out, info, UpdateStatus.SKIP_MEASUREMENT, P)
    assert np.all(np.isnan(out["e"])) and np.all(np.isnan(info.error))
    np.testing.assert_array_equal(info.X_pred, X_PRED)  # the prediction is still reported
    assert math.isnan(info.cond) and info.skipped


@pytest.mark.parametrize("case", ["valid0", "pred_nan", "X_nan", "u_inf"])
def test_failed_prediction_is_skipped(case):
    kw = {"valid0": {"valid": 0.0}, "pred_nan": {"X_pred": np.array([np.nan, 2.0])},
          "X_nan": {"X_": np.array([np.nan, 2.0])}, "u_inf": {"u": np.array([0.0, np.inf, 1.0])}}[case]
    out, info = _run(np.eye(2) * 1e-4, X_PRED + 1e-3, **kw)
    _expect(out, info, UpdateStatus.SKIP_PREDICTION, P)
    assert np.all(np.isnan(info.error)) and math.isnan(info.cond)
    if case in ("X_nan", "u_inf"):  # the predictor is not trusted with non-finite inputs
        assert np.all(np.isnan(info.X_pred)) and np.all(np.isnan(info.jacobian))


@pytest.mark.parametrize("J, cond", [(np.full((2, 2), np.nan), math.nan), ([[1e-4, np.inf], [0, 1]], math.nan),
                                     (np.zeros((2, 2)), math.inf)])
def test_jacobian_not_finite_or_zero_is_skipped(J, cond):
    e = np.array([1e-3, 1e-3])
    out, info = _run(np.asarray(J, float), X_PRED + e)
    _expect(out, info, UpdateStatus.SKIP_JACOBIAN, P)
    np.testing.assert_allclose(info.error, e, rtol=1e-12)  # the error is known
    assert (math.isnan(info.cond) and math.isnan(cond)) or info.cond == cond


def test_disabled_predicts_and_reports_only():
    J = np.diag([2e-4, -3e-3])
    out, info = _run(J, X_PRED + np.array([1e-3, 6e-3]), adapt=False)
    _expect(out, info, UpdateStatus.DISABLED, P)
    assert info.cond == pytest.approx(10.0, rel=1e-12)
    np.testing.assert_array_equal(info.step, [0.0, 0.0])

"""The rls / ekf estimators: the CasADi law against the Kalman / RLS algebra written here
in numpy, their guards, and the controller and simulation plumbing."""
from __future__ import annotations

import math

import numpy as np
import pytest

from slipcas.control import AdaptiveController, simulate
from slipcas.control.adaptive.estimators import (
    ESTIMATOR_STATUS_TEXT,
    EstimatorStatus,
    estimator_law_function,
)
from slipcas.control.plants import ApexNoise, RobotPlant

X, U = np.array([0.3, 1.5]), np.array([-0.3, 3.0, 0.09])
X_PRED, X_NEXT = np.array([0.301, 1.49]), np.array([0.3005, 1.492])
J = np.array([[2e-5, -1e-3], [1e-4, -4e-3]])
A = np.array([[0.9, 0.1], [0.05, 1.1]])
R, RX = np.diag([1e-8, 1e-6]), np.diag([2e-8, 3e-6])
P_HAT, P = np.array([4800.0, 8.0]), np.diag([200.0**2, 2.0**2])
BOUNDS = np.array([[48.0, 480000.0], [0.0, 800.0]])
Q = np.diag([4.8**2, 0.01**2])


def call(kind, **kw):
    args = dict(X=X, u=U, pred_X=X_PRED, pred_J=J, pred_A=A, pred_valid=1, X_next=X_NEXT, R=R, R_X=RX,
                p_hat=P_HAT, P=P, bounds=BOUNDS, Q=Q, forgetting=0.95, max_rel_step=0.5, adapt=1)
    args.update(kw)
    out = estimator_law_function(kind)(**args)
    return {k: np.asarray(v.full()) for k, v in out.items()}


def by_hand(P_minus):
    Re = R + A @ RX @ A.T
    e = X_NEXT - X_PRED
    nis = e @ np.linalg.solve(J @ P_minus @ J.T + Re, e)
    P_minus = P_minus * max(1.0, nis / 5.991464547107979)  # the covariance matching
    S = J @ P_minus @ J.T + Re
    K = P_minus @ J.T @ np.linalg.inv(S)
    e = X_NEXT - X_PRED
    IKJ = np.eye(2) - K @ J
    return P_HAT + K @ e, IKJ @ P_minus @ IKJ.T + K @ Re @ K.T, S


@pytest.mark.parametrize("kind", ["ekf", "rls"])
def test_law_is_the_kalman_update(kind):
    out = call(kind)
    P_minus = P + Q if kind == "ekf" else P / 0.95
    p_new, P_new, S = by_hand(P_minus)
    assert int(out["status"].item()) == EstimatorStatus.UPDATED
    assert np.allclose(out["p_new"].ravel(), p_new, rtol=1e-12)
    assert np.allclose(out["P_new"], P_new, rtol=1e-9)
    assert np.allclose(out["S"], S, rtol=1e-12)
    assert np.allclose(out["e"].ravel(), X_NEXT - X_PRED)
    # the covariance shrinks where the data inform, and stays symmetric positive definite
    assert np.all(np.linalg.eigvalsh(out["P_new"]) > 0) and np.allclose(out["P_new"], out["P_new"].T)
    assert np.trace(out["P_new"]) < np.trace(P_minus)


@pytest.mark.parametrize("kw, status", [
    (dict(P=np.array([[1.0, 2.0], [2.0, 1.0]])), "INVALID_COVARIANCE"),   # indefinite
    (dict(P=np.array([[1.0, 0.5], [0.0, 1.0]])), "INVALID_COVARIANCE"),   # not symmetric
    (dict(P=np.full((2, 2), np.nan)), "INVALID_COVARIANCE"),
    (dict(R=-np.eye(2), R_X=np.zeros((2, 2))), "SKIP_INNOVATION"),
    (dict(X_next=[np.nan, 1.5]), "SKIP_MEASUREMENT"),
    (dict(pred_valid=0), "SKIP_PREDICTION"),
    (dict(pred_J=np.full((2, 2), np.inf)), "SKIP_JACOBIAN"),
    (dict(adapt=0), "DISABLED"),
    (dict(bounds=np.array([[10.0, 1.0], [0.0, 1.0]])), "INVALID_BOUNDS"),
    (dict(p_hat=[1e7, 8.0]), "INVALID_ESTIMATE"),
])
def test_guards(kw, status):
    out = call("ekf", **kw)
    assert int(out["status"].item()) == EstimatorStatus[status]
    p_hat = np.asarray(kw.get("p_hat", P_HAT), float)
    assert np.array_equal(out["p_new"].ravel(), p_hat)  # no update
    if status in ("SKIP_MEASUREMENT", "SKIP_PREDICTION", "SKIP_JACOBIAN", "SKIP_INNOVATION"):
        assert np.allclose(out["P_new"], P + Q)  # the error bars grow while nothing is learned
    assert ESTIMATOR_STATUS_TEXT[EstimatorStatus[status]]


def test_rls_forgetting_out_of_range_is_invalid():
    assert int(call("rls", forgetting=1.5)["status"].item()) == EstimatorStatus.INVALID_COVARIANCE


def test_step_is_capped():
    out = call("ekf", X_next=X_PRED + [0.05, -0.5], max_rel_step=0.01)
    assert int(out["limited"].item()) == 1
    assert np.max(np.abs(out["step"].ravel()) / np.maximum(np.abs(P_HAT), [0, 1])) <= 0.01 + 1e-12


def test_bad_kind():
    with pytest.raises(ValueError, match="kind must be 'rls' or 'ekf'"):
        estimator_law_function("newton")


@pytest.mark.parametrize("kw, msg", [
    (dict(estimator="kalman"), "estimator must be 'newton', 'rls' or 'ekf'"),
    (dict(estimator="ekf", estimator_options={"gain": 1}), "unknown estimator option"),
    (dict(estimator="ekf", estimator_options={"P0": [[1.0, 2.0], [2.0, 1.0]]}), "P0'] must be positive definite"),
    (dict(estimator="ekf", estimator_options={"P0": [1.0, 0.0]}), "P0'] must be positive definite"),
    (dict(estimator="ekf", estimator_options={"Q": [[1.0, 0.5], [0.0, 1.0]]}), "Q'] must be symmetric"),
    (dict(estimator="rls", estimator_options={"forgetting": 0.0}), r"forgetting'\] must be in \(0, 1\]"),
    (dict(estimator="rls", estimator_options={"R": np.full((2, 2), np.nan)}), "R'] must be a finite 2 x 2"),
])
def test_bad_controller_options(tdslip, kw, msg):
    with pytest.raises(ValueError, match=msg):
        AdaptiveController(tdslip, [4600.0, 10.0], **kw)


def test_closed_loop_reports_covariance(tdslip):
    p_true = [4800.0, 8.0]
    runs = {}
    for est in ("newton", "ekf", "rls"):
        ctl = AdaptiveController(tdslip, [4500.0, 9.0], predictor="approx", deadbeat="approx", estimator=est)
        plant = RobotPlant(tdslip, p_true, sensor=ApexNoise(1e-4, 1e-3), seed=4, tau_max=math.inf)
        runs[est] = res = simulate(ctl, plant, [0.3, 1.5], goals=[0.3, 1.5], strides=8)
        assert res.status == "ok" and res.p_cov.shape == (9, 2, 2)
    assert np.all(np.isnan(runs["newton"].p_cov))
    for est in ("ekf", "rls"):
        res = runs[est]
        sd = np.sqrt(np.diagonal(res.p_cov, axis1=1, axis2=2))
        assert np.all(np.isfinite(sd)) and sd[-1, 0] < sd[0, 0]  # learned something
        assert set(res.update_status) == {"updated"}

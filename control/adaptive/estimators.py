"""Estimators of ``p = [k, d]`` that stand measurement noise: recursive least squares with
forgetting (``"rls"``) and an extended Kalman filter with a random-walk model (``"ekf"``).

Both use the same predictor map as the thesis' law (3.8) (``estimator="newton"``,
:mod:`slipcas.control.adaptive.update_law`) and its AD Jacobians, here both ``J = dg/dp``
and ``A = dg/dX`` (:func:`estimator_predictor_function`), and they carry a covariance
``P`` of the estimate (online error bars on ``k``, ``d``). One stride, with the measured
next apex ``X_next`` of covariance ``R`` and the measured start apex ``X`` of covariance
``R_X``:

- innovation ``e = X_next - g(X, u, p_hat)``, its covariance
  ``S = J P- J' + R + A R_X A'`` (the start apex is measured too);
- ``"ekf"``: ``P- = P + Q`` (random walk ``p_{n+1} = p_n + w``, ``w ~ N(0, Q)``);
  ``"rls"``: ``P- = P / lambda`` (forgetting factor ``lambda`` in (0, 1]);
- covariance matching: when the normalised innovation ``e' S^-1 e`` exceeds the 95 % point
  of chi^2(2) (5.99), ``P-`` is scaled up by their ratio before the gain (a large error, at
  the start or after a breakage, is not locked in by a covariance that shrank too early);
- gain ``K = P- J' S^-1``, ``p_new = p_hat + K e`` (capped to ``max_rel_step`` and clipped
  to the bounds as (3.8) is), ``P_new = (I - K J) P- (I - K J)' + K R_e K'`` (Joseph form,
  ``R_e = R + A R_X A'``), symmetrised.

The guards are those of (3.8) (:data:`~slipcas.control.adaptive.update_law.UpdateStatus`),
first failing wins, plus two of the covariance: ``P`` not finite, not symmetric or not
positive definite -> ``INVALID_COVARIANCE`` (nothing changes); ``S`` not positive
definite (or not finite) -> ``SKIP_INNOVATION``. Every skip leaves ``p_hat`` as it is and
(except ``INVALID_COVARIANCE``) still applies the time update ``P-``, so the error bars
grow while nothing is learned.

:func:`estimator_law_function` is one ``casadi.Function`` per kind (closed-form 2 x 2
algebra, no solver), so it exports to C like the law (3.8).
"""
from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from slipcas.backends.evaluation import evaluator
from slipcas.backends.inline import inline_call
from slipcas.control.adaptive.update_law import (
    DISABLED,
    SKIP_JACOBIAN,
    SKIP_MEASUREMENT,
    SKIP_PREDICTION,
    UPDATE_STATUS_MEANING,
    UPDATED,
    UpdateStatus,
    check_predictor,
    limit_step,
)
from slipcas.errors import ArgumentError, StatusCode, describe
from slipcas.maps.hybrid import finite_all
from slipcas.models.base import options_key

__all__ = ["ESTIMATORS", "EstimatorStatus", "ESTIMATOR_STATUS_TEXT", "ESTIMATOR_INPUTS", "ESTIMATOR_OUTPUTS",
           "estimator_law_function", "estimator_predictor_function", "default_covariance",
           "default_process_noise", "DEFAULT_MEASUREMENT_COV", "DEFAULT_FORGETTING", "DEFAULT_PROCESS_REL"]

#: the estimators :class:`~slipcas.control.AdaptiveController` knows: the thesis' (3.8) and these two
ESTIMATORS = ("newton", "rls", "ekf")
#: forgetting factor of ``"rls"`` (per stride)
DEFAULT_FORGETTING = 0.98
#: standard deviation of the ``"ekf"`` random walk per stride, relative to ``[k0, max(d0, 1)]``
DEFAULT_PROCESS_REL = 1e-4
#: 95 % point of chi^2 with 2 degrees of freedom: the innovation gate of the covariance matching
CHI2_95 = 5.991464547107979
#: measurement covariance used when neither the controller nor the plant gives one
#: (0.1 mm, 1 mm/s standard deviations; m^2, m^2/s^2)
DEFAULT_MEASUREMENT_COV = np.diag([1e-4**2, 1e-3**2])


class EstimatorStatus(StatusCode):
    """``status`` output of the ``rls`` / ``ekf`` estimator Functions: the codes of
    :class:`~slipcas.control.adaptive.update_law.UpdateStatus` (``DAMPED`` is not used) and
    two of the covariance."""

    UPDATED = int(UpdateStatus.UPDATED)
    DISABLED = int(UpdateStatus.DISABLED)
    SKIP_MEASUREMENT = int(UpdateStatus.SKIP_MEASUREMENT)
    SKIP_PREDICTION = int(UpdateStatus.SKIP_PREDICTION)
    SKIP_JACOBIAN = int(UpdateStatus.SKIP_JACOBIAN)
    INVALID_BOUNDS = int(UpdateStatus.INVALID_BOUNDS)
    INVALID_ESTIMATE = int(UpdateStatus.INVALID_ESTIMATE)
    INVALID_COVARIANCE = 8
    SKIP_INNOVATION = 9


#: what each :class:`EstimatorStatus` means
ESTIMATOR_STATUS_MEANING = {
    **UPDATE_STATUS_MEANING,
    "UPDATED": "Kalman / RLS update applied",
    "INVALID_COVARIANCE": "P (or Q, or the forgetting factor) not finite / not symmetric positive "
                          "definite: estimate and covariance unchanged",
    "SKIP_INNOVATION": "innovation covariance S not positive definite: estimate unchanged, P "
                       "grows by the time update",
}
describe(EstimatorStatus, ESTIMATOR_STATUS_MEANING)


#: ``UpdateInfo.status`` text of each :class:`EstimatorStatus`
ESTIMATOR_STATUS_TEXT: dict[int, str] = {
    EstimatorStatus.UPDATED: UPDATED,
    EstimatorStatus.DISABLED: DISABLED,
    EstimatorStatus.SKIP_MEASUREMENT: SKIP_MEASUREMENT,
    EstimatorStatus.SKIP_PREDICTION: SKIP_PREDICTION,
    EstimatorStatus.SKIP_JACOBIAN: SKIP_JACOBIAN,
    EstimatorStatus.INVALID_BOUNDS: "invalid_bounds",
    EstimatorStatus.INVALID_ESTIMATE: "invalid_estimate",
    EstimatorStatus.INVALID_COVARIANCE: "invalid_covariance",
    EstimatorStatus.SKIP_INNOVATION: "skipped: innovation covariance not positive definite",
}

#: inputs and outputs of :func:`estimator_law_function`
ESTIMATOR_INPUTS = ["X", "u", "pred_X", "pred_J", "pred_A", "pred_valid", "X_next", "R", "R_X", "p_hat", "P",
                    "bounds", "Q", "forgetting", "max_rel_step", "adapt"]
ESTIMATOR_OUTPUTS = ["p_new", "P_new", "e", "J", "status", "X_pred", "S", "step", "limited"]


def default_covariance(p0) -> np.ndarray:
    """Initial covariance of the estimate: standard deviations 20 % of ``k0`` and 50 % of
    ``max(d0, 1)`` ((N/m)^2, (N s/m)^2)."""
    p0 = np.asarray(p0, float)
    return np.diag([(0.2 * p0[0]) ** 2, (0.5 * max(p0[1], 1.0)) ** 2])


def default_process_noise(p0, rel: float = DEFAULT_PROCESS_REL) -> np.ndarray:
    """Random-walk covariance per stride of the ``"ekf"``: standard deviations ``rel`` times
    ``[k0, max(d0, 1)]``."""
    p0 = np.asarray(p0, float)
    return np.diag([(rel * p0[0]) ** 2, (rel * max(p0[1], 1.0)) ** 2])


def estimator_predictor_function(model, kind: str, **map_options: Any) -> ca.Function:
    """``(X, u, p) -> (X_pred, J, A, valid)``: the predictor map with ``J = dg/dp`` and
    ``A = dg/dX`` by AD, cached on ``model``."""
    check_predictor(kind)

    def build() -> ca.Function:
        jac = model.map(kind, **map_options).jacobian(("X", "p"))
        X, u, p = ca.MX.sym("X", 2), ca.MX.sym("u", 3), ca.MX.sym("p", 2)
        Xn, A, J, valid, _ = inline_call(jac, [X, u, p])
        return ca.Function(f"{model.name}_{kind}_estimator_predictor", [X, u, p], [Xn, J, A, valid],
                           ["X", "u", "p"], ["X_pred", "J", "A", "valid"])

    return model.cached_function(("estimator_predictor", kind, options_key(model, kind, map_options)), build)


def _spd(M) -> Any:
    """1 when the 2 x 2 ``M`` is finite, symmetric (to 1e-9 relative) and positive definite."""
    sym = ca.fabs(M[0, 1] - M[1, 0]) <= 1e-9 * ca.fmax(ca.fabs(M[0, 0]) + ca.fabs(M[1, 1]), 1e-300)
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    return ca.logic_and(ca.logic_and(finite_all(ca.vec(M)), sym), ca.logic_and(M[0, 0] > 0, det > 0))


def _inv2(M):
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    return ca.vertcat(ca.horzcat(M[1, 1], -M[0, 1]), ca.horzcat(-M[1, 0], M[0, 0])) / det


_LAWS: dict[str, ca.Function] = {}


def estimator_law_function(kind: str) -> ca.Function:
    """The ``"rls"`` or ``"ekf"`` update given the predictor's outputs (see the module
    docstring), a ``casadi.Function`` ``<kind>_estimator`` with inputs
    :data:`ESTIMATOR_INPUTS` and outputs :data:`ESTIMATOR_OUTPUTS`. ``Q`` is used by the
    EKF only, ``forgetting`` by the RLS only. Built once per process.

    Raises
    ------
    ArgumentError
        ``kind`` is not ``"rls"`` or ``"ekf"``.
    """
    if kind not in ("rls", "ekf"):
        raise ArgumentError(f"kind must be 'rls' or 'ekf', got {kind!r}")
    if kind not in _LAWS:
        _LAWS[kind] = _build(kind)
    return _LAWS[kind]


def _build(kind: str) -> ca.Function:
    X, u, X_pred, J, A = (ca.MX.sym("X", 2), ca.MX.sym("u", 3), ca.MX.sym("X_pred", 2), ca.MX.sym("J", 2, 2),
                          ca.MX.sym("A", 2, 2))
    valid, Xn, R, RX = ca.MX.sym("valid"), ca.MX.sym("X_next", 2), ca.MX.sym("R", 2, 2), ca.MX.sym("R_X", 2, 2)
    p, P, B, Q = ca.MX.sym("p_hat", 2), ca.MX.sym("P", 2, 2), ca.MX.sym("bounds", 2, 2), ca.MX.sym("Q", 2, 2)
    lam, max_rel_step, adapt = ca.MX.sym("forgetting"), ca.MX.sym("max_rel_step"), ca.MX.sym("adapt")
    lo, hi = B[:, 0], B[:, 1]
    bounds_ok = ca.logic_and(
        finite_all(ca.vec(B)),
        ca.logic_and(ca.logic_and(0 < B[0, 0], B[0, 0] < B[0, 1]), ca.logic_and(0 <= B[1, 0], B[1, 0] < B[1, 1])))
    estimate_ok = ca.logic_and(
        finite_all(p),
        ca.logic_and(ca.logic_and(lo[0] <= p[0], p[0] <= hi[0]), ca.logic_and(lo[1] <= p[1], p[1] <= hi[1])))
    cov_ok = _spd(P)
    if kind == "ekf":
        P_minus = P + Q
        cov_ok = ca.logic_and(cov_ok, ca.logic_and(finite_all(ca.vec(Q)), ca.logic_and(Q[0, 0] >= 0, Q[1, 1] >= 0)))
    else:
        P_minus = P / lam
        cov_ok = ca.logic_and(cov_ok, ca.logic_and(lam > 0, lam <= 1))
    P_minus = (P_minus + P_minus.T) / 2
    in_ok = finite_all(ca.vertcat(X, u))
    nan2 = ca.DM([math.nan, math.nan])
    pred_ok = ca.logic_and(in_ok, ca.logic_and(valid == 1, finite_all(X_pred)))
    meas_ok = finite_all(Xn)
    jac_ok = ca.logic_and(finite_all(ca.vec(J)), finite_all(ca.vec(A)))
    e = Xn - X_pred
    A0 = ca.if_else(finite_all(ca.vec(A)), A, ca.DM.zeros(2, 2))
    Re = R + ca.mtimes([A0, RX, A0.T])
    Re = (Re + Re.T) / 2
    # covariance matching: an innovation far outside its covariance (normalised innovation
    # squared above the 95 % point of chi^2(2)) inflates P- by the excess, so that a large
    # error (the start, a breakage) is not locked in by a covariance that shrank too early
    S0 = ca.mtimes([J, P_minus, J.T]) + Re
    S0 = (S0 + S0.T) / 2
    nis = ca.mtimes([e.T, _inv2(S0), e])
    infl = ca.if_else(ca.logic_and(_spd(S0), nis == nis), ca.fmax(1, nis / CHI2_95), 1)
    P_minus = infl * P_minus
    S = ca.mtimes([J, P_minus, J.T]) + Re
    S = (S + S.T) / 2
    s_ok = _spd(S)
    K = ca.mtimes([P_minus, J.T, _inv2(S)])
    step = ca.mtimes(K, e)
    step, clipped, limited = limit_step(p, step, max_rel_step, lo, hi)
    IKJ = ca.DM.eye(2) - ca.mtimes(K, J)
    P_new = ca.mtimes([IKJ, P_minus, IKJ.T]) + ca.mtimes([K, Re, K.T])
    P_new = (P_new + P_new.T) / 2
    new_ok = ca.logic_and(finite_all(clipped), _spd(P_new))

    S_ = EstimatorStatus
    status = ca.MX(int(S_.UPDATED))
    status = ca.if_else(new_ok, status, int(S_.SKIP_INNOVATION))
    status = ca.if_else(s_ok, status, int(S_.SKIP_INNOVATION))
    status = ca.if_else(adapt == 1, status, int(S_.DISABLED))
    status = ca.if_else(jac_ok, status, int(S_.SKIP_JACOBIAN))
    status = ca.if_else(meas_ok, status, int(S_.SKIP_MEASUREMENT))
    status = ca.if_else(pred_ok, status, int(S_.SKIP_PREDICTION))
    status = ca.if_else(cov_ok, status, int(S_.INVALID_COVARIANCE))
    status = ca.if_else(estimate_ok, status, int(S_.INVALID_ESTIMATE))
    status = ca.if_else(bounds_ok, status, int(S_.INVALID_BOUNDS))
    applied = status == int(S_.UPDATED)
    # no update: the time update alone (error bars grow), unless the inputs are unusable
    keep_P = ca.logic_or(ca.logic_not(cov_ok), ca.logic_or(ca.logic_not(bounds_ok), ca.logic_not(estimate_ok)))
    P_out = ca.if_else(applied, P_new, ca.if_else(keep_P, P, ca.if_else(adapt == 1, P_minus, P)))
    p_new = ca.if_else(applied, clipped, p)
    has_e = ca.logic_and(pred_ok, meas_ok)
    out = [p_new, P_out, ca.if_else(has_e, e, nan2), ca.if_else(in_ok, J, ca.DM.nan(2, 2)), status,
           ca.if_else(in_ok, X_pred, nan2), ca.if_else(has_e, S, ca.DM.nan(2, 2)), p_new - p,
           ca.if_else(applied, limited, 0)]
    inputs = [X, u, X_pred, J, A, valid, Xn, R, RX, p, P, B, Q, lam, max_rel_step, adapt]
    return ca.Function(f"{kind}_estimator", inputs, out, ESTIMATOR_INPUTS, ESTIMATOR_OUTPUTS)


def check_estimator(estimator: str) -> str:
    """``estimator`` if it is one of :data:`ESTIMATORS`, else :class:`~slipcas.ArgumentError`."""
    if estimator not in ESTIMATORS:
        raise ArgumentError(f"estimator must be 'newton', 'rls' or 'ekf', got {estimator!r}")
    return estimator


def _cov2(name: str, v, unit: str, psd: bool = True) -> np.ndarray:
    try:
        M = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(f"{name} must be a 2 x 2 covariance ({unit}), got {v!r}") from None
    if M.shape == (2,):
        M = np.diag(M)
    if M.shape != (2, 2) or not np.all(np.isfinite(M)):
        raise ArgumentError(f"{name} must be a finite 2 x 2 covariance ({unit}), got {v!r}")
    if not np.allclose(M, M.T, rtol=1e-9, atol=0):
        raise ArgumentError(f"{name} must be symmetric, got {M.tolist()}")
    ev = np.linalg.eigvalsh(M)
    if (psd and ev[0] < 0) or (not psd and ev[0] <= 0):
        raise ArgumentError(f"{name} must be positive {'semi-' if psd else ''}definite ({unit}), "
                            f"got eigenvalues {ev.tolist()}")
    return M


class CovarianceEstimator:
    """The numeric ``"rls"`` / ``"ekf"`` of :class:`~slipcas.control.AdaptiveController`:
    its predictor (with ``dg/dX``) and :func:`estimator_law_function`, the covariance ``P``
    and the covariance of the latest measured apex (the next stride's start).

    Options (``estimator_options`` of the controller): ``P0`` (2 x 2 or the 2 variances,
    (N/m)^2, (N s/m)^2; default :func:`default_covariance`), ``Q`` (EKF random walk per
    stride, default :func:`default_process_noise`), ``forgetting`` (RLS, default
    :data:`DEFAULT_FORGETTING`), ``R`` (measurement covariance of the apex, m^2, m^2/s^2,
    used when ``observe`` gets none or one that is not positive definite, e.g. a perfect
    sensor's zero; default :data:`DEFAULT_MEASUREMENT_COV`).
    """

    OPTIONS = ("P0", "Q", "forgetting", "R")

    def __init__(self, model, kind: str, predictor: str, pred_opts: dict, p0, options: dict | None = None):
        options = dict(options or {})
        unknown = sorted(set(options) - set(self.OPTIONS))
        if unknown:
            raise ArgumentError(f"unknown estimator option(s) {unknown} (known: {list(self.OPTIONS)})")
        self.kind = kind
        self.P0 = _cov2("estimator_options['P0']", options.get("P0", default_covariance(p0)),
                        "(N/m)^2, (N s/m)^2", psd=False)
        self.Q = _cov2("estimator_options['Q']", options.get("Q", default_process_noise(p0)), "(N/m)^2, (N s/m)^2")
        lam = options.get("forgetting", DEFAULT_FORGETTING)
        if isinstance(lam, bool) or not isinstance(lam, (int, float)) or not 0 < lam <= 1:
            raise ArgumentError(f"estimator_options['forgetting'] must be in (0, 1], got {lam!r}")
        self.forgetting = float(lam)
        self.R = _cov2("estimator_options['R']", options.get("R", DEFAULT_MEASUREMENT_COV), "m^2, m^2/s^2")
        self.f_pred = estimator_predictor_function(model, predictor, **pred_opts)
        self.f_law = estimator_law_function(kind)
        self._predictor = evaluator(self.f_pred, False)
        self._law = evaluator(self.f_law, False)
        self.reset()

    def reset(self) -> None:
        self.P = self.P0.copy()
        self.R_X = np.zeros((2, 2))

    def predict(self, X, u, p):
        """``(X_pred (2,), J (2, 2), A (2, 2), valid)`` of the predictor (CasADi VM)."""
        X_pred, J, A, valid = self._predictor(X, u, p)
        return X_pred, J, A, float(valid)

    def update(self, X, u, X_next, p, bounds, max_rel_step: float, adapt: bool, X_cov=None):
        """One stride: ``(p_new, status code, outputs dict)``; ``P`` and the start-apex
        covariance are kept for the next stride."""
        R = self.R
        if X_cov is not None:  # the sensor's covariance, when it is one (a perfect sensor's 0 is not)
            C = np.asarray(X_cov, dtype=float).reshape(2, 2)
            if np.all(np.isfinite(C)) and np.linalg.eigvalsh((C + C.T) / 2)[0] > 0:
                R = C
        X_pred, J, A, valid = np.full(2, np.nan), np.full((2, 2), np.nan), np.full((2, 2), np.nan), 0.0
        if np.all(np.isfinite(X)) and np.all(np.isfinite(u)):
            try:
                X_pred, J, A, valid = self.predict(X, u, p)
            except RuntimeError:
                pass
        out = self._law(X, u, X_pred, J, A, valid, X_next, R, self.R_X, p, self.P, bounds, self.Q,
                         self.forgetting, max_rel_step, 1.0 if adapt else 0.0)
        vals = dict(zip(ESTIMATOR_OUTPUTS, out))
        self.P = vals["P_new"]
        self.R_X = R if np.all(np.isfinite(R)) else np.zeros((2, 2))
        return vals["p_new"].ravel(), int(vals["status"].item()), vals

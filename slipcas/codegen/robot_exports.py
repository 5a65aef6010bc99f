"""Exports of the robot loop (issue 15): the apex estimate from a fixed window of flight
samples, the deadbeat on the exact map, the exact-map update (3.8), the whole 'exact'
controller step, and the ``rls`` / ``ekf`` estimators.

:func:`robot_export` builds one :class:`~slipcas.codegen.spec.Export` by key; the keys are
listed in :data:`ROBOT_FUNCTIONS` (also in :data:`slipcas.codegen.spec.FUNCTIONS`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from slipcas.codegen.defaults import check_fallback_control
from slipcas.codegen.spec import Export, Port
from slipcas.control.adaptive.estimators import (
    DEFAULT_FORGETTING,
    ESTIMATOR_OUTPUTS,
    default_covariance,
    default_process_noise,
    estimator_law_function,
    estimator_predictor_function,
)
from slipcas.control.adaptive.update_law import update_function
from slipcas.control.deadbeat.solver import Deadbeat
from slipcas.errors import StatusCode, describe
from slipcas.maps.hybrid import finite_all

__all__ = ["ROBOT_FUNCTIONS", "APEX_WINDOW", "ApexStatus", "apex_estimate_function", "robot_export"]

#: the robot-loop export keys
ROBOT_FUNCTIONS = ("apex_estimate", "exact_deadbeat", "exact_update", "exact_step", "rls_update", "ekf_update")
#: samples of the ``apex_estimate`` window (0.128 s at 1 kHz: an ascent of the thesis robot)
APEX_WINDOW = 128
#: fewest samples ``apex_estimate`` accepts (as :data:`slipcas.estimation.apex.MIN_FLIGHT_SAMPLES`)
APEX_MIN_SAMPLES = 6


class ApexStatus(StatusCode):
    """``status`` of ``apex_estimate``."""

    OK = 0
    TOO_FEW = 1
    NOT_FINITE = 2
    BAD_TIMES = 3




APEX_STATUS_DOC = {
    "OK": "apex estimated from the first n samples",
    "TOO_FEW": f"n < {APEX_MIN_SAMPLES} or n > the window size: nothing estimated (outputs 0)",
    "NOT_FINITE": "a sample among the first n is NaN/Inf (drop it before the call): nothing estimated",
    "BAD_TIMES": "the first n sample times are not strictly increasing: nothing estimated",
}
describe(ApexStatus, APEX_STATUS_DOC)


def apex_estimate_function(g: float, window: int = APEX_WINDOW, name: str = "apex_estimate") -> ca.Function:
    """``(t, y, z, n) -> (X, cov, t_apex, status)``: the ballistic least-squares fit of
    :func:`slipcas.estimation.apex_from_flight` (noise estimated from the residuals) on the
    first ``n`` of ``window`` samples, without its outlier rejection and ballistic check."""
    t, y, z, n = ca.SX.sym("t", window), ca.SX.sym("y", window), ca.SX.sym("z", window), ca.SX.sym("n")
    idx = ca.DM(np.arange(window, dtype=float))
    w = idx < n
    fin = ca.SX(1)
    for i in range(window):
        ok_i = ca.logic_and(ca.logic_and(t[i] == t[i], ca.fabs(t[i]) < math.inf),
                            ca.logic_and(ca.logic_and(y[i] == y[i], ca.fabs(y[i]) < math.inf),
                                         ca.logic_and(z[i] == z[i], ca.fabs(z[i]) < math.inf)))
        fin = ca.logic_and(fin, ca.logic_or(ca.logic_not(w[i]), ok_i))
    inc = ca.SX(1)
    for i in range(1, window):
        inc = ca.logic_and(inc, ca.logic_or(ca.logic_not(w[i]), t[i] > t[i - 1]))
    count_ok = ca.logic_and(n >= APEX_MIN_SAMPLES, n <= window)
    nn = ca.fmax(n, 3)
    ws = ca.if_else(w, 1, 0)
    ts, ys, zs = (ca.if_else(w, v, 0) for v in (t, y, z))
    tc = ca.sum1(ws * ts) / nn
    s = ws * (ts - tc)
    Sss = ca.sum1(s * s)
    bz = ws * (zs + 0.5 * g * s * s)
    a = ca.sum1(bz) / nn
    b = ca.sum1(s * bz) / Sss
    yc = ca.sum1(ws * ys) / nn
    v = ca.sum1(s * ys) / Sss
    rz = ws * (bz - a - b * s)
    ry = ws * (ys - yc - v * s)
    var_z = ca.sum1(rz * rz) / ca.fmax(nn - 2, 1)
    var_y = ca.sum1(ry * ry) / ca.fmax(nn - 2, 1)
    h = a + b * b / (2 * g)
    t_apex = tc + b / g
    var_h = var_z * (1 / nn + (b / g) ** 2 / Sss)
    var_v = var_y / Sss
    status = ca.if_else(count_ok, ca.if_else(fin, ca.if_else(inc, int(ApexStatus.OK), int(ApexStatus.BAD_TIMES)),
                                             int(ApexStatus.NOT_FINITE)), int(ApexStatus.TOO_FEW))
    ok = status == 0
    X = ca.if_else(ok, ca.vertcat(h, v), ca.DM.zeros(2))
    cov = ca.if_else(ok, ca.vertcat(ca.horzcat(var_h, 0), ca.horzcat(0, var_v)), ca.DM.zeros(2, 2))
    return ca.Function(name, [t, y, z, n], [X, cov, ca.if_else(ok, t_apex, 0), status],
                       ["t", "y", "z", "n"], ["X", "cov", "t_apex", "status"])


def _status_last(name: str, f: ca.Function, order: list[str]) -> ca.Function:
    ins = [ca.MX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    outs = dict(zip(f.name_out(), [ca.densify(o) for o in f.call(ins)]))
    return ca.Function(name, ins, [outs[n] for n in order], list(f.name_in()), order)


def _exact_deadbeat(model, exact_options, limits, fallback):
    """The exact deadbeat as a Function ``(X, X_goal, p, v_prev) -> (u, v, status)``:
    :meth:`Deadbeat.warm_function` (the solve from ``v_prev``, the unknowns of the last
    stride, ``v`` of the last call; Broyden steps from the AAS Jacobian, Newton when they do
    not converge; when ``v_prev`` has a non-finite entry (the first stride) or that solve
    fails a check, the same steps from the AAS deadbeat's solution, then Newton from the
    energy seed). ``u`` is the fallback control and ``v`` NaN whenever ``status`` is not 0."""
    db = Deadbeat(model, map="exact", limits=limits, map_options=exact_options)
    X, Xg, p = ca.MX.sym("X", 2), ca.MX.sym("X_goal", 2), ca.MX.sym("p", 2)
    name = f"slipcas_{model.name}_exact_deadbeat"
    warm = db.graph.warm
    vp = ca.MX.sym("v_prev", db.n)
    out = dict(zip(warm.name_out(), warm(X, Xg, p, vp)))
    u, status = out["u"], out["status"]
    ok = ca.logic_and(status == 0, finite_all(u))
    u_safe = ca.if_else(ok, u, ca.DM(fallback))
    v_out = ca.if_else(ok, out["v"], ca.DM.nan(db.n, 1))
    return db, ca.Function(name, [X, Xg, p, vp], [u_safe, v_out, status],
                           ["X", "X_goal", "p", "v_prev"], ["u", "v", "status"])


def _update(model, exact_options, gain, max_rel_step, rcond):
    # J_p through the tangent of the exact deadbeat's directions: one copy of its code in an
    # export that holds both (TD-SLIP: 3 directions instead of a second, 2-direction tangent)
    return update_function(model, predictor="exact", gain=gain, bounds=None, max_rel_step=max_rel_step,
                           rcond=rcond, exact_options=exact_options,
                           tangent_directions=len(model.deadbeat_unknowns))


@dataclass(frozen=True)
class _Context:
    """What every robot export is built from, and the ports several of them share."""

    key: str
    model: Any
    exact_options: dict
    limits: Any
    fb: Any  # the checked fallback control
    gain: float
    max_rel_step: float
    rcond: float

    @property
    def prefix(self) -> str:
        return f"slipcas_{self.model.name}"

    @property
    def udoc(self) -> str:
        return ", ".join(f"{n} [{u}]" for n, u in zip(self.model.control_names, self.model.control_units))

    @property
    def fbs(self) -> str:
        return ", ".join(f"{v:.6g}" for v in self.fb)

    def X_in(self) -> Port:
        return Port("X", (2, 1), "apex before the stride [z (m), ydot (m/s)]")

    def vprev_in(self) -> Port:
        vdoc = ", ".join(self.model.deadbeat_unknowns)
        return Port("v_prev", (len(self.model.deadbeat_unknowns), 1),
                    f"the last call's output v [{vdoc}]; NaN on the first stride")

    def v_out(self) -> Port:
        vdoc = ", ".join(self.model.deadbeat_unknowns)
        return Port("v", (len(self.model.deadbeat_unknowns), 1),
                    f"the unknowns solved for [{vdoc}]: pass as the next call's v_prev (NaN with a non-zero status, "
                    "so the next call starts from the AAS solution)")

    def bounds_in(self) -> Port:
        return Port("bounds", (2, 2), "box of the estimate, column-major [k_min, d_min, k_max, d_max] "
                                      "(N/m, N s/m)")


def robot_export(key: str, model, exact_options: dict, limits, fallback_control, gain: float,
                 max_rel_step: float, rcond: float):
    """The :class:`~slipcas.codegen.spec.Export` of one of :data:`ROBOT_FUNCTIONS`."""
    builders = {"apex_estimate": _apex_export, "exact_deadbeat": _exact_deadbeat_export,
                "exact_update": _exact_update_export, "exact_step": _exact_step_export,
                "rls_update": _estimator_export, "ekf_update": _estimator_export}
    fb = check_fallback_control(model, fallback_control)
    if key not in builders:
        raise ValueError(f"unknown robot export {key!r}")
    return builders[key](_Context(key, model, exact_options, limits, fb, gain, max_rel_step, rcond))


def _apex_export(c: _Context):
    W = APEX_WINDOW
    f = apex_estimate_function(c.model.g, W, f"{c.prefix}_apex_estimate")
    return Export(
        c.key, f,
        f"Apex state [z, ydot] of one flight from the first n of {W} sampled hip positions: the "
        f"least-squares fit of y linear and z a parabola of curvature g = {c.model.g:g} m/s^2 "
        "(slipcas.estimation.apex_from_flight without its outlier rejection and ballistic check), "
        "noise estimated from the residuals.",
        [Port("t", (W, 1), "sample times (s), strictly increasing over the first n"),
         Port("y", (W, 1), "horizontal hip positions (m)"),
         Port("z", (W, 1), "hip heights (m)"),
         Port("n", (1, 1), f"number of samples used (the first n; {APEX_MIN_SAMPLES} <= n <= {W})")],
        [Port("X", (2, 1), "apex [z (m), ydot (m/s)]"),
         Port("cov", (2, 2), "covariance of X (m^2, m^2/s^2), column-major, diagonal"),
         Port("t_apex", (1, 1), "apex time (s, the clock of t)")],
        "APEX")


def _exact_deadbeat_export(c: _Context):
    db, f = _exact_deadbeat(c.model, c.exact_options, c.limits, c.fb)
    return Export(
        c.key, f,
        f"Deadbeat control (3.1) of the {c.model.name} model by inverting the exact map "
        "(as slipcas.control.Deadbeat(map='exact').warm_function): Broyden steps from the last stride's "
        "unknowns v_prev (fast_newton when they do not converge); fast_newton from the AAS deadbeat's "
        "solution (the energy-balance seed when that fails) on the first stride (v_prev NaN) or when the "
        "warm-started solve fails.",
        [Port("X", (2, 1), "current apex [z (m), ydot (m/s)]"),
         Port("X_goal", (2, 1), "goal apex [z* (m), ydot* (m/s)]"),
         Port("p", (2, 1), "parameter estimate [k (N/m), d (N s/m)]"), c.vprev_in()],
        [Port("u", (3, 1), f"control [{c.udoc}]; with a non-zero status the fallback [{c.fbs}] (never NaN)"),
         c.v_out()],
        "DEADBEAT",
        notes=[f"Limits: {c.model.deadbeat_limits_text(db.limits)}.", "No Ipopt fallback: act on the status."])


def _exact_update_export(c: _Context):
    f = _update(c.model, c.exact_options, c.gain, c.max_rel_step, c.rcond)
    order = [n for n in f.name_out() if n != "status"] + ["status"]
    fun = _status_last(f"{c.prefix}_exact_update", f, order)
    return Export(
        c.key, fun,
        f"One update (3.4)-(3.8) with the exact-map predictor (ESM), gain K_e = {c.gain:g}, step cap "
        f"{c.max_rel_step:g}, rcond {c.rcond:g}: slipcas.control.AdaptiveController(predictor='exact').observe.",
        [c.X_in(), Port("u", (3, 1), "control applied"),
         Port("X_next", (2, 1), "measured apex after the stride [z (m), ydot (m/s)]"),
         Port("p_hat", (2, 1), "current estimate [k (N/m), d (N s/m)]"), c.bounds_in()],
        [Port(n, tuple(fun.sparsity_out(i).shape), _UPDATE_DOC[n]) for i, n in enumerate(order) if n != "status"],
        "UPDATE")


def _exact_step_export(c: _Context):
    db, fdb = _exact_deadbeat(c.model, c.exact_options, c.limits, c.fb)
    upd = _update(c.model, c.exact_options, c.gain, c.max_rel_step, c.rcond)
    X, Xg, Xl, ul = ca.MX.sym("X", 2), ca.MX.sym("X_goal", 2), ca.MX.sym("X_last", 2), ca.MX.sym("u_last", 3)
    p, B = ca.MX.sym("p_hat", 2), ca.MX.sym("bounds", 2, 2)
    out = dict(zip(upd.name_out(), upd.call([Xl, ul, X, p, B])))
    p_new = out["p_new"]
    vp = ca.MX.sym("v_prev", db.n)
    u, v, st = fdb(X, Xg, p_new, vp)
    fun = ca.Function(f"{c.prefix}_exact_step", [X, Xg, Xl, ul, p, B, vp],
                      [u, p_new, ca.densify(out["status"]), v, st],
                      ["X", "X_goal", "X_last", "u_last", "p_hat", "bounds", "v_prev"],
                      ["u", "p_new", "update_status", "v", "status"])
    return Export(
        c.key, fun,
        "The whole 'exact' controller step at an apex: update the estimate from the last stride with "
        "the exact-map predictor (exact_update), then the exact deadbeat (exact_deadbeat) for the goal "
        "on the new estimate, warm-started from the last stride's unknowns v_prev.",
        [Port("X", (2, 1), "measured apex now [z (m), ydot (m/s)]"),
         Port("X_goal", (2, 1), "goal of the next apex [z* (m), ydot* (m/s)]"),
         Port("X_last", (2, 1), "measured apex before the last stride [z (m), ydot (m/s)]"),
         Port("u_last", (3, 1), "control applied in the last stride"),
         Port("p_hat", (2, 1), "estimate before the update [k (N/m), d (N s/m)]"), c.bounds_in(), c.vprev_in()],
        [Port("u", (3, 1), f"next control [{c.udoc}]; the fallback [{c.fbs}] with a non-zero status"),
         Port("p_new", (2, 1), "updated estimate [k (N/m), d (N s/m)]"),
         Port("update_status", (1, 1), "the update's status (SLIPCAS_UPDATE_* codes)"), c.v_out()],
        "DEADBEAT",
        notes=[f"Limits: {c.model.deadbeat_limits_text(db.limits)}."])


def _estimator_function(c: _Context, kind: str) -> ca.Function:
    """``(X, u, X_next, R, R_X, p_hat, P, bounds, Q) -> (p_new, P_new, e, X_pred, S, step,
    limited, status)``: one stride of the ``kind`` (rls, ekf) estimator on the exact map."""
    pred = estimator_predictor_function(c.model, "exact", **c.exact_options)
    law = estimator_law_function(kind)
    X, u, Xn = ca.MX.sym("X", 2), ca.MX.sym("u", 3), ca.MX.sym("X_next", 2)
    R, RX, p, P = ca.MX.sym("R", 2, 2), ca.MX.sym("R_X", 2, 2), ca.MX.sym("p_hat", 2), ca.MX.sym("P", 2, 2)
    B, Q = ca.MX.sym("bounds", 2, 2), ca.MX.sym("Q", 2, 2)
    in_ok = ca.logic_and(finite_all(X), finite_all(u))
    Xs = ca.if_else(in_ok, X, ca.DM([1.0, 1.0]))
    us = ca.if_else(in_ok, u, ca.DM(c.fb))
    Xp, J, A, valid = pred(Xs, us, p)
    outs = dict(zip(ESTIMATOR_OUTPUTS, law.call([X, u, Xp, J, A, valid, Xn, R, RX, p, P, B, Q,
                                                 ca.MX(DEFAULT_FORGETTING), ca.MX(c.max_rel_step), ca.MX(1.0)])))
    order = ["p_new", "P_new", "e", "X_pred", "S", "step", "limited"]
    return ca.Function(f"{c.prefix}_{c.key}", [X, u, Xn, R, RX, p, P, B, Q],
                       [ca.densify(outs[n]) for n in order] + [ca.densify(outs["status"])],
                       ["X", "u", "X_next", "R", "R_X", "p_hat", "P", "bounds", "Q"], order + ["status"])


def _estimator_export(c: _Context):
    kind = c.key.split("_")[0]
    fun = _estimator_function(c, kind)
    what = ("extended Kalman filter with a random walk of covariance Q" if kind == "ekf"
            else f"recursive least squares with forgetting {DEFAULT_FORGETTING:g} (Q unused)")
    return Export(
        c.key, fun,
        f"One stride of the {what} on p = [k, d] with the exact-map predictor and its AD Jacobians "
        "(slipcas.control.adaptive.estimators), step cap "
        f"{c.max_rel_step:g} relative, clipped to the bounds.",
        [c.X_in(), Port("u", (3, 1), "control applied"),
         Port("X_next", (2, 1), "measured apex after the stride [z (m), ydot (m/s)]"),
         Port("R", (2, 2), "covariance of X_next (m^2, m^2/s^2), column-major (apex_estimate's cov)"),
         Port("R_X", (2, 2), "covariance of X (the previous stride's R)"),
         Port("p_hat", (2, 1), "current estimate [k (N/m), d (N s/m)]"),
         Port("P", (2, 2), "its covariance ((N/m)^2, (N s/m)^2), column-major"), c.bounds_in(),
         Port("Q", (2, 2), "random-walk covariance per stride ((N/m)^2, (N s/m)^2)")],
        [Port("p_new", (2, 1), "new estimate (= p_hat when skipped)"),
         Port("P_new", (2, 2), "its covariance: the error bars"),
         Port("e", (2, 1), "innovation X_next - X_pred [m, m/s]; NaN if no prediction"),
         Port("X_pred", (2, 1), "exact-map prediction g(X, u, p_hat) [m, m/s]"),
         Port("S", (2, 2), "innovation covariance"),
         Port("step", (2, 1), "applied change p_new - p_hat"),
         Port("limited", (1, 1), "1 if the step was capped or clipped")],
        "ESTIMATOR")


_UPDATE_DOC = {
    "p_new": "new estimate [k (N/m), d (N s/m)] (= p_hat when skipped)",
    "e": "prediction error X_next - X_pred (3.4) [m, m/s]; NaN if no prediction",
    "J": "dX_pred/dp at p_hat, column-major",
    "X_pred": "exact-map prediction g(X, u, p_hat) [m, m/s]",
    "cond": "condition number of J diag(max(|p_hat|, 1)) (inf if singular, NaN if skipped)",
    "damping": "Levenberg damping used (0 for a plain step), relative units",
    "step": "applied change p_new - p_hat [N/m, N s/m]",
    "limited": "1 if the step was capped or clipped to the bounds",
}


def robot_example_inputs(model, d: dict) -> dict:
    """The robot-loop inputs of ``example_main.c`` / ``bench_main.c``: a flight window
    ``t_win``, ``y_win``, ``z_win`` (the ascent to the apex ``X`` at 1 kHz, with a fixed
    +-0.1 mm pattern of noise), ``n_win`` (100 samples used), measurement covariances
    ``R_cov``, ``R_X`` (0.1 mm, 1 mm/s), and the estimators' ``P_cov``, ``Q_cov``
    (column-major)."""
    W, n = APEX_WINDOW, 100
    X = d["X"]
    tt = np.arange(W) / 1000.0
    s = tt - (n - 1) / 1000.0  # the apex at the n-th sample
    wiggle = 1e-4 * np.sin(7.0 * np.arange(W))
    z = X[0] - 0.5 * model.g * s**2 + wiggle
    y = X[1] * tt + np.roll(wiggle, 3)
    R = [1e-8, 0.0, 0.0, 1e-6]
    return {"t_win": tt.tolist(), "y_win": y.tolist(), "z_win": z.tolist(), "n_win": [float(n)],
            "R_cov": R, "R_X": R, "P_cov": default_covariance(d["p_hat"]).ravel(order="F").tolist(),
            "Q_cov": default_process_noise(d["p_hat"]).ravel(order="F").tolist()}

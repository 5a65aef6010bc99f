"""Closed-form pieces shared by every hybrid stride map: apex -> touchdown,
stance state -> Cartesian velocity, and the status/validity bookkeeping.

Stance state vectors follow :data:`slipcas.models.base.STANCE_STATE`:
``[theta, theta_d, rho, rho_d, E_damp, W_hip]``.
"""
from __future__ import annotations

import math

import casadi as ca


def touchdown_state(model, X, u):
    """Closed-form apex -> touchdown. Returns (stance state, t_td, drop height)."""
    g = model.g
    theta = u[0]
    rho = model.touchdown_length(u)
    drop = X[0] - rho * ca.cos(theta)
    dropc = ca.fmax(drop, 0)
    zdot = -ca.sqrt(2 * g * dropc)
    t_td = ca.sqrt(2 * dropc / g)
    ydot = X[1]
    rho_d = ydot * ca.sin(theta) + zdot * ca.cos(theta)
    theta_d = (ydot * ca.cos(theta) - zdot * ca.sin(theta)) / rho
    return ca.vertcat(theta, theta_d, rho, rho_d, 0, 0), t_td, drop


def cartesian_velocity(x):
    """Hip velocity ``(ydot, zdot)`` (m/s) and height ``z`` (m) of a stance state."""
    theta, theta_d, rho, rho_d = x[0], x[1], x[2], x[3]
    ydot = rho_d * ca.sin(theta) + rho * theta_d * ca.cos(theta)
    zdot = rho_d * ca.cos(theta) - rho * theta_d * ca.sin(theta)
    return ydot, zdot, rho * ca.cos(theta)


def finite_all(*exprs):
    """1 if every entry is finite (not NaN, not +-inf)."""
    ok = 1
    for e in exprs:
        for i in range(e.numel()):
            v = e[i]
            ok = ca.logic_and(ok, ca.logic_and(v == v, ca.fabs(v) < math.inf))
    return ok


def status_chain(checks) -> tuple:
    """``checks``: list of (ok expression, Status). The first failing one wins."""
    status = 0
    for ok, code in reversed(checks):
        status = ca.if_else(ok, status, int(code))
    valid = status == 0
    return valid, status



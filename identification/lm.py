"""A small bounded Levenberg-Marquardt solver for the identification's least squares.

The residual Functions of :mod:`.fit` return the residuals, their exact Jacobian
(CasADi forward AD) and per-stride validity flags in one call; with three parameters
at most, the linear algebra is negligible and a Gauss-Newton/Levenberg-Marquardt
iteration costs one such call.  Compared with Ipopt (exact second derivatives of the
bisection-based stride model, an interior point on the bounds) and with
``scipy.optimize.least_squares`` (separate residual and Jacobian calls, an SVD per
iteration), this needs fewer and cheaper evaluations; ``benchmarks/identify.py``
times all three.

Bounds are handled by an active set: a parameter at a bound whose gradient points out
of the box is frozen for the step, the others take the damped Gauss-Newton step, which
is then clipped to the box.  A trial point at which the model cannot complete every
stride (``valid`` false: overdamped stance, no liftoff, ...) is rejected like a point
that increases the cost.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["LMResult", "levenberg_marquardt", "STATUS_CONVERGED"]

STATUS_CONVERGED = "converged"


@dataclass
class LMResult:
    """Outcome of :func:`levenberg_marquardt`.

    Attributes
    ----------
    x : numpy.ndarray
        Final parameters.
    cost : float
        ``0.5 * sum(r**2)`` at ``x``.
    status : str
        ``"converged"`` (step and gradient tests met), ``"max_iter"``, ``"stalled"``
        (no decrease possible although not converged) or ``"invalid_start"``.
    success : bool
        ``status == "converged"``.
    iterations : int
        Accepted plus rejected steps.
    evaluations : int
        Residual/Jacobian evaluations.
    active : numpy.ndarray
        Boolean mask of parameters at a bound at the solution.
    time : float
        Wall time, s.
    """

    x: np.ndarray
    cost: float
    status: str
    success: bool
    iterations: int
    evaluations: int
    active: np.ndarray
    time: float


def levenberg_marquardt(
    fun: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, bool]],
    x0: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    *,
    xtol: float = 1e-10,
    ftol: float = 1e-12,
    gtol: float = 1e-10,
    max_iter: int = 100,
) -> LMResult:
    """Minimise ``0.5 |r(x)|^2`` subject to ``lb <= x <= ub``.

    Parameters
    ----------
    fun : callable
        ``x -> (r, J, valid)``: residuals ``(n,)``, Jacobian ``(n, p)`` and whether the
        model is valid at ``x``.
    x0, lb, ub : numpy.ndarray
        Start and bounds ``(p,)``; ``x0`` is clipped into the box.
    xtol : float
        Converged when an accepted step moves every component by less than ``xtol``
        (units of ``x``; on log-parameters a relative change) ...
    ftol : float
        ... or reduces the cost by less than ``ftol`` relative (the residuals' round-off
        floor is reached) ...
    gtol : float
        ... or when the projected gradient, scaled by the Jacobian column norms and the
        residual norm, is below ``gtol``.
    max_iter : int
        Largest number of steps tried (accepted or rejected).

    Returns
    -------
    LMResult
    """
    t0 = time.perf_counter()
    lb, ub = np.asarray(lb, float), np.asarray(ub, float)
    x = np.clip(np.asarray(x0, float), lb, ub)
    r, J, ok = fun(x)
    nev = 1
    if not ok or not np.all(np.isfinite(r)):
        return LMResult(x, np.inf, "invalid_start", False, 0, nev, np.zeros(x.size, bool),
                        time.perf_counter() - t0)
    cost = 0.5 * float(r @ r)
    lam, nu = 1e-3, 2.0  # damping relative to diag(J^T J); Nielsen's update
    status = "max_iter"
    it = 0
    fresh = True  # J and the gradient belong to the current x
    while it < max_iter:
        if fresh:
            g = J.T @ r
            A = J.T @ J
            at_lo = (x <= lb) & (g > 0)
            at_hi = (x >= ub) & (g < 0)
            free = ~(at_lo | at_hi)
            colnorm = np.sqrt(np.maximum(np.diag(A), 1e-300))
            rn = max(np.sqrt(2 * cost), 1e-300)
            if not free.any() or np.max(np.abs(g[free]) / (colnorm[free] * rn)) < gtol:
                status = STATUS_CONVERGED
                break
            Af, gf = A[np.ix_(free, free)], g[free]
            D = np.diag(np.diag(Af))
            fresh = False
        try:
            step = np.linalg.solve(Af + lam * D, -gf)
        except np.linalg.LinAlgError:
            step = np.full(gf.size, np.nan)
        if not np.all(np.isfinite(step)):
            status = "stalled"
            break
        x_new = x.copy()
        x_new[free] = np.clip(x[free] + step, lb[free], ub[free])
        dx = x_new[free] - x[free]
        pred = -(gf @ dx + 0.5 * dx @ Af @ dx)  # decrease the Gauss-Newton model predicts
        if pred <= ftol * cost or np.max(np.abs(dx), initial=0.0) < xtol:
            status = STATUS_CONVERGED  # nothing left that round-off would not swamp
            break
        it += 1
        r_new, J_new, ok_new = fun(x_new)
        nev += 1
        c_new = 0.5 * float(r_new @ r_new) if ok_new else np.inf
        rho = (cost - c_new) / pred if np.isfinite(c_new) else -np.inf
        if rho > 0:
            x, r, J, cost = x_new, r_new, J_new, c_new
            lam *= max(1 / 3, 1 - (2 * rho - 1) ** 3)
            nu = 2.0
            fresh = True
        else:
            lam *= nu
            nu *= 2
            if lam > 1e12:
                status = "stalled"
                break
    active = (x <= lb) | (x >= ub)
    return LMResult(x, cost, status, status == STATUS_CONVERGED, it, nev, active,
                    time.perf_counter() - t0)

"""Approximate analytic return map of the TD-SLIP, thesis section 2.2.2.

The unforced SLIP solution of :mod:`slipcas.maps.approx.slip` (touchdown at ``rho0``, force
liftoff (2.34) only), with the constant angular momentum replaced by the corrected
``p_hat = p0 + dp_tau + dp_g`` (2.42), iterated a fixed number of times (option
``iterations``, default 3) so that the map stays one closed-form expression: iteration
0 is the unforced map, each further one recomputes ``t_lo`` (and ``theta_lo``) with the
previous ``p_hat``.

Torque correction (option ``torque_average``). The momentum gained from the ramp
``tau(t) = tau0 (1 - t/t_f)`` is ``I(t) = tau0 (a - a**2/(2 t_f))`` with
``a = min(t, t_f)``; its stance average ``dp_tau = (1/T) int_0^T I(t) dt`` over
``T = t_lo`` is

* ``tau0 (T/2 - T**2/(6 t_f))``  for ``T <= t_f``,
* ``tau0 (t_f/2 - t_f**2/(6 T))`` for ``T > t_f``,

continuous with a continuous derivative at ``T = t_f``, where both equal the thesis'
(2.43) ``tau0 t_lo/3`` (which assumes ``t_f = t_lo``). ``"ramp"`` (default) uses this
general average, ``"thesis"`` uses ``tau0 t_lo/3`` whatever ``t_f`` is.

Gravity correction (2.44), option ``gravity_correction`` (off by default, Remark 2).

Liftoff angular rate (option ``liftoff_momentum``): the thesis substitutes ``p_hat``
"in all derivations", i.e. also the liftoff rate ``p_hat/rho_lo**2`` (``"average"``);
``"end"`` uses the momentum actually reached at liftoff, ``p0 + I(t_lo)`` (for
``t_f = t_lo`` that is ``p0 + tau0 t_lo/2``), plus the whole gravity impulse if
corrected.

Hip work ``W_hip = int tau theta_d dt`` is predicted in closed form with the linearised
rate (2.32) at ``p_hat``; the damping loss (3.20) as for SLIP.
"""
from __future__ import annotations

import casadi as ca

from slipcas.maps.approx.slip import (
    damping_integral,
    finish_map,
    osc_integrals,
    scales,
    self_consistency,
    solve_stance,
    stance_state,
    to_si,
)
from slipcas.maps.hybrid import touchdown_state
from slipcas.precision import BRANCH_GUARD


def ramp_impulse(tau0, t_f, T):
    """Momentum ``int_0^T tau dt`` of the ramp (any consistent units)."""
    a = ca.fmin(T, t_f)
    return tau0 * (a - a**2 / (2 * t_f))


def ramp_impulse_average(tau0, t_f, T, mode: str = "ramp"):
    """Stance average ``(1/T) int_0^T int_0^t tau`` of the ramp's impulse (module doc)."""
    if mode == "thesis":
        return tau0 * T / 3
    before = tau0 * (T / 2 - T**2 / (6 * t_f))
    after = tau0 * (t_f / 2 - t_f**2 / (6 * ca.fmax(T, BRANCH_GUARD)))  # T > t_f there
    return ca.if_else(T <= t_f, before, after)


def ramp_work(s: dict, tau0, t_f, T):
    """``int_0^min(T,t_f) tau0 (1 - t/t_f) theta_d(t) dt`` with ``theta_d`` from (2.32)."""
    p = s["p"]
    X = 3 * p - 2 * p * s["e0"]
    a = ca.fmin(T, t_f)
    i0, i1 = osc_integrals(s["sigma"], s["wd"], s["phi"], a)
    lin = X * (a - a**2 / (2 * t_f))
    return tau0 * (lin - 2 * p * s["M"] * (i0 - i1 / t_f))


def tdslip_stance(model, X, u, p, opts: dict) -> dict:
    """All dimensionless AAS quantities of one TD-SLIP stride."""
    kappa, c, lam, estar = scales(model, p)
    x_td, t_td, drop = touchdown_state(model, X, u)
    tau0 = u[1] / estar  # tau / (m g rho0)
    t_f = u[2] / lam
    q = solve_stance(
        kappa, c, x_td[1] * lam, 1, x_td[3] * lam / model.rho0, x_td[0], None, opts,
        impulse_average=lambda T: ramp_impulse_average(tau0, t_f, T, opts["torque_average"]),
        impulse_total=lambda T: ramp_impulse(tau0, t_f, T),
        iterations=opts["iterations"],
    )
    q.update(kappa=kappa, c=c, lam=lam, estar=estar, x_td=x_td, t_td=t_td, drop=drop,
             tau0=tau0, t_f=t_f)
    return q


def build_tdslip_approx_map(model, **opts) -> ca.Function:
    """The TD-SLIP AAS return map (see module docstring); options already normalised."""
    X = ca.SX.sym("X", 2)
    u = ca.SX.sym("u", 3)
    p = ca.SX.sym("p", 2)
    q = tdslip_stance(model, X, u, p, opts)
    s, lam, estar, th_td, c = q["s"], q["lam"], q["estar"], q["x_td"][0], q["c"]
    t_b, t_lo = s["t_b"], q["t_lo"]
    b = stance_state(s, t_b, th_td, opts, q["p_hat"])
    x_b = to_si(model, lam, estar, *b, c * damping_integral(s, t_b),
                ramp_work(s, q["tau0"], q["t_f"], t_b))
    lo = stance_state(s, t_lo, th_td, opts, q["p_rate"], rho_d=q["rhod_lo"], rho=q["rho_lo"])
    x_lo = to_si(model, lam, estar, *lo, c * damping_integral(s, t_lo),
                 ramp_work(s, q["tau0"], q["t_f"], t_lo))
    consistency = lambda X_next: self_consistency(  # noqa: E731
        model, X, X_next, x_lo[5], x_lo, q["p_hat"], q["p_next"], opts)[0]
    return finish_map(model, f"{model.name}_approx_map", X, u, p, q["x_td"], q["t_td"],
                      q["drop"], x_b, x_lo, t_b * lam, t_lo * lam, q["domain"],
                      consistency=consistency)


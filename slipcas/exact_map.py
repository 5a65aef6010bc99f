"""The exact apex-to-apex return map (the thesis' "ESM") as one ``casadi.Function``.

Construction (see README, "How the exact map works"):

1. apex -> touchdown in closed form (ballistic flight), converted to polar stance state;
2. touchdown -> bottom: a shooting segment of fixed-step 8th-order Runge-Kutta whose
   duration ``T_b`` is the unknown of a ``fast_newton`` rootfinder on ``rho_d = 0``;
3. bottom -> liftoff: a second segment whose duration is the root of the liftoff
   condition (:meth:`~slipcas.model.HopperModel.liftoff_residual`);
4. liftoff -> apex in closed form.

Each rootfinder is seeded from the closed-form damped linear oscillator about the
segment's start, so it converges to the first (positive-time) root; the segment's
interior nodes are then checked to make sure no earlier crossing was skipped. A segment
in which the hip torque ramp ends is split at the ramp's end, so the integrator never
steps across the kink. Derivatives with respect to ``X``, ``u`` and ``p`` come from
CasADi's AD through the rootfinders (implicit function theorem), hence are exact for
the discretised map. Everything here can be exported with CasADi's C code generator.
"""
from __future__ import annotations

import math

import casadi as ca

from slipcas.errors import Status
from slipcas.hybrid import cartesian_velocity, finite_all, status_chain, touchdown_state
from slipcas.integrate import integrate_fixed

#: fixed RK8 steps per stance segment (per torque sub-interval for TD-SLIP)
DEFAULT_STEPS = 10
#: rootfinder settings: stopping tolerance on the event residual, iteration cap
NEWTON_ABSTOL = 1e-14
NEWTON_MAX_ITER = 40
#: a solved event residual above this (m/s for bottom, m for liftoff) is a failure
RESIDUAL_TOL = 1e-9


def _oscillator(model, x, p):
    """Damped linear radial oscillator about stance state x: (sigma, omega_d, offset)."""
    theta, theta_d, rho = x[0], x[1], x[2]
    k, d = p[0], p[1]
    m = model.m
    w2 = k / m + 3 * theta_d**2
    f0 = rho * theta_d**2 - model.g * ca.cos(theta) + k / m * (model.rho0 - rho)
    e = f0 / w2
    sigma = d / (2 * m)
    wd = ca.sqrt(ca.fmax(w2 - sigma**2, 0.01 * w2))
    return sigma, wd, e


def bottom_time_guess(model, x, p):
    """Time (s) from touchdown to the first zero of rho_d of the linear oscillator."""
    sigma, wd, e = _oscillator(model, x, p)
    A = -e
    B = (x[3] + sigma * A) / wd
    C = x[3]
    D = -sigma * B - wd * A
    return ca.atan2(-C, D) / wd


def liftoff_time_guess(model, x, u, p):
    """Time (s) from bottom until the leg regains its liftoff length (linear oscillator)."""
    sigma, wd, e = _oscillator(model, x, p)
    target = model.rho0 - (model.rho0 - model.touchdown_length(u)) * 0  # rest length
    if model.name == "slip":
        target = ca.fmin(u[2], model.rho0)
    ratio = (x[2] + e - target) / ca.fmax(e, 1e-12)
    return ca.acos(ca.fmin(ca.fmax(ratio, -0.98), 0.98)) / wd


def stance_segment(model, steps: int) -> ca.Function:
    """SX Function ``(x0, t0, T, u, p) -> (x_end, rho_d_max, h_min, theta_absmax, z_min)``.

    Integrates the stance over ``[t0, t0+T]``; ``rho_d_max`` and ``h_min`` are the
    largest leg rate and the smallest liftoff residual over the *interior* nodes (used
    to check a root is the first one); ``theta_absmax`` and ``z_min`` range over all
    nodes.
    """
    x0 = ca.SX.sym("x0", 6)
    t0 = ca.SX.sym("t0")
    T = ca.SX.sym("T")
    u = ca.SX.sym("u", 3)
    p = ca.SX.sym("p", 2)
    t_end = t0 + T
    t_switch = model.torque_end_time(u)
    if t_switch is None:
        nodes = integrate_fixed(lambda t, x: model.stance_rhs(t, x, u, p), x0, t0, T, steps)
    else:
        ts = ca.fmin(ca.fmax(t_switch, t0), t_end)
        on = integrate_fixed(lambda t, x: model.stance_rhs(t, x, u, p, True), x0, t0, ts - t0, steps)
        off = integrate_fixed(
            lambda t, x: model.stance_rhs(t, x, u, p, False), on[-1], ts, t_end - ts, steps
        )
        nodes = on + off[1:]
    interior = nodes[1:-1]
    rho_d_max = interior[0][3]
    h_min = model.liftoff_residual(interior[0], u, p)
    for n in interior[1:]:
        rho_d_max = ca.fmax(rho_d_max, n[3])
        h_min = ca.fmin(h_min, model.liftoff_residual(n, u, p))
    theta_abs = ca.fabs(nodes[0][0])
    z_min = nodes[0][2] * ca.cos(nodes[0][0])
    for n in nodes[1:]:
        theta_abs = ca.fmax(theta_abs, ca.fabs(n[0]))
        z_min = ca.fmin(z_min, n[2] * ca.cos(n[0]))
    return ca.Function(
        "stance_segment",
        [x0, t0, T, u, p],
        [nodes[-1], rho_d_max, h_min, theta_abs, z_min],
        ["x0", "t0", "T", "u", "p"],
        ["x_end", "rho_d_max", "h_min", "theta_absmax", "z_min"],
    )


def _event_rootfinder(name: str, segment: ca.Function, event) -> ca.Function:
    """fast_newton on the segment duration T: event(x_end(T), u, p) = 0."""
    T = ca.SX.sym("T")
    par = ca.SX.sym("par", 6 + 1 + 3 + 2)
    x0, t0, u, p = par[0:6], par[6], par[7:10], par[10:12]
    x_end = segment(x0, t0, T, u, p)[0]
    residual = ca.Function(f"{name}_residual", [T, par], [event(x_end, u, p)], ["T", "par"], ["r"])
    return ca.rootfinder(
        name,
        "fast_newton",
        residual,
        {"abstol": NEWTON_ABSTOL, "abstolStep": 1e-16, "max_iter": NEWTON_MAX_ITER,
         "error_on_fail": False},
    )


def build_exact_map(model, steps: int = DEFAULT_STEPS) -> ca.Function:
    """Build the exact return map of ``model`` (see module docstring)."""
    segment = stance_segment(model, steps)
    rf_bottom = _event_rootfinder("bottom_time", segment, lambda x, u, p: x[3])
    rf_liftoff = _event_rootfinder("liftoff_time", segment, model.liftoff_residual)

    # closed-form helpers as SX Functions (inlined into the MX graph as calls)
    Xs, us, ps = ca.SX.sym("X", 2), ca.SX.sym("u", 3), ca.SX.sym("p", 2)
    xs = ca.SX.sym("x", 6)
    x_td_s, t_td_s, drop_s = touchdown_state(model, Xs, us)
    f_td = ca.Function("touchdown", [Xs, us], [x_td_s, t_td_s, drop_s])
    f_guess_b = ca.Function("bottom_guess", [xs, ps], [bottom_time_guess(model, xs, ps)])
    f_guess_lo = ca.Function("liftoff_guess", [xs, us, ps], [liftoff_time_guess(model, xs, us, ps)])
    f_h = ca.Function("liftoff_residual", [xs, us, ps], [model.liftoff_residual(xs, us, ps)])
    ydot_s, zdot_s, z_s = cartesian_velocity(xs)
    f_cart = ca.Function("cartesian", [xs], [ydot_s, zdot_s, z_s])
    f_argok = ca.Function(
        "argument_ok", [Xs, us, ps],
        [ca.logic_and(ca.logic_and(model.argument_ok(us, ps), Xs[0] > 0), finite_all(Xs, us, ps))],
    )

    X = ca.MX.sym("X", 2)
    u = ca.MX.sym("u", 3)
    p = ca.MX.sym("p", 2)
    x_td, t_td, drop = f_td(X, u)
    zero = ca.MX(0)
    T_b = rf_bottom(f_guess_b(x_td, p), ca.vertcat(x_td, zero, u, p))
    x_b, rho_d_max, _, th1, z1 = segment(x_td, zero, T_b, u, p)
    T_2 = rf_liftoff(f_guess_lo(x_b, u, p), ca.vertcat(x_b, T_b, u, p))
    x_lo, _, h_min, th2, z2 = segment(x_b, T_b, T_2, u, p)
    t_lo = T_b + T_2
    ydot_lo, zdot_lo, z_lo = f_cart(x_lo)
    z_next = z_lo + zdot_lo**2 / (2 * model.g)
    X_next = ca.vertcat(z_next, ydot_lo)
    t_stride = t_td + t_lo + zdot_lo / model.g

    checks = [
        (f_argok(X, u, p), Status.INVALID_ARGUMENT),
        (drop > 0, Status.APEX_BELOW_TOUCHDOWN),
        (x_td[3] < 0, Status.NO_COMPRESSION),
        (ca.logic_and(th1 < math.pi / 2, th2 < math.pi / 2), Status.LEG_ANGLE_OUT_OF_RANGE),
        (ca.logic_and(z1 > 0, z2 > 0), Status.HIP_HITS_GROUND),
        (
            ca.logic_and(
                ca.logic_and(ca.fabs(x_b[3]) < RESIDUAL_TOL, T_b > 0), rho_d_max < RESIDUAL_TOL
            ),
            Status.NO_BOTTOM,
        ),
        (
            ca.logic_and(
                ca.logic_and(f_h(x_b, u, p) > 0, ca.fabs(f_h(x_lo, u, p)) < RESIDUAL_TOL * model.rho0),
                ca.logic_and(ca.logic_and(T_2 > 0, h_min > -RESIDUAL_TOL * model.rho0), x_lo[3] > 0),
            ),
            Status.NO_LIFTOFF,
        ),
        (zdot_lo > 0, Status.NO_NEXT_APEX),
        (finite_all(X_next, ca.vertcat(t_stride)), Status.SOLVER_FAILED),
    ]
    valid, status = status_chain(checks)
    return ca.Function(
        f"{model.name}_exact_map",
        [X, u, p],
        [X_next, t_td, T_b, t_lo, t_stride, x_td, x_b, x_lo, valid, status],
        ["X", "u", "p"],
        ["X_next", "t_td", "t_b", "t_lo", "t_stride", "x_td", "x_b", "x_lo", "valid", "status"],
    )

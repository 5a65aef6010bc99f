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
from slipcas.integrate import integrate_fixed, rk8_step

#: fixed RK8 steps per stance segment (per torque sub-interval for TD-SLIP)
DEFAULT_STEPS = 8
#: evaluate the RK8 steps as a loop over one step Function (see build_exact_map)
LOOPED = False
#: RK8 steps of the short closing segment on which each event time is solved
REFINE_STEPS = 2
#: the closing segment may span at most this fraction of the guessed segment duration
MAX_REFINE = 0.5
#: rootfinder settings: stopping tolerance on the event residual, iteration cap
NEWTON_ABSTOL = 1e-14
NEWTON_MAX_ITER = 20
#: the leg collapsing below this fraction of rho0 puts the hip on the ground (the
#: dynamics are singular at rho = 0); checked before the leg angle, which a collapse
#: sends spinning
HIP_MIN_LEG = 0.05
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


def segment_nodes(model, x0, t0, T, u, p, steps: int) -> list:
    """Stance states at the nodes of ``[t0, t0+T]`` integrated with ``steps`` RK8 steps.

    If the hip torque switches off inside the interval (TD-SLIP ramp end), the
    interval is split there and each part gets ``steps`` steps, so no step straddles
    the kink; a part of zero length repeats its start node.
    """
    t_switch = model.torque_end_time(u)
    if t_switch is None:
        return integrate_fixed(lambda t, x: model.stance_rhs(t, x, u, p), x0, t0, T, steps)
    t_end = t0 + T
    ts = _switch_point(t_switch, t0, t_end)
    # torque switch of each part, from its midpoint (T may be negative: backward)
    on1 = (t0 + ts) / 2 < t_switch
    on2 = (ts + t_end) / 2 < t_switch
    first = integrate_fixed(lambda t, x: model.stance_rhs(t, x, u, p, on1), x0, t0, ts - t0, steps)
    second = integrate_fixed(lambda t, x: model.stance_rhs(t, x, u, p, on2), first[-1], ts, t_end - ts, steps)
    return first + second[1:]


def rk8_step_function(model) -> ca.Function:
    """SX Function ``(x, t, h, u, p, on) -> x_next``: one RK8 step of the stance, the
    hip-torque switch ``on`` (1/0) held over the step. Cached on the model."""

    def build():
        x = ca.SX.sym("x", 6)
        t, h, on = ca.SX.sym("t"), ca.SX.sym("h"), ca.SX.sym("on")
        u, p = ca.SX.sym("u", 3), ca.SX.sym("p", 2)
        x_next = rk8_step(lambda tt, xx: model.stance_rhs(tt, xx, u, p, on), x, t, h)
        return ca.Function("stance_rk8_step", [x, t, h, u, p, on], [x_next],
                           ["x", "t", "h", "u", "p", "on"], ["x_next"])

    return model.cached_function(("stance_rk8_step",), build)


def _looped(model, x0, t0, T, u, p, on, steps: int) -> list:
    """``steps`` RK8 steps over ``[t0, t0+T]`` as one ``mapaccum`` call (MX)."""
    acc = rk8_step_function(model).mapaccum("stance_steps", steps)
    h = T / steps
    t_row = t0 + h * ca.DM(range(steps)).T
    out = acc(x0, t_row, ca.repmat(h, 1, steps), ca.repmat(u, 1, steps), ca.repmat(p, 1, steps),
              ca.repmat(on, 1, steps))
    return [x0] + ca.horzsplit(out)


def segment_nodes_looped(model, x0, t0, T, u, p, steps: int) -> list:
    """As :func:`segment_nodes`, with the steps as a loop over one step Function:
    much smaller code and cheaper derivatives than the unrolled expression."""
    t_switch = model.torque_end_time(u)
    if t_switch is None:
        return _looped(model, x0, t0, T, u, p, 1, steps)
    t_end = t0 + T
    ts = _switch_point(t_switch, t0, t_end)
    on1 = (t0 + ts) / 2 < t_switch
    on2 = (ts + t_end) / 2 < t_switch
    first = _looped(model, x0, t0, ts - t0, u, p, on1, steps)
    second = _looped(model, first[-1], ts, t_end - ts, u, p, on2, steps)
    return first + second[1:]


def _switch_point(t_switch, t0, t_end):
    """``t_switch`` clamped into the interval between ``t0`` and ``t_end`` (either order)."""
    return ca.fmin(ca.fmax(t_switch, ca.fmin(t0, t_end)), ca.fmax(t0, t_end))


def stance_nodes(model, steps: int, looped: bool = False) -> ca.Function:
    """Function ``(x0, t0, T, u, p) -> (nodes, times)``: the stance integrated over
    ``[t0, t0+T]``, all node states (6 x M) and their times (1 x M).

    For a model whose hip torque switches off (TD-SLIP), the unrolled form selects at
    run time (a CasADi ``conditional``) between one part with the torque on throughout,
    one with it off throughout, and the split at the switch, so that the common cases
    cost one part, not two; all three lay out the same ``2*steps + 1`` nodes.
    """
    if looped or model.torque_end_time(ca.SX.sym("u", 3)) is None:
        return _stance_nodes_plain(model, steps, looped)
    parts = [_stance_nodes_single(model, steps, on) for on in (1, 0)]
    return _switched(model, "stance_nodes", parts, _stance_nodes_plain(model, steps, False),
                     ["nodes", "times"])


def _stance_nodes_plain(model, steps: int, looped: bool) -> ca.Function:
    sym = ca.MX if looped else ca.SX
    x0 = sym.sym("x0", 6)
    t0 = sym.sym("t0")
    T = sym.sym("T")
    u = sym.sym("u", 3)
    p = sym.sym("p", 2)
    nodes = (segment_nodes_looped if looped else segment_nodes)(model, x0, t0, T, u, p, steps)
    times = segment_times(model, t0, T, u, steps)
    return ca.Function(
        "stance_nodes_split" if model.torque_end_time(u) is not None else "stance_nodes",
        [x0, t0, T, u, p], [ca.hcat(nodes), ca.hcat(times)],
        ["x0", "t0", "T", "u", "p"], ["nodes", "times"],
    )


def _stance_nodes_single(model, steps: int, on: int) -> ca.Function:
    """One part with the torque switch fixed, padded to the split layout."""
    x0, t0, T = ca.SX.sym("x0", 6), ca.SX.sym("t0"), ca.SX.sym("T")
    u, p = ca.SX.sym("u", 3), ca.SX.sym("p", 2)
    nodes = integrate_fixed(lambda t, x: model.stance_rhs(t, x, u, p, on), x0, t0, T, steps)
    times = [t0 + T * i / steps for i in range(steps + 1)]
    nodes += [nodes[-1]] * steps
    times += [times[-1]] * steps
    return ca.Function(f"stance_nodes_{'on' if on else 'off'}", [x0, t0, T, u, p],
                       [ca.hcat(nodes), ca.hcat(times)], ["x0", "t0", "T", "u", "p"], ["nodes", "times"])


def _switched(model, name: str, cases: list, split: ca.Function, out_names: list) -> ca.Function:
    """MX Function ``(x0, t0, T, u, p) -> outputs`` evaluating only one of
    ``cases[0]`` (torque on over the whole interval), ``cases[1]`` (off) or ``split``."""
    x0, t0, T = ca.MX.sym("x0", 6), ca.MX.sym("t0"), ca.MX.sym("T")
    u, p = ca.MX.sym("u", 3), ca.MX.sym("p", 2)
    t_switch = model.torque_end_time(u)
    lo, hi = ca.fmin(t0, t0 + T), ca.fmax(t0, t0 + T)
    index = ca.if_else(t_switch >= hi, 0, ca.if_else(t_switch <= lo, 1, 2))
    sw = ca.Function.conditional(f"{name}_switch", cases, split)
    out = sw(index, x0, t0, T, u, p)
    out = out if isinstance(out, (list, tuple)) else [out]
    return ca.Function(name, [x0, t0, T, u, p], list(out), ["x0", "t0", "T", "u", "p"], out_names)


def segment_times(model, t0, T, u, steps: int) -> list:
    """Times (s) of the nodes returned by :func:`segment_nodes`."""
    t_switch = model.torque_end_time(u)
    if t_switch is None:
        return [t0 + T * i / steps for i in range(steps + 1)]
    ts = _switch_point(t_switch, t0, t0 + T)
    on = [t0 + (ts - t0) * i / steps for i in range(steps + 1)]
    return on + [ts + (t0 + T - ts) * i / steps for i in range(1, steps + 1)]


def segment_checks(model, n_nodes: int) -> ca.Function:
    """SX Function ``(nodes, times, t_event, u, p) -> (rho_d_max, h_min, theta_absmax, rho_min)``.

    ``rho_d_max`` and ``h_min`` are the largest leg rate and smallest liftoff residual
    over the nodes strictly between the segment start and the event (a root is the
    first one only if the event function kept its sign there); ``theta_absmax`` and
    ``rho_min`` (leg length, m) range over the nodes up to the event.
    """
    nodes = ca.SX.sym("nodes", 6, n_nodes)
    times = ca.SX.sym("times", 1, n_nodes)
    t_event = ca.SX.sym("t_event")
    u = ca.SX.sym("u", 3)
    p = ca.SX.sym("p", 2)
    t0 = times[0]
    rho_d_max = -ca.inf
    h_min = ca.inf
    theta_abs = ca.fabs(nodes[0, 0])
    rho_min = nodes[2, 0]
    for i in range(1, n_nodes):
        n = nodes[:, i]
        inside = ca.logic_and(times[i] > t0, times[i] < t_event)
        rho_d_max = ca.if_else(inside, ca.fmax(rho_d_max, n[3]), rho_d_max)
        h_min = ca.if_else(inside, ca.fmin(h_min, model.liftoff_residual(n, u, p)), h_min)
        upto = times[i] <= t_event
        theta_abs = ca.if_else(upto, ca.fmax(theta_abs, ca.fabs(n[0])), theta_abs)
        rho_min = ca.if_else(upto, ca.fmin(rho_min, n[2]), rho_min)
    return ca.Function(
        "segment_checks", [nodes, times, t_event, u, p], [rho_d_max, h_min, theta_abs, rho_min],
        ["nodes", "times", "t_event", "u", "p"], ["rho_d_max", "h_min", "theta_absmax", "rho_min"],
    )


def _refinement(model, name: str, event, steps: int, looped: bool = False) -> tuple[ca.Function, ca.Function]:
    """The short closing segment of an event and its rootfinder.

    Returns ``(refine, rootfinder)``: ``refine(x0, t0, delta, u, p) -> x_end``
    integrates ``[t0, t0 + delta]`` (``delta`` of either sign) in ``steps`` RK8 steps;
    ``rootfinder(delta0, [x0; t0; u; p]) -> delta`` is ``fast_newton`` on
    ``event(refine(...)) = 0``.
    """
    sym = ca.MX if looped else ca.SX
    x0 = sym.sym("x0", 6)
    t0 = sym.sym("t0")
    delta = sym.sym("delta")
    u = sym.sym("u", 3)
    p = sym.sym("p", 2)
    x_end = (segment_nodes_looped if looped else segment_nodes)(model, x0, t0, delta, u, p, steps)[-1]
    refine = ca.Function(f"{name}_refine", [x0, t0, delta, u, p], [x_end],
                         ["x0", "t0", "delta", "u", "p"], ["x_end"])
    if not looped and model.torque_end_time(u) is not None:
        cases = []
        for on in (1, 0):
            xe = integrate_fixed(lambda t, x: model.stance_rhs(t, x, u, p, on), x0, t0, delta, steps)[-1]
            cases.append(ca.Function(f"{name}_refine_{'on' if on else 'off'}", [x0, t0, delta, u, p], [xe]))
        refine = _switched(model, f"{name}_refine", cases, refine, ["x_end"])
        x0, t0, delta = ca.MX.sym("x0", 6), ca.MX.sym("t0"), ca.MX.sym("delta")
        u, p = ca.MX.sym("u", 3), ca.MX.sym("p", 2)
        x_end = refine(x0, t0, delta, u, p)
    par = ca.vertcat(x0, t0, u, p)
    residual = ca.Function(f"{name}_residual", [delta, par], [event(x_end, u, p)], ["delta", "par"], ["r"])
    rf = ca.rootfinder(
        name,
        "fast_newton",
        residual,
        {"abstol": NEWTON_ABSTOL, "abstolStep": 1e-16, "max_iter": NEWTON_MAX_ITER, "error_on_fail": False},
    )
    return refine, rf


def build_exact_map(model, steps: int = DEFAULT_STEPS, looped: bool = LOOPED) -> ca.Function:
    """Build the exact return map of ``model`` (see module docstring).

    ``looped=True`` evaluates the RK8 steps as a loop over one step Function
    (``mapaccum``) instead of one unrolled expression: same numbers, much smaller
    generated code and faster derivatives."""
    main = stance_nodes(model, steps, looped)
    n_nodes = main.size2_out(0)
    checks_fn = segment_checks(model, n_nodes)
    refine_b, rf_b = _refinement(model, "bottom_time", lambda x, u, p: x[3], REFINE_STEPS, looped)
    refine_lo, rf_lo = _refinement(model, "liftoff_time", model.liftoff_residual, REFINE_STEPS, looped)

    # closed-form helpers as SX Functions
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

    def event(x0, t0, guess, refine, rf, residual, tol):
        nodes, times = main(x0, t0, guess, u, p)
        xa = nodes[:, -1]
        delta = rf(0, ca.vertcat(xa, t0 + guess, u, p))
        x_ev = refine(xa, t0 + guess, delta, u, p)
        t_ev = t0 + guess + delta
        # if the event was not found, the whole segment is checked (a fall explains it)
        t_check = ca.if_else(ca.fabs(residual(x_ev)) < tol, t_ev, ca.inf)
        return x_ev, t_ev, delta, checks_fn(nodes, times, t_check, u, p)

    zero = ca.MX(0)
    Tb0 = f_guess_b(x_td, p)
    x_b, t_b, delta_b, (rho_d_max, _, th1, rho1) = event(x_td, zero, Tb0, refine_b, rf_b, lambda x: x[3], RESIDUAL_TOL)
    Tl0 = f_guess_lo(x_b, u, p)
    x_lo, t_lo, delta_lo, (_, h_min, th2, rho2) = event(
        x_b, t_b, Tl0, refine_lo, rf_lo, lambda x: f_h(x, u, p), RESIDUAL_TOL * model.rho0
    )
    ydot_lo, zdot_lo, z_lo = f_cart(x_lo)
    z_next = z_lo + zdot_lo**2 / (2 * model.g)
    X_next = ca.vertcat(z_next, ydot_lo)
    t_stride = t_td + t_lo + zdot_lo / model.g
    tol_h = RESIDUAL_TOL * model.rho0

    checks = [
        (f_argok(X, u, p), Status.INVALID_ARGUMENT),
        (drop > 0, Status.APEX_BELOW_TOUCHDOWN),
        (x_td[3] < 0, Status.NO_COMPRESSION),
        (ca.fmin(rho1, rho2) > HIP_MIN_LEG * model.rho0, Status.HIP_HITS_GROUND),
        (ca.logic_and(th1 < math.pi / 2, th2 < math.pi / 2), Status.LEG_ANGLE_OUT_OF_RANGE),
        (
            ca.logic_and(
                ca.logic_and(ca.fabs(x_b[3]) < RESIDUAL_TOL, t_b > 0), rho_d_max < RESIDUAL_TOL
            ),
            Status.NO_BOTTOM,
        ),
        (
            ca.logic_and(
                ca.logic_and(f_h(x_b, u, p) > 0, ca.fabs(f_h(x_lo, u, p)) < tol_h),
                ca.logic_and(ca.logic_and(t_lo > t_b, h_min > -tol_h), x_lo[3] > 0),
            ),
            Status.NO_LIFTOFF,
        ),
        (zdot_lo > 0, Status.NO_NEXT_APEX),
        (
            ca.logic_and(
                ca.logic_and(ca.fabs(delta_b) <= MAX_REFINE * Tb0, ca.fabs(delta_lo) <= MAX_REFINE * Tl0),
                finite_all(X_next, ca.vertcat(t_stride)),
            ),
            Status.SOLVER_FAILED,
        ),
    ]
    valid, status = status_chain(checks)
    return ca.Function(
        f"{model.name}_exact_map",
        [X, u, p],
        [X_next, t_td, t_b, t_lo, t_stride, x_td, x_b, x_lo, valid, status],
        ["X", "u", "p"],
        ["X_next", "t_td", "t_b", "t_lo", "t_stride", "x_td", "x_b", "x_lo", "valid", "status"],
    )

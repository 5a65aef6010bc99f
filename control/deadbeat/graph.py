"""The code-generatable deadbeat solve: named CasADi Functions in one record, :class:`DeadbeatGraph`.

The solve strategy is written here once, as ``Function.conditional`` branches (only the
branches taken are evaluated, in the VM and in generated C):

* **warm start** (``v_prev`` finite): the solve from the previous stride's unknowns, kept
  when it passes every check;
* otherwise, or when it fails: the **cold solve** — on the exact map first the same solve
  from the AAS deadbeat's solution, then Newton from the energy **seed**.

The "solve from a start" is Newton (``fast_newton``) and the checks on the AAS map; on the
exact map it is up to :data:`BROYDEN_STEPS` Broyden steps (no Jacobian of the exact map),
and Newton from their best step when they do not converge. :attr:`DeadbeatGraph.traced`
is the same graph with one more output, ``trace``, that records what each attempt did
(Newton run and from where, Broyden steps): the numeric front end
(:class:`~slipcas.control.Deadbeat`) evaluates it and reads the outcome, so the strategy
is not written a second time in Python.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from typing import Any, Callable

import casadi as ca
import numpy as np

from slipcas.control.deadbeat.equations import DeadbeatEquations
from slipcas.control.deadbeat.status import DeadbeatStatus
from slipcas.maps.hybrid import finite_all
from slipcas.models.base import options_key
from slipcas.precision import DOUBLE, tolerances

__all__ = ["DeadbeatGraph", "deadbeat_graph", "aas_equations", "broyden_weights", "named",
           "CHECK_OUTPUTS", "SOLVE_OUTPUTS", "STRIDE_OUTPUTS", "POLISH_OUTPUTS", "TRACE_SLOT"]

#: Newton settings (on the residual scaled by ``|X_goal|``)
NEWTON_ABSTOL = DOUBLE.newton_abstol  # (single precision: slipcas.precision.SINGLE)
NEWTON_MAX_ITER = 30
#: Newton also stops after a step below this (max over the unknowns, in their units: rad,
#: m, N m, s): convergence is quadratic, so the iterate after such a step is accurate to
#: about its square, and the Jacobian evaluation that would only confirm it is skipped
#: (the checks still evaluate the map there and require :data:`TOLERANCE`)
NEWTON_STEP_TOL = DOUBLE.newton_step_tol
#: accepted relative apex error ``|X_next - X_goal| / |X_goal|`` per map
TOLERANCE = dict(DOUBLE.deadbeat_tolerance)
#: warm-started solves of the exact map: Broyden steps from the previous stride's
#: unknowns, starting from the previous stride's Broyden matrix when it is carried
#: (``B_prev``), else from the Jacobian of the AAS map's residual (a few microseconds,
#: where the exact map's costs three of its residuals even from its forward tangents), at
#: most this many, until the largest scaled residual entry is at most ``POLISH_ABSTOL``;
#: a start from which they do not get there is solved by the full Newton instead, from the
#: step with the smallest residual (from a start 5-20 % of ``p`` away, as in the first
#: strides of a run, TD-SLIP's Broyden steps need 9-10)
BROYDEN_STEPS = 10
#: ... a tenth of the exact map's :data:`TOLERANCE` (the relative apex error the
#: checks accept): at steady state the warm start often meets it at once (a hundredth,
#: 1e-12, cost TD-SLIP 0.6 and SLIP 0.3 more Broyden steps per stride of the study)
POLISH_ABSTOL = DOUBLE.polish_abstol
#: Broyden's update weighs the unknowns by ``1 / c_j**2``, ``c_j`` the norm of column ``j``
#: of the starting matrix relative to the largest, held above this: the least-change
#: update in unknowns of equal effect on the residual rather than in their units
#: (TD-SLIP's ``[theta_td (rad), tau0 (N m), t_f (s)]`` differ by two orders of
#: magnitude; scaled, its study strides take 2.9 Broyden steps instead of 3.6, SLIP's
#: 2.2 instead of 2.1)
BROYDEN_SCALE_MIN = 1e-6
#: accepted ``|t_f - t_lo|`` (TD-SLIP), in units of ``sqrt(rho0/g)``
T_TOLERANCE = DOUBLE.t_tolerance
#: slack on the limit margins (same units as each margin)
LIMIT_SLACK = DOUBLE.limit_slack

#: outputs of the checks (``check``, ``check_at``, ``newton_checked``, ``from_warm``)
CHECK_OUTPUTS = ("v", "u", "X_next", "err", "t_err", "min_margin", "map_status", "status")
#: outputs of the solves (``solve``, ``warm`` adds ``warm``, ``warm_carry`` ``warm, B``)
SOLVE_OUTPUTS = ("v0",) + CHECK_OUTPUTS
#: outputs of ``stride``
STRIDE_OUTPUTS = ("u", "X_next", "r", "margins", "status")
#: outputs of ``polish``
POLISH_OUTPUTS = ("v", "u", "X_next", "r", "margins", "map_status", "done", "steps", "v_best", "B")
#: one attempt's entries in ``trace`` (then the ``n`` entries of the Newton start)
TRACE_SLOT = ("newton_ran", "broyden_steps")
_IN = ("X", "X_goal", "p")


def named(f: ca.Function, values) -> dict:
    """The outputs ``values`` of ``f`` (a call's result) by ``f``'s output names."""
    return dict(zip(f.name_out(), values))


@dataclass(frozen=True)
class DeadbeatGraph:
    """The named CasADi Functions of one deadbeat (model, map, options, limits).

    Inputs are ``X`` (2, m, m/s), ``X_goal`` (2), ``p`` (2, N/m, N s/m), and where named
    ``v0`` / ``v_prev`` (the unknowns) and ``B_prev`` (n x n, a Broyden matrix, NaN for
    none). Outputs are named (:data:`CHECK_OUTPUTS`, :data:`SOLVE_OUTPUTS`, ...); read
    them with :func:`named`.

    Attributes
    ----------
    newton : casadi.Function
        The ``fast_newton`` rootfinder ``(v0, par) -> v`` of the scaled residual
        (``par = [X; X_goal; p]``).
    stride : casadi.Function
        ``(v, X, X_goal, p) -> (u, X_next, r, margins, status)``.
    seed : casadi.Function
        ``(X, X_goal, p) -> v0``: the energy-balance seed.
    check_at : casadi.Function
        The checks of a solution whose stride is given, ``(X, X_goal, p, v0, v_newton,
        u_at, X_next_at, r_at, margins_at, map_status_at) ->`` :data:`CHECK_OUTPUTS`.
    check : casadi.Function
        The checks of a solution ``(X, X_goal, p, v0, v_newton) ->`` :data:`CHECK_OUTPUTS`.
    newton_checked : casadi.Function
        Newton from ``v0`` and the checks, ``(X, X_goal, p, v0) ->`` :data:`CHECK_OUTPUTS`.
    polish : casadi.Function or None
        Exact map: the Broyden steps ``(X, X_goal, p, v0, B_prev) ->`` :data:`POLISH_OUTPUTS`.
    from_warm_carry : casadi.Function
        The solve from a start, ``(X, X_goal, p, v0, B_prev) ->`` :data:`CHECK_OUTPUTS` ``+ B``.
    from_warm : casadi.Function
        The same without ``B_prev`` / ``B``.
    solve : casadi.Function
        The cold solve ``(X, X_goal, p) ->`` :data:`SOLVE_OUTPUTS`.
    function : casadi.Function
        ``(X, X_goal, p) -> (u, status)`` (:meth:`Deadbeat.function`).
    warm_carry : casadi.Function
        The whole strategy ``(X, X_goal, p, v_prev, B_prev) ->`` :data:`SOLVE_OUTPUTS`
        ``+ warm, B``.
    warm : casadi.Function
        The same without ``B_prev`` / ``B``.
    warm_function, warm_function_carry : casadi.Function
        ``(X, X_goal, p, v_prev[, B_prev]) -> (u, v, status, warm[, B])``
        (:meth:`Deadbeat.warm_function`).
    traced : casadi.Function
        :attr:`warm_carry` with one more output ``trace``: per attempt (the warm start,
        on the exact map the start from the AAS solution, the seed) the entries
        :data:`TRACE_SLOT` and the ``n`` entries of Newton's start (zero where Newton did
        not run); its outputs packed into one vector (one conversion per call), read by
        name with :meth:`unpack`. Not exported (the VM front end reads it).
    traced_layout : tuple
        ``(name, shape)`` of each packed output of :attr:`traced`, in order.
    build_traced : callable
        ``() -> (traced, traced_layout)`` (built on first use of :attr:`traced`).
    latch_edge : casadi.Function or None
        Models with a latch: ``(X, theta, p) -> L_f`` (m).
    """

    newton: ca.Function
    stride: ca.Function
    seed: ca.Function
    check_at: ca.Function
    check: ca.Function
    newton_checked: ca.Function
    polish: ca.Function | None
    from_warm_carry: ca.Function
    from_warm: ca.Function
    solve: ca.Function
    function: ca.Function
    warm_carry: ca.Function
    warm: ca.Function
    warm_function: ca.Function
    warm_function_carry: ca.Function
    latch_edge: ca.Function | None
    build_traced: Callable[[], tuple] = field(repr=False, compare=False)

    @functools.cached_property
    def _traced(self) -> tuple:
        return self.build_traced()

    @property
    def traced(self) -> ca.Function:
        """See the class' attributes (built on first use: the compiled path never needs it)."""
        return self._traced[0]

    @property
    def traced_layout(self) -> tuple:
        """See the class' attributes."""
        return self._traced[1]

    @property
    def n(self) -> int:
        """Number of unknowns."""
        return self.seed.size1_out(0)

    def unpack(self, packed) -> dict:
        """The outputs of :attr:`traced` by name (numpy arrays of their shapes, column-major)
        from its one packed output."""
        flat = np.asarray(packed, dtype=float).ravel()
        out, at = {}, 0
        for name, shape in self.traced_layout:
            size = shape[0] * shape[1]
            out[name] = flat[at:at + size].reshape(shape, order="F")
            at += size
        return out


def deadbeat_graph(eq: DeadbeatEquations) -> DeadbeatGraph:
    """The :class:`DeadbeatGraph` of ``eq``, built once per model, map, options and limits
    (cached on the model)."""
    key = ("deadbeat", eq.map_kind, options_key(eq.model, eq.map_kind, eq.map_options), eq.limits)
    return eq.model.cached_function(key, lambda: _build(eq))


def aas_equations(eq: DeadbeatEquations) -> DeadbeatEquations:
    """The AAS deadbeat equations of the same model, limits and precision (the exact
    map's helper: its Jacobian starts the Broyden steps, its solution the cold solve)."""
    opts = dict(eq.model.default_approx_options)
    if eq.tolerances.precision != "double":
        opts["precision"] = eq.tolerances.precision
    return DeadbeatEquations(eq.model, "approx", opts, eq.limits, tolerances(opts.get("precision", "double")))


@dataclass(frozen=True)
class _Checks:
    """The stage Functions every solve is made of."""

    newton: ca.Function
    stride: ca.Function
    seed: ca.Function
    check_at: ca.Function
    check: ca.Function
    full: ca.Function
    sy: "_Syms"


@dataclass(frozen=True)
class _Syms:
    """The MX symbols the stage Functions of one build share: a Function called on its own
    input symbols is its output expressions (no call node), so the graphs stay flat."""

    X: Any
    X_goal: Any
    p: Any
    v0: Any
    v: Any
    u: Any
    X_next: Any
    r: Any
    margins: Any
    map_status: Any
    B_prev: Any
    B: Any

    @classmethod
    def make(cls, n: int, n_margins: int) -> "_Syms":
        X, Xg, p, v0, v, Bm = _syms(n, "v0", "v", "B_prev")
        return cls(X=X, X_goal=Xg, p=p, v0=v0, v=v, u=ca.MX.sym("u", 3), X_next=ca.MX.sym("X_next", 2),
                   r=ca.MX.sym("r", n), margins=ca.MX.sym("margins", n_margins), map_status=ca.MX.sym("map_status"),
                   B_prev=Bm, B=ca.MX.sym("B", n, n))

    def at(self) -> list:
        """The inputs of ``check_at``."""
        return [self.X, self.X_goal, self.p, self.v0, self.v, self.u, self.X_next, self.r, self.margins,
                self.map_status]


def _syms(n: int, *extra: str) -> list:
    """MX symbols ``X, X_goal, p`` and, per name in ``extra``, ``v0``-like (n) or ``B`` (n x n)."""
    out = [ca.MX.sym(nm, 2) for nm in _IN]
    for nm in extra:
        out.append(ca.MX.sym(nm, n, n) if nm.startswith("B") else ca.MX.sym(nm, n))
    return out


def _build(eq: DeadbeatEquations) -> DeadbeatGraph:
    n, exact = eq.n, eq.map_kind == "exact"
    name = f"{eq.model.name}_{eq.map_kind}_deadbeat"
    st = _stages(name, eq)
    aas = polish = None
    if exact:
        aas_eq = aas_equations(eq)
        aas = deadbeat_graph(aas_eq)
        polish = _broyden_polish(name, eq, st.stride, aas_eq)
    def chain(traced: bool) -> tuple:
        """The strategy: the solve from a start, the cold solve and the whole (warm) solve."""
        tag = name + ("_traced" if traced else "")
        from_start = (_polish_or_newton(tag, polish, st, traced) if exact else _newton_from(tag, st, traced))
        seeded = _seeded(tag, st, traced)
        cold = _cold(tag, aas.solve, from_start, seeded, n, traced) if aas is not None else None
        if cold is not None and not traced:  # (the exact map's: aas and cold exist)
            X, Xg, p = st.sy.X, st.sy.X_goal, st.sy.p
            solve = ca.Function(f"{name}_solve", [X, Xg, p], cold(X, Xg, p)[:-1], list(_IN), list(SOLVE_OUTPUTS))
        else:
            solve = seeded
        return from_start, solve, _warm(tag, from_start, solve, cold, n, traced)

    from_warm_carry, solve, warm_carry = chain(False)
    return DeadbeatGraph(
        newton=st.newton, stride=st.stride, seed=st.seed, check_at=st.check_at, check=st.check,
        newton_checked=st.full, polish=polish, from_warm_carry=from_warm_carry, solve=solve,
        build_traced=lambda: _packed(chain(True)[2]), latch_edge=_latch_edge_function(eq), warm_carry=warm_carry,
        **_publics(name, st.sy, solve, warm_carry, from_warm_carry),
    )


def _packed(f: ca.Function) -> tuple[ca.Function, tuple]:
    """``f`` with its outputs stacked into one dense vector, and their ``(name, shape)``."""
    ins = [ca.MX.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    outs = f.call(ins)
    layout = tuple((f.name_out(i), (f.size1_out(i), f.size2_out(i))) for i in range(f.n_out()))
    packed = ca.vertcat(*[ca.vec(ca.densify(o)) for o in outs])
    return ca.Function(f"{f.name()}_packed", ins, [packed], list(f.name_in()), ["packed"]), layout


def _stages(name: str, eq: DeadbeatEquations) -> _Checks:
    """The residual's rootfinder, the stride, the seed and the checks."""
    n, tol = eq.n, eq.tolerances
    S = eq.sym()
    X, Xg, p = S.sym("X", 2), S.sym("X_goal", 2), S.sym("p", 2)
    v = S.sym("v", n)
    par = ca.vertcat(X, Xg, p)
    st = eq.stride(v, X, Xg, p)
    res_fn = ca.Function("deadbeat_residual", [v, par], [st["r"]], ["v", "par"], ["r"])
    newton_opts = {"abstol": tol.newton_abstol, "abstolStep": tol.newton_step_tol, "max_iter": NEWTON_MAX_ITER,
                   "error_on_fail": False}
    if eq.map_kind == "exact":  # the Jacobian from the map's forward tangents
        st_j = eq.stride_jacobian(v, X, Xg, p)
        newton_opts["jacobian_function"] = ca.Function("deadbeat_residual_jacobian", [v, par],
                                                       [st_j["J"], st_j["r"]], ["v", "par"], ["J", "r"])
    rf = ca.rootfinder(f"{eq.model.name}_{eq.map_kind}_deadbeat_newton", "fast_newton", res_fn, newton_opts)
    stride_fn = ca.Function("deadbeat_stride", [v, X, Xg, p], [st[k] for k in STRIDE_OUTPUTS],
                            ["v", "X", "X_goal", "p"], list(STRIDE_OUTPUTS))
    seed_fn = ca.Function("deadbeat_seed", [X, Xg, p], [eq.seed(X, Xg, p)], list(_IN), ["v0"])
    sy = _Syms.make(n, stride_fn.size1_out(3))
    check_at, check, full = _check_functions(name, eq, rf, stride_fn, sy)
    return _Checks(newton=rf, stride=stride_fn, seed=seed_fn, check_at=check_at, check=check, full=full, sy=sy)


def _check_functions(name: str, eq: DeadbeatEquations, rf: ca.Function, stride_fn: ca.Function, sy: _Syms) -> tuple:
    """``check_at``, ``check`` and ``full`` (Newton from ``v0``, then the checks); the
    checks in order, the first failing one wins (:class:`DeadbeatStatus`)."""
    n, tol = eq.n, eq.tolerances
    Xm, Xgm, pm, v0, vs = sy.X, sy.X_goal, sy.p, sy.v0, sy.v  # vs: Newton's result from v0
    # the stride at vs (inputs of `check_at`: the warm polish has evaluated it already)
    X_next, r, margins = sy.X_next, sy.r, sy.margins
    err = ca.norm_2(X_next - Xgm) / ca.norm_2(Xgm)
    t_err = ca.fabs(r[2]) if n == 3 else ca.MX(0)
    inputs_ok = ca.logic_and(
        ca.logic_and(ca.logic_and(pm[0] > 0, pm[1] >= 0), ca.logic_and(Xm[0] > 0, Xgm[0] > 0)),
        finite_all(ca.vertcat(Xm, Xgm, pm, v0)),
    )
    min_margin = ca.mmin(margins)
    checks = [
        (inputs_ok, DeadbeatStatus.INVALID_INPUT),
        (finite_all(ca.vertcat(vs, sy.u, X_next)), DeadbeatStatus.NOT_FINITE),
        (sy.map_status == 0, DeadbeatStatus.MAP_FAILED),
        (ca.logic_and(err <= eq.tolerances.deadbeat_tolerance[eq.map_kind], t_err <= tol.t_tolerance),
         DeadbeatStatus.RESIDUAL),
        (min_margin >= -tol.limit_slack, DeadbeatStatus.LIMITS),
    ]
    status = 0
    for ok, code in reversed(checks):
        status = ca.if_else(ok, status, int(code))
    at = sy.at()
    check_at = ca.Function(
        f"{name}_check_at", at, [vs, sy.u, X_next, err, t_err, min_margin, sy.map_status, status],
        ["X", "X_goal", "p", "v0", "v_newton", "u_at", "X_next_at", "r_at", "margins_at", "map_status_at"],
        list(CHECK_OUTPUTS),
    )
    check = ca.Function(
        f"{name}_check", [Xm, Xgm, pm, v0, vs], check_at(Xm, Xgm, pm, v0, vs, *stride_fn(vs, Xm, Xgm, pm)),
        ["X", "X_goal", "p", "v0", "v_newton"], list(CHECK_OUTPUTS),
    )
    full = ca.Function(
        f"{name}_from", [Xm, Xgm, pm, v0], check(Xm, Xgm, pm, v0, rf(v0, ca.vertcat(Xm, Xgm, pm))),
        ["X", "X_goal", "p", "v0"], list(CHECK_OUTPUTS),
    )
    return check_at, check, full


def _slot(ran, steps, start, n: int):
    """One attempt's ``trace`` entries: :data:`TRACE_SLOT`, then Newton's start (zeros
    when Newton did not run)."""
    return ca.vertcat(ran, steps, start if start is not None else ca.MX.zeros(n))


def _newton_from(name: str, st: _Checks, traced: bool) -> ca.Function:
    """The AAS map's solve from a start: Newton and the checks, ``B`` NaN (no Broyden
    matrix), ``(X, X_goal, p, v0, B_prev) -> checks + B [+ trace]``."""
    sy, n = st.sy, st.seed.size1_out(0)
    X, Xg, p, v0, Bm = sy.X, sy.X_goal, sy.p, sy.v0, sy.B_prev
    outs = list(st.full(X, Xg, p, v0)) + [ca.MX.nan(n, n)]
    if traced:
        outs.append(_slot(1, 0, v0, n))
    return ca.Function(f"{name}_from_warm", [X, Xg, p, v0, Bm], outs, list(_IN) + ["v0", "B_prev"],
                       list(CHECK_OUTPUTS) + ["B"] + (["trace"] if traced else []))


def _polish_or_newton(name: str, polish: ca.Function, st: _Checks, traced: bool) -> ca.Function:
    """The exact map's solve from a start, ``(X, X_goal, p, v0, B_prev) -> checks + B [+
    trace]``: the Broyden steps (:func:`_broyden_polish`), checked where they end when they
    converged, else Newton from their best step (the checks report ``v0`` as the start;
    no Broyden matrix to carry on)."""
    n = st.seed.size1_out(0)
    sy = st.sy
    Xm, Xgm, pm, v0, vs, Bm = sy.X, sy.X_goal, sy.p, sy.v0, sy.v, sy.B_prev
    at = sy.at()
    Bs, steps = sy.B, ca.MX.sym("steps")
    pol = named(polish, polish(Xm, Xgm, pm, v0, Bm))
    done = pol["done"]
    kept_out = list(st.check_at(*at)) + [Bs]
    newton_out = list(st.check(Xm, Xgm, pm, v0, st.newton(vs, ca.vertcat(Xm, Xgm, pm)))) + [ca.MX.nan(n, n)]
    ins, args = at + [Bs], [pol["B"]]
    if traced:
        kept_out.append(_slot(0, steps, None, n))
        newton_out.append(_slot(1, steps, vs, n))
        ins, args = ins + [steps], args + [pol["steps"]]
    kept = ca.Function(f"{name}_polished", ins, kept_out)
    newton = ca.Function(f"{name}_newton_from", ins, newton_out)
    stride_at = [pol[k] for k in ("u", "X_next", "r", "margins", "map_status")]
    choice = ca.Function.conditional(f"{name}_polish_or_newton", [kept], newton)(
        ca.if_else(done, 0, 1), Xm, Xgm, pm, v0, ca.if_else(done, pol["v"], pol["v_best"]), *stride_at, *args)
    return ca.Function(f"{name}_from_warm", [Xm, Xgm, pm, v0, Bm], choice, list(_IN) + ["v0", "B_prev"],
                       list(CHECK_OUTPUTS) + ["B"] + (["trace"] if traced else []))


def _seeded(name: str, st: _Checks, traced: bool) -> ca.Function:
    """Newton from the energy seed, ``(X, X_goal, p) ->`` :data:`SOLVE_OUTPUTS` ``[+ trace]``."""
    n = st.seed.size1_out(0)
    X, Xg, p = st.sy.X, st.sy.X_goal, st.sy.p
    v_seed = st.seed(X, Xg, p)
    outs = [v_seed] + list(st.full(X, Xg, p, v_seed))
    if traced:
        outs.append(_slot(1, 0, v_seed, n))
    return ca.Function(f"{name}_solve_seed", [X, Xg, p], outs, list(_IN),
                       list(SOLVE_OUTPUTS) + (["trace"] if traced else []))


def _cold(name: str, aas_solve: ca.Function, from_warm: ca.Function, seeded: ca.Function, n: int,
          traced: bool) -> ca.Function:
    """The exact map's solve without a previous stride, ``(X, X_goal, p) ->`` :data:`SOLVE_OUTPUTS`
    ``+ B [+ trace]``: the solve from a start (``from_warm``) from the AAS deadbeat's
    solution, and, when the AAS solve fails or that solve fails a check, ``seeded`` (Newton
    from the energy seed; ``B`` NaN), by :func:`_attempt_or_fallback`."""
    X, Xg, p, va = _syms(n, "v_aas")
    a = named(aas_solve, aas_solve(X, Xg, p))
    nan_B = ca.MX.nan(n, n)
    from_aas = ca.Function(f"{name}_from_aas", [X, Xg, p, va], [va] + list(from_warm(X, Xg, p, va, nan_B)))
    s = list(seeded(X, Xg, p))
    seed = ca.Function(f"{name}_seed_solve", [X, Xg, p], s[:len(SOLVE_OUTPUTS)] + [nan_B] + s[len(SOLVE_OUTPUTS):])
    outs, _ = _attempt_or_fallback(f"{name}_aas", from_aas, [X, Xg, p, a["v"]],
                                   ca.logic_and(a["status"] == 0, finite_all(a["v"])),
                                   SOLVE_OUTPUTS.index("status"), X, Xg, p, seed, traced)
    return ca.Function(f"{name}_cold", [X, Xg, p], outs, list(_IN),
                       list(SOLVE_OUTPUTS) + ["B"] + (["trace"] if traced else []))


def _warm(name: str, full: ca.Function, solve: ca.Function, cold_carry: ca.Function | None, n: int,
          traced: bool) -> ca.Function:
    """``(X, X_goal, p, v_prev, B_prev) ->`` :data:`SOLVE_OUTPUTS` ``+ warm, B [+ trace]``:
    the solve from ``v_prev`` (``full``, the previous stride's unknowns and Broyden matrix)
    when ``v_prev`` is finite, and the solve without it when it is not or when the
    warm-started solve fails any check (``status != 0``), by :func:`_attempt_or_fallback`.
    ``warm`` is 1 when the warm-started result is used; ``B`` is NaN when neither the warm
    start nor ``cold_carry`` (the cold solve's outputs and ``B``; else ``solve`` and ``B``
    NaN) gave one."""
    X, Xg, p, vp, Bp = ins = _syms(n, "v_prev", "B_prev")
    k = len(SOLVE_OUTPUTS)
    try_warm = ca.Function(f"{name}_try_warm", ins, [vp] + list(full(*ins)))
    if cold_carry is None:
        s = list(solve(X, Xg, p))
        cold_carry = ca.Function(f"{name}_cold_solve", [X, Xg, p], s[:k] + [ca.MX.nan(n, n)] + s[k:])
    outs, use_warm = _attempt_or_fallback(f"{name}_warm", try_warm, ins, finite_all(vp),
                                          SOLVE_OUTPUTS.index("status"), X, Xg, p, cold_carry, traced)
    res = outs[:k] + [use_warm] + outs[k:]
    return ca.Function(f"{name}_solve_warm_carry", ins, res, list(_IN) + ["v_prev", "B_prev"],
                       list(SOLVE_OUTPUTS) + ["warm", "B"] + (["trace"] if traced else []))


def _publics(name: str, sy: _Syms, solve: ca.Function, warm_carry: ca.Function,
             from_warm_carry: ca.Function) -> dict:
    """The exported interfaces and the variants without a carried Broyden matrix."""
    n = sy.v0.numel()
    Xm, Xgm, pm, v0, Bm = sy.X, sy.X_goal, sy.p, sy.v0, sy.B_prev
    out = named(solve, solve(Xm, Xgm, pm))
    function = ca.Function(name, [Xm, Xgm, pm], [out["u"], out["status"]], list(_IN), ["u", "status"])
    nan_B = ca.MX.nan(n, n)
    # without a carried Broyden matrix (the C export's interface): B_prev NaN
    warm_names = list(warm_carry.name_out())[:-1]
    warm = ca.Function(f"{name}_solve_warm", [Xm, Xgm, pm, v0], warm_carry(Xm, Xgm, pm, v0, nan_B)[:-1],
                       list(_IN) + ["v_prev"], warm_names)
    from_warm = ca.Function(f"{name}_from_warm_nocarry", [Xm, Xgm, pm, v0],
                            from_warm_carry(Xm, Xgm, pm, v0, nan_B)[:-1], list(_IN) + ["v0"], list(CHECK_OUTPUTS))
    wc = named(warm_carry, warm_carry(Xm, Xgm, pm, v0, Bm))
    warm_function_carry = ca.Function(
        f"{name}_warm_carry", [Xm, Xgm, pm, v0, Bm], [wc[k] for k in ("u", "v", "status", "warm", "B")],
        list(_IN) + ["v_prev", "B_prev"], ["u", "v", "status", "warm", "B"])
    w = named(warm, warm(Xm, Xgm, pm, v0))
    warm_function = ca.Function(
        f"{name}_warm", [Xm, Xgm, pm, v0], [w[k] for k in ("u", "v", "status", "warm")],
        list(_IN) + ["v_prev"], ["u", "v", "status", "warm"])
    return dict(function=function, warm=warm, from_warm=from_warm, warm_function=warm_function,
                warm_function_carry=warm_function_carry)


def _latch_edge_function(eq: DeadbeatEquations) -> ca.Function | None:
    if not eq.model.has_latch:
        return None
    S = eq.sym()
    X, th, p = S.sym("X", 2), S.sym("theta"), S.sym("p", 2)
    return ca.Function("latch_edge", [X, th, p], [eq.latch_edge(X, th, p)], ["X", "theta", "p"], ["L_f"])


def _broyden_polish(name: str, eq: DeadbeatEquations, stride_fn: ca.Function,
                    aas: DeadbeatEquations) -> ca.Function:
    """``(X, X_goal, p, v0, B_prev) ->`` :data:`POLISH_OUTPUTS`: the warm start's solve on
    the exact map without its Jacobian.

    The stride at ``v0``; while its largest scaled residual entry is above
    :data:`POLISH_ABSTOL` (or the map failed), up to :data:`BROYDEN_STEPS` Broyden
    steps ``v += -B^-1 r``, each followed by the stride at the new ``v`` and Broyden's
    update in scaled unknowns ``B += (dr - B s) (W s)' / (s' W s)``
    (:func:`broyden_weights`: ``W`` equilibrates the columns of the starting ``B``).
    ``B`` starts as ``B_prev``, the previous stride's final ``B`` (once a run settles, the
    Jacobian hardly changes from one stride to the next), or, when that is not finite, as
    the Jacobian of the AAS map's residual at ``v0`` (the same unknowns and equations:
    within 10-35 % of the exact one, which the updates correct along the steps). ``done``
    is 1 when the residual met the tolerance, and the stride outputs are those at the
    returned ``v`` (the checks need no further map evaluation). ``steps`` counts the
    Broyden steps (linear solves); ``v_best`` is the iterate with the smallest residual
    (where Newton starts when the steps do not converge); ``B`` the last matrix (the next
    stride's ``B_prev``). Steps after convergence are ``Function.conditional`` branches
    that are not evaluated (VM and generated C)."""
    n, tol = eq.n, eq.tolerances
    Sv, Sx, Sg, Sp = (ca.SX.sym(nm, k) for nm, k in (("v", n), ("X", 2), ("X_goal", 2), ("p", 2)))
    r_aas = aas.stride(Sv, Sx, Sg, Sp)["r"]
    jac_aas = ca.Function(f"{name}_aas_jacobian", [Sv, Sx, Sg, Sp], [ca.jacobian(r_aas, Sv)],
                          ["v", "X", "X_goal", "p"], ["J"])
    X, Xg, p, v0, B_prev = _syms(n, "v0", "B_prev")
    size = _residual_size
    maybe = _broyden_step(name, (X, Xg, p), n, stride_fn, tol)
    u0, Xn0, r0, mg0, st0 = stride_fn(v0, X, Xg, p)
    done0 = size(r0, st0) <= tol.polish_abstol
    # the previous stride's Broyden matrix when there is one, else the AAS Jacobian
    # (a short-circuit if_else: evaluated only when needed)
    B0 = ca.if_else(finite_all(ca.vec(B_prev)), B_prev, jac_aas(v0, X, Xg, p), True)
    w0 = broyden_weights(B0, tol.tiny)
    cur = [v0, B0, r0, u0, Xn0, mg0, st0, done0, ca.MX(0), v0, size(r0, st0)]
    for _ in range(BROYDEN_STEPS):
        cur = list(maybe(cur[7], X, Xg, p, w0, *cur))
    v_out, B_out, r_out, u_out, Xn_out, mg_out, st_out, done_out, steps_out, vb_out, _rb = cur
    return ca.Function(
        f"{name}_polish", [X, Xg, p, v0, B_prev],
        [v_out, u_out, Xn_out, r_out, mg_out, st_out, done_out, steps_out, vb_out, B_out],
        ["X", "X_goal", "p", "v0", "B_prev"], list(POLISH_OUTPUTS),
    )


def _residual_size(r, status):
    """The largest residual entry, inf where the map failed."""
    return ca.if_else(ca.logic_and(status == 0, finite_all(r)), ca.norm_inf(r), math.inf)


def _broyden_step(name: str, par: tuple, n: int, stride_fn: ca.Function, tol) -> ca.Function:
    """One Broyden step as a conditional: skipped (identity) once done; ``w``: the weights
    of the unknowns in Broyden's update (see :data:`BROYDEN_SCALE_MIN`)."""
    X, Xg, p = par
    nm = stride_fn.size1_out(3)
    v, B, r, w = ca.MX.sym("v", n), ca.MX.sym("B", n, n), ca.MX.sym("r", n), ca.MX.sym("w", n)
    u, Xn, mg, st = ca.MX.sym("u", 3), ca.MX.sym("X_next", 2), ca.MX.sym("margins", nm), ca.MX.sym("status")
    done, steps = ca.MX.sym("done"), ca.MX.sym("steps")
    v_best, r_best = ca.MX.sym("v_best", n), ca.MX.sym("r_best")
    state = [v, B, r, u, Xn, mg, st, done, steps, v_best, r_best]
    step = -ca.solve(B, r)
    v1 = v + step
    u1, Xn1, r1, mg1, st1 = stride_fn(v1, X, Xg, p)
    ws = w * step
    B1 = B + ca.mtimes(r1 - r - ca.mtimes(B, step), ws.T) / ca.fmax(ca.dot(step, ws), tol.tiny)
    size1 = _residual_size(r1, st1)
    better = size1 < r_best
    take = ca.Function(f"{name}_broyden_step", [X, Xg, p, w] + state,
                       [v1, B1, r1, u1, Xn1, mg1, st1, _residual_size(r1, st1) <= tol.polish_abstol, steps + 1,
                        ca.if_else(better, v1, v_best), ca.if_else(better, size1, r_best)])
    skip = ca.Function(f"{name}_broyden_done", [X, Xg, p, w] + state, state)
    return ca.Function.conditional(f"{name}_broyden_maybe", [take], skip)


def _attempt_or_fallback(name: str, attempt: ca.Function, args: list, usable, status_index: int,
                         X, Xg, p, fallback: ca.Function, traced: bool = False) -> tuple[list, Any]:
    """``attempt(*args)`` when ``usable``, kept when its output ``status_index`` (a
    :class:`DeadbeatStatus`) is 0, else ``fallback(X, X_goal, p)`` (the same outputs); returns
    ``(outputs, kept)``. Both choices are ``Function.conditional`` branches: only the
    branches taken are evaluated (in the VM and in generated C). An unusable start gives a
    failed placeholder (NaN, status ``INVALID_INPUT``), never used.

    ``traced``: the last output of ``attempt`` is its trace slot, the last of ``fallback``
    its trace; the last output returned is the attempt's slot (zeros when it did not run)
    over the fallback's trace (zeros when it did not run)."""
    ins = [ca.MX.sym(attempt.name_in(i), attempt.sparsity_in(i)) for i in range(attempt.n_in())]
    skip = [ca.MX.nan(attempt.size1_out(i), attempt.size2_out(i)) for i in range(attempt.n_out())]
    skip[status_index] = ca.MX(int(DeadbeatStatus.INVALID_INPUT))
    first = ca.Function.conditional(f"{name}_first", [ca.Function(f"{name}_skip", ins, skip)], attempt)(usable, *args)
    kept = first[status_index] == 0
    Xs, Xgs, ps = _syms(0)
    W = [ca.MX.sym(f"w{i}", attempt.sparsity_out(i)) for i in range(attempt.n_out())]
    kept_outs = W
    if traced:
        kept_outs = W[:-1] + [ca.MX.zeros(fallback.sparsity_out(fallback.n_out() - 1))]
    keep = ca.Function(f"{name}_keep", [Xs, Xgs, ps] + W, kept_outs)
    other = ca.Function(f"{name}_fallback", [Xs, Xgs, ps] + W, list(fallback(Xs, Xgs, ps)))
    outs = list(ca.Function.conditional(f"{name}_second", [keep], other)(ca.if_else(kept, 0, 1), X, Xg, p, *first))
    if traced:
        slot = ca.if_else(usable, first[-1], ca.MX.zeros(first[-1].sparsity()))
        outs[-1] = ca.vertcat(slot, outs[-1])
    return outs, kept


def broyden_weights(B, tiny: float = DOUBLE.tiny):
    """The weights ``1 / c_j**2`` of the unknowns in the Broyden update (symbolic, any
    square ``B``): ``c_j`` is the norm of column ``j`` of ``B`` over the largest column
    norm, at least :data:`BROYDEN_SCALE_MIN` (all equal when ``B`` is zero)."""
    n = B.shape[1]
    c = ca.vertcat(*[ca.norm_2(B[:, j]) for j in range(n)])
    c = ca.fmax(c / ca.fmax(ca.mmax(c), tiny), BROYDEN_SCALE_MIN)
    return 1 / c**2

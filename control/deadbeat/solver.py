"""Deadbeat control by inverting a return map (thesis eq. 3.1, 3.9, 3.18).

``Deadbeat(model, map="approx" | "exact")`` finds the control ``u`` with
``map(X, u, p) = X_goal`` for one stride:

* **Slip** — unknowns ``theta_td`` and one signed leg command ``s`` (m), see
  :mod:`slipcas.control.deadbeat.energy`: ``s >= 0`` shortens the touchdown length
  (inject energy), ``s < 0`` latches the leg shorter than the force-liftoff length of
  the same map (remove energy). One of ``rho_td``, ``rho_lo`` is always ``rho0``; the
  branch is the sign of ``s`` at the solution, and the map is continuous in ``s``
  through 0, so there is no switching to chatter.
* **TdSlip** — unknowns ``theta_td``, ``tau0``, ``t_f`` with the third equation
  ``t_f = t_lo`` (the torque ramp ends at liftoff), all solved together.

The square system is a CasADi ``fast_newton`` rootfinder, seeded by the energy balance
((3.10)-(3.12), (3.19)-(3.22)) at the symmetric-stride angle; it can be code-generated
(:meth:`Deadbeat.function`). On the exact map the solve first takes Broyden steps from
the AAS deadbeat's solution (no Jacobian of the exact map; Newton from the best step when
they do not converge) and starts from the energy seed only when that fails; a warm start
(:meth:`Deadbeat.warm_function`) takes them from the previous stride's unknowns. When
Newton fails or the solution breaks the :class:`DeadbeatLimits`, a small Ipopt NLP
minimises the apex error subject to the limits, then Newton polishes its solution; if
the goal is still not reached to tolerance, :class:`InfeasibleGoal` is raised with the closest reachable apex.
"""
from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from slipcas.backends.inline import inline_call
from slipcas.control.deadbeat.energy import apex_energy, neutral_angle_guess
from slipcas.control.deadbeat.limits import DeadbeatLimits
from slipcas.errors import SlipcasError
from slipcas.maps.exact import TANGENT_OUTPUTS
from slipcas.maps.outputs import MAP_OUTPUTS, output_index
from slipcas.models.base import HopperModel, as_vector, options_key
from slipcas.precision import DOUBLE, tolerances
from slipcas.vocabulary import check_compiled, check_kind, renamed_argument

__all__ = ["Deadbeat", "DeadbeatLimits", "DeadbeatResult", "DeadbeatStatus", "InfeasibleGoal", "warm_guess"]

#: Newton settings (on the residual scaled by ``|X_goal|``)
NEWTON_ABSTOL = DOUBLE.newton_abstol  # (single precision: slipcas.precision.SINGLE)
NEWTON_MAX_ITER = 30
#: Newton also stops after a step below this (max over the unknowns, in their units: rad,
#: m, N m, s): convergence is quadratic, so the iterate after such a step is accurate to
#: about its square, and the Jacobian evaluation that would only confirm it is skipped
#: (the checks of :meth:`Deadbeat.function` still evaluate the map there and require
#: :data:`TOLERANCE`)
NEWTON_STEP_TOL = DOUBLE.newton_step_tol
#: accepted relative apex error ``|X_next - X_goal| / |X_goal|`` per map
TOLERANCE = dict(DOUBLE.deadbeat_tolerance)
#: warm-started solves of the exact map (:meth:`Deadbeat.warm_function`): Broyden steps
#: from the previous stride's unknowns, starting from the previous stride's Broyden
#: matrix when it is carried (``jacobian`` of :meth:`Deadbeat.solve`), else from the
#: Jacobian of the AAS map's residual (a few microseconds, where the exact map's costs
#: three of its residuals even from its forward tangents), at most this many, until the
#: largest scaled residual entry is at most ``POLISH_ABSTOL``;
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
#: the seed's second touchdown angle (minus half the first sweep) is kept above this (rad)
SEED_ANGLE_MIN = -1.2
#: scale of the fallback NLP's cost (squared relative apex error), so that Ipopt's default
#: tolerances resolve apex errors of about 1e-6
NLP_COST_SCALE = 1e4


class DeadbeatStatus(enum.IntEnum):
    """``status`` output of :meth:`Deadbeat.function` (first failing check wins)."""

    OK = 0
    INVALID_INPUT = 1  # non-finite input, k <= 0, d < 0, z <= 0 or z_goal <= 0
    NOT_FINITE = 2  # the solve produced NaN/Inf
    MAP_FAILED = 3  # the map's own status is non-zero at the solution
    RESIDUAL = 4  # Newton diverged or stopped above tolerance
    LIMITS = 5  # the solution violates the DeadbeatLimits


class InfeasibleGoal(SlipcasError, ValueError):
    """The goal apex is not reachable in one stride within the limits.

    A ``ValueError`` because the ``X_goal`` argument is outside the reachable set
    (callers that handle bad arguments handle this too; catch ``InfeasibleGoal`` to
    handle only this case).

    Attributes
    ----------
    X_goal : numpy.ndarray
        The requested apex ``[z, ydot]`` (m, m/s).
    closest_X : numpy.ndarray or None
        The closest apex the limits allow (the NLP's optimum), or None if no stride
        could be completed at all.
    closest_u : numpy.ndarray or None
        Its control.
    error : float
        Relative apex error ``|closest_X - X_goal| / |X_goal|`` (inf without a stride).
    reason : str
        Why (the Newton status and the NLP outcome).
    """

    def __init__(self, reason: str, X_goal, closest_X=None, closest_u=None, error: float = math.inf):
        self.reason = reason
        self.X_goal = np.asarray(X_goal, dtype=float)
        self.closest_X = None if closest_X is None else np.asarray(closest_X, dtype=float)
        self.closest_u = None if closest_u is None else np.asarray(closest_u, dtype=float)
        self.error = float(error)
        where = "" if closest_X is None else (
            f"; closest reachable apex z={self.closest_X[0]:.6g} m, ydot={self.closest_X[1]:.6g} m/s "
            f"(relative error {self.error:.3g})"
        )
        super().__init__(
            f"goal z={self.X_goal[0]:.6g} m, ydot={self.X_goal[1]:.6g} m/s is not reachable: {reason}{where}"
        )


@dataclass
class DeadbeatResult:
    """Outcome of :meth:`Deadbeat.solve` (SI units).

    Attributes
    ----------
    u : numpy.ndarray (3,)
        The control (see ``model.control_names``).
    X_reached : numpy.ndarray (2,)
        The chosen map's next apex under ``u``.
    residual : float
        ``|X_reached - X_goal| / |X_goal|``.
    method : str
        ``"newton"`` (square solve from the energy seed) or ``"nlp"`` (Ipopt fallback,
        then Newton polish).
    branch : str
        ``"inject"`` or ``"remove"``: SLIP, the sign of the leg command (``rho_td <
        rho0`` or ``rho_lo < L_f``); TD-SLIP, the sign of ``tau0``.
    iterations : int or None
        Iterations (linear solves) of the final solve: Newton's, or the Broyden steps of
        a warm start on the exact map (None when the compiled path ran, which does not
        report them).
    command : numpy.ndarray
        The unknowns solved for: SLIP ``[theta_td, s]``, TD-SLIP ``[theta_td, tau0, t_f]``
        (pass it as ``previous`` of the next stride's :meth:`Deadbeat.solve` to warm-start).
    warm : bool
        The solve started from ``previous`` (the warm start) and was kept; False when it
        started from the energy seed.
    newton_iterations : int or None
        Iterations (linear solves: Newton's, and the warm start's Broyden steps on the
        exact map) of every solve of this call (a failed warm start plus the seeded
        solve; None on the compiled path).
    jacobians : int or None
        Jacobian evaluations of the inverted map in every solve of this call (the costly
        part of a Newton iteration; the warm start's Broyden steps on the exact map need
        none); None on the compiled path.
    broyden_matrix : numpy.ndarray (n, n) or None
        Exact map, solved by Broyden steps (the warm start, or the cold solve from the AAS
        deadbeat's solution): the Broyden matrix at the end of its steps (an estimate of
        the residual's Jacobian at ``command``). Pass it as ``jacobian`` of the next
        stride's :meth:`Deadbeat.solve` with ``previous=command``: its steps then start
        from it instead of the AAS map's Jacobian. None otherwise (Newton's solves).
    """

    u: np.ndarray
    X_reached: np.ndarray
    residual: float
    method: str
    branch: str
    iterations: int | None
    command: np.ndarray
    warm: bool = False
    newton_iterations: int | None = None
    jacobians: int | None = None
    broyden_matrix: np.ndarray | None = None


class Deadbeat:
    """One-stride deadbeat controller of ``model`` by inverting one of its maps.

    Parameters
    ----------
    model : HopperModel
        A :class:`~slipcas.Slip` or :class:`~slipcas.TdSlip`.
    map : {"approx", "exact"}
        Invert ``model.approx_map(**map_options)`` or ``model.exact_map(**map_options)``.
    limits : DeadbeatLimits, optional
        Actuator limits (defaults per model, see :class:`DeadbeatLimits`).
    compiled : True, False or "auto"
        Evaluate the Newton solve through C code (:class:`slipcas.backends.compiled.NativeFunction`,
        compiled once and cached on disk) instead of the CasADi VM. Default False;
        ``"auto"``: C for the AAS map, and for the exact map when it is already in the
        disk cache (:func:`slipcas.backends.compiled.use_native`).
    fallback : bool
        Run the Ipopt fallback when Newton fails (default True); without it a failed
        Newton raises :class:`InfeasibleGoal` at once (used for fast table builds).
    map_options : dict, optional
        Options of the map (AAS options, or ``steps`` for the exact map; see
        :meth:`HopperModel.map_options`).
    **options
        Deprecated spelling of ``map_options`` (one release, with a ``DeprecationWarning``).

    Examples
    --------
    >>> from slipcas import Slip
    >>> from slipcas.control import Deadbeat
    >>> db = Deadbeat(Slip(), map="approx")
    >>> u = db([1.5, 2.0], [1.55, 2.1], [1200.0, 8.0])   # doctest: +SKIP
    """

    def __init__(self, model, map: str = "approx", limits: DeadbeatLimits | None = None,
                 compiled: bool | str = False, fallback: bool = True, map_options: dict | None = None,
                 **options: Any):
        check_kind(map, "map")
        check_compiled(compiled)
        if options:
            renamed_argument("Deadbeat", "**options", "map_options")
            map_options = {**(map_options or {}), **options}
        map_options = dict(map_options or {})
        if not isinstance(model, HopperModel):
            raise ValueError(f"model must be a HopperModel (e.g. Slip or TdSlip), got {model!r}")
        if limits is not None and not isinstance(limits, DeadbeatLimits):
            raise ValueError(f"limits must be a DeadbeatLimits, got {limits!r}")
        self.model = model
        self.map_kind = map
        self.map_options = dict(map_options)
        self.limits = (limits or DeadbeatLimits()).resolved(model)
        # the exact map without its energy integrals: the solve needs neither (same values, cheaper)
        self.map_fn = (model.approx_map(**map_options) if map == "approx"
                       else model.exact_map(**map_options, energy=False))
        #: the tolerances of the arithmetic the solve is built for (map option ``precision``)
        self.tolerances = tolerances(self.map_options.get("precision", "double"))
        self.tol = self.tolerances.deadbeat_tolerance[map]
        self.compiled = compiled
        self.fallback = bool(fallback)
        self.n = len(model.deadbeat_unknowns)
        self._native = None
        self._nlp = None
        self._partials = None  # the residual's partial derivatives (_residual_partials)
        self._aas_db = None  # the exact map's AAS helper (_aas)
        key = ("deadbeat", map, options_key(model, map, self.map_options), self.limits)
        self._fns = model.cached_function(key, self._build)

    # ------------------------------------------------------------------ symbolic
    def _sym(self):
        return ca.SX if self.map_kind == "approx" else ca.MX

    def _latch_edge(self, X, theta, p):
        """Force-liftoff leg length (m) of the chosen map with the latch unused."""
        m = self.model
        if self.map_kind == "approx":
            return _approx_latch_edge(m, self.map_fn, self.map_options)(X, theta, p)
        out = inline_call(self.map_fn, [X, m.passive_controls(theta, math.pi * ca.sqrt(m.m / p[0])), p])
        return ca.fmin(out[output_index("x_lo")][2], m.rho0)

    def _controls(self, v, X, p):
        m = self.model
        return m.deadbeat_controls(v, lambda theta: self._latch_edge(X, theta, p))

    def _stride(self, v, X, Xg, p, u=None, out=None):
        """Controls, map outputs, scaled residual and limit margins of unknowns ``v``
        (the controls ``u`` and the map's outputs ``out`` by name, when given, are used
        instead of being computed)."""
        m, L = self.model, self.limits
        u = self._controls(v, X, p) if u is None else u
        out = dict(zip(MAP_OUTPUTS, inline_call(self.map_fn, [X, u, p]))) if out is None else out
        X_next, t_lo, x_b, status = out["X_next"], out["t_lo"], out["x_b"], out["status"]
        scale = ca.norm_2(Xg)
        r = (X_next - Xg) / scale
        margins = [v[0] - L.theta_min, L.theta_max - v[0], x_b[2] - L.rho_min]
        extra, r_t = m.deadbeat_margins(v, u, t_lo, x_b, L)
        margins += list(extra)
        if r_t is not None:
            r = ca.vertcat(r, r_t)
        return dict(u=u, X_next=X_next, r=r, r_t=r_t, margins=ca.vertcat(*margins), status=status,
                    t_lo=t_lo, x_lo=out["x_lo"], x_td=out["x_td"])

    def _stride_jacobian(self, v, X, Xg, p):
        """:meth:`_stride` of the exact map with ``J = dr/dv``, from one evaluation of the
        map's forward tangents along ``du/dv`` (:meth:`~slipcas.models.base.HopperModel.exact_tangent`:
        about 3 map evaluations for TD-SLIP's three unknowns, where CasADi's AD of the
        residual costs 5), chained with the residual's partial derivatives."""
        n = self.n
        u = self._controls(v, X, p)
        U_v = ca.densify(ca.jacobian(u, v))  # 3 x n
        tan = self.model.exact_tangent(n, **self.map_options, energy=False)
        res = dict(zip(tan.name_out(), inline_call(tan, [X, u, p, ca.MX.zeros(2, n), U_v, ca.MX.zeros(2, n)])))
        out = {name: res[name] for name in MAP_OUTPUTS}
        st = self._stride(v, X, Xg, p, u=u, out=out)
        # dr/dv = r_v + r_u U_v + sum over the map's outputs of r_out d(out)/dv
        partial = self._residual_partials()
        names = list(TANGENT_OUTPUTS)
        parts = partial(v, u, X, Xg, p, *[out[name] for name in names], out["status"])
        J = parts[0] + ca.mtimes(parts[1], U_v)
        for P, name in zip(parts[2:], names):
            J = J + ca.mtimes(P, res["d" + name])
        st["J"] = J
        return st

    def _residual_partials(self) -> ca.Function:
        """``(v, u, X, X_goal, p, <map outputs>) -> (r_v, r_u, r_<output>...)``: the partial
        derivatives of :meth:`_stride`'s residual, the map's outputs held (vectorised)."""
        if self._partials is None:
            n = self.n
            v, u = ca.MX.sym("v", n), ca.MX.sym("u", 3)
            X, Xg, p = ca.MX.sym("X", 2), ca.MX.sym("X_goal", 2), ca.MX.sym("p", 2)
            f = self.map_fn
            outs = {name: ca.MX.sym(name, f.sparsity_out(name)) for name in TANGENT_OUTPUTS + ("status",)}
            full = dict(outs, valid=ca.MX(1))
            r = self._stride(v, X, Xg, p, u=u, out=full)["r"]
            jac = [ca.densify(ca.jacobian(r, v)), ca.densify(ca.jacobian(r, u))]
            jac += [ca.densify(ca.jacobian(r, ca.vec(outs[name]))) for name in TANGENT_OUTPUTS]
            self._partials = ca.Function("deadbeat_residual_partials",
                                         [v, u, X, Xg, p] + [outs[name] for name in TANGENT_OUTPUTS + ("status",)],
                                         jac)
        return self._partials

    def _seed(self, X, Xg, p):
        """Energy-balance seed of the unknowns at the symmetric-stride angle."""
        m = self.model
        th0 = neutral_angle_guess(m, X, p)
        t_s = math.pi * ca.sqrt(m.m / p[0])
        base = lambda th: m.passive_controls(th, t_s)  # noqa: E731
        out0 = self.map_fn(X=X, u=base(th0), p=p)  # not differentiated: a plain call
        sweep0 = out0["x_lo"][0] - out0["x_td"][0]
        th1 = -sweep0 / 2
        th1 = ca.if_else(ca.logic_and(out0["status"] == 0, ca.logic_and(th1 < 0, th1 > SEED_ANGLE_MIN)), th1, th0)
        out1 = self.map_fn(X=X, u=base(th1), p=p)
        ok1 = out1["status"] == 0
        dE = apex_energy(m, Xg) - apex_energy(m, out1["X_next"])
        sweep1 = out1["x_lo"][0] - out1["x_td"][0]
        return m.deadbeat_seed(th1, ok1, dE, sweep1, out1["t_lo"], t_s, p,
                               lambda theta: self._latch_edge(X, theta, p))

    def _build(self) -> dict:
        m, n = self.model, self.n
        S = self._sym()
        X, Xg, p = S.sym("X", 2), S.sym("X_goal", 2), S.sym("p", 2)
        v = S.sym("v", n)
        par = ca.vertcat(X, Xg, p)
        st = self._stride(v, X, Xg, p)
        res_fn = ca.Function("deadbeat_residual", [v, par], [st["r"]], ["v", "par"], ["r"])
        tol = self.tolerances
        newton_opts = {"abstol": tol.newton_abstol, "abstolStep": tol.newton_step_tol, "max_iter": NEWTON_MAX_ITER,
                       "error_on_fail": False}
        if self.map_kind == "exact":  # the Jacobian from the map's forward tangents
            st_j = self._stride_jacobian(v, X, Xg, p)
            newton_opts["jacobian_function"] = ca.Function("deadbeat_residual_jacobian", [v, par],
                                                           [st_j["J"], st_j["r"]], ["v", "par"], ["J", "r"])
        rf = ca.rootfinder(f"{m.name}_{self.map_kind}_deadbeat_newton", "fast_newton", res_fn, newton_opts)
        stride_fn = ca.Function(
            "deadbeat_stride", [v, X, Xg, p],
            [st["u"], st["X_next"], st["r"], st["margins"], st["status"]],
            ["v", "X", "X_goal", "p"], ["u", "X_next", "r", "margins", "status"],
        )
        seed_fn = ca.Function("deadbeat_seed", [X, Xg, p], [self._seed(X, Xg, p)], ["X", "X_goal", "p"], ["v0"])

        # outer MX graph: Newton from a given start, then the checks
        Xm, Xgm, pm = ca.MX.sym("X", 2), ca.MX.sym("X_goal", 2), ca.MX.sym("p", 2)
        v0 = ca.MX.sym("v0", n)
        vs = ca.MX.sym("v", n)  # Newton's result from v0 (checked by `check`)
        # the stride at vs (inputs of `check_at`: the warm polish has evaluated it already)
        u, X_next, r = ca.MX.sym("u", 3), ca.MX.sym("X_next", 2), ca.MX.sym("r", n)
        margins, map_status = ca.MX.sym("margins", stride_fn.size1_out(3)), ca.MX.sym("map_status")
        err = ca.norm_2(X_next - Xgm) / ca.norm_2(Xgm)
        t_err = ca.fabs(r[2]) if n == 3 else ca.MX(0)
        inputs_ok = ca.logic_and(
            ca.logic_and(ca.logic_and(pm[0] > 0, pm[1] >= 0), ca.logic_and(Xm[0] > 0, Xgm[0] > 0)),
            _finite(ca.vertcat(Xm, Xgm, pm, v0)),
        )
        min_margin = ca.mmin(margins)
        checks = [
            (inputs_ok, DeadbeatStatus.INVALID_INPUT),
            (_finite(ca.vertcat(vs, u, X_next)), DeadbeatStatus.NOT_FINITE),
            (map_status == 0, DeadbeatStatus.MAP_FAILED),
            (ca.logic_and(err <= self.tol, t_err <= tol.t_tolerance), DeadbeatStatus.RESIDUAL),
            (min_margin >= -tol.limit_slack, DeadbeatStatus.LIMITS),
        ]
        status = 0
        for ok, code in reversed(checks):
            status = ca.if_else(ok, status, int(code))
        name = f"{m.name}_{self.map_kind}_deadbeat"
        check_names = ["v", "u", "X_next", "err", "t_err", "min_margin", "map_status", "status"]
        at = [Xm, Xgm, pm, v0, vs, u, X_next, r, margins, map_status]
        check_at = ca.Function(
            f"{name}_check_at", at, [vs, u, X_next, err, t_err, min_margin, map_status, status],
            ["X", "X_goal", "p", "v0", "v_newton", "u_at", "X_next_at", "r_at", "margins_at", "map_status_at"],
            check_names,
        )
        check = ca.Function(
            f"{name}_check", [Xm, Xgm, pm, v0, vs], check_at(Xm, Xgm, pm, v0, vs, *stride_fn(vs, Xm, Xgm, pm)),
            ["X", "X_goal", "p", "v0", "v_newton"], check_names,
        )
        full = ca.Function(
            f"{name}_from", [Xm, Xgm, pm, v0], check(Xm, Xgm, pm, v0, rf(v0, ca.vertcat(Xm, Xgm, pm))),
            ["X", "X_goal", "p", "v0"], check_names,
        )
        polish = full_warm = None
        Bm = ca.MX.sym("B_prev", n, n)
        if self.map_kind == "exact":
            aas = self._aas()
            polish = self._broyden_polish(name, stride_fn, aas)
            Bs = ca.MX.sym("B", n, n)
            *pol, done, _steps, v_best, B_out = polish(Xm, Xgm, pm, v0, Bm)
            kept = ca.Function(f"{name}_polished", at + [Bs], list(check_at(*at)) + [Bs])
            # Newton from the best Broyden iterate (vs); the checks report v0 as the start;
            # no Broyden matrix to carry on
            newton = ca.Function(f"{name}_newton_from", at + [Bs],
                                 list(check(Xm, Xgm, pm, v0, rf(vs, ca.vertcat(Xm, Xgm, pm)))) + [ca.MX.nan(n, n)])
            full_warm = ca.Function(
                f"{name}_from_warm", [Xm, Xgm, pm, v0, Bm],
                ca.Function.conditional(f"{name}_polish_or_newton", [kept], newton)(
                    ca.if_else(done, 0, 1), Xm, Xgm, pm, v0, ca.if_else(done, pol[0], v_best), *pol[1:], B_out),
                ["X", "X_goal", "p", "v0", "B_prev"], check_names + ["B"],
            )
        v_seed = seed_fn(Xm, Xgm, pm)
        solve_names = ["v0"] + check_names
        seeded = ca.Function(f"{name}_solve_seed", [Xm, Xgm, pm], [v_seed] + list(full(Xm, Xgm, pm, v_seed)),
                             ["X", "X_goal", "p"], solve_names)
        if full_warm is not None:  # the exact map: from the AAS deadbeat's solution first
            cold_carry = self._build_cold(name, aas, full_warm, seeded)
            solve = ca.Function(f"{name}_solve", [Xm, Xgm, pm], cold_carry(Xm, Xgm, pm)[:-1], ["X", "X_goal", "p"],
                                solve_names)
        else:
            solve, cold_carry = seeded, None
        outs = solve(Xm, Xgm, pm)[1:]
        public = ca.Function(name, [Xm, Xgm, pm], [outs[1], outs[7]], ["X", "X_goal", "p"], ["u", "status"])
        if full_warm is None:  # the AAS map: Newton, no Broyden matrix
            full_warm = ca.Function(f"{name}_from_warm", [Xm, Xgm, pm, v0, Bm],
                                    list(full(Xm, Xgm, pm, v0)) + [ca.MX.nan(n, n)],
                                    ["X", "X_goal", "p", "v0", "B_prev"], check_names + ["B"])
        warm_carry = self._build_warm(name, full_warm, solve, cold_carry)
        nan_B = ca.MX.nan(n, n)
        # without a carried Broyden matrix (the C export's interface): B_prev NaN
        warm = ca.Function(f"{name}_solve_warm", [Xm, Xgm, pm, v0], warm_carry(Xm, Xgm, pm, v0, nan_B)[:-1],
                           ["X", "X_goal", "p", "v_prev"], list(warm_carry.name_out())[:-1])
        from_warm = ca.Function(f"{name}_from_warm_nocarry", [Xm, Xgm, pm, v0],
                                full_warm(Xm, Xgm, pm, v0, nan_B)[:-1], ["X", "X_goal", "p", "v0"], check_names)
        wc = warm_carry(Xm, Xgm, pm, v0, Bm)
        public_warm_carry = ca.Function(
            f"{name}_warm_carry", [Xm, Xgm, pm, v0, Bm], [wc[i] for i in (2, 1, 8, 9, 10)],
            ["X", "X_goal", "p", "v_prev", "B_prev"], ["u", "v", "status", "warm", "B"])
        public_warm = ca.Function(
            f"{name}_warm", [Xm, Xgm, pm, v0], [w[i] for w in [warm(Xm, Xgm, pm, v0)] for i in (2, 1, 8, 9)],
            ["X", "X_goal", "p", "v_prev"], ["u", "v", "status", "warm"])
        fns = dict(rf=rf, stride=stride_fn, seed=seed_fn, check=check, check_at=check_at, full=full, solve=solve,
                   public=public, warm=warm, warm_carry=warm_carry, public_warm=public_warm,
                   public_warm_carry=public_warm_carry, polish=polish, from_warm=from_warm,
                   from_warm_carry=full_warm)
        if m.has_latch:
            th = S.sym("theta")
            fns["latch_edge"] = ca.Function("latch_edge", [X, th, p], [self._latch_edge(X, th, p)],
                                            ["X", "theta", "p"], ["L_f"])
        return fns

    def _aas(self) -> "Deadbeat":
        """The AAS deadbeat of the same model and limits (the exact map's helper: its
        Jacobian starts the Broyden steps, its solution the cold solve), made once."""
        if self._aas_db is None:
            opts = dict(self.model.default_approx_options)
            if self.tolerances.precision != "double":
                opts["precision"] = self.tolerances.precision
            self._aas_db = Deadbeat(self.model, map="approx", map_options=opts, limits=self.limits)
        return self._aas_db

    def _broyden_polish(self, name: str, stride_fn: ca.Function, aas: "Deadbeat") -> ca.Function:
        """``(X, X_goal, p, v0, B_prev) -> (v, u, X_next, r, margins, map_status, done, steps,
        v_best, B)``: the warm start's solve on the exact map without its Jacobian.

        The stride at ``v0``; while its largest scaled residual entry is above
        :data:`POLISH_ABSTOL` (or the map failed), up to :data:`BROYDEN_STEPS` Broyden
        steps ``v += -B^-1 r``, each followed by the stride at the new ``v`` and Broyden's
        update in scaled unknowns ``B += (dr - B s) (W s)' / (s' W s)``
        (:func:`broyden_weights`: ``W`` equilibrates the columns of the starting ``B``).
        ``B`` starts as ``B_prev``, the previous
        stride's final ``B`` (once a run settles, the Jacobian hardly changes from one
        stride to the next), or, when that is not finite, as the Jacobian of the AAS map's
        residual at ``v0`` (the same unknowns and equations: within 10-35 % of the exact
        one, which the updates correct along the steps). ``done`` is 1 when the residual
        met the tolerance, and the stride outputs are those at the returned ``v`` (the
        checks need no further map evaluation). ``steps`` counts the linear solves;
        ``v_best`` is the iterate with the smallest residual (where Newton starts when the
        steps do not converge); ``B`` the last matrix (the next stride's ``B_prev``).
        Steps after convergence are ``Function.conditional`` branches that are not
        evaluated (VM and generated C)."""
        n = self.n
        Sv, Sx, Sg, Sp = (ca.SX.sym(nm, k) for nm, k in (("v", n), ("X", 2), ("X_goal", 2), ("p", 2)))
        r_aas = aas._stride(Sv, Sx, Sg, Sp)["r"]
        jac_aas = ca.Function(f"{name}_aas_jacobian", [Sv, Sx, Sg, Sp], [ca.jacobian(r_aas, Sv)],
                              ["v", "X", "X_goal", "p"], ["J"])
        X, Xg, p, v0 = ca.MX.sym("X", 2), ca.MX.sym("X_goal", 2), ca.MX.sym("p", 2), ca.MX.sym("v0", n)
        B_prev = ca.MX.sym("B_prev", n, n)
        nm = stride_fn.size1_out(3)

        def size(r, status):  # the largest residual entry, inf where the map failed
            return ca.if_else(ca.logic_and(status == 0, _finite(r)), ca.norm_inf(r), math.inf)

        def converged(r, status):
            return size(r, status) <= self.tolerances.polish_abstol

        # one step as a conditional: skipped (identity) once done; w: the weights of the
        # unknowns in Broyden's update (see BROYDEN_SCALE_MIN)
        v, B, r, w = ca.MX.sym("v", n), ca.MX.sym("B", n, n), ca.MX.sym("r", n), ca.MX.sym("w", n)
        u, Xn, mg, st = ca.MX.sym("u", 3), ca.MX.sym("X_next", 2), ca.MX.sym("margins", nm), ca.MX.sym("status")
        done, steps = ca.MX.sym("done"), ca.MX.sym("steps")
        v_best, r_best = ca.MX.sym("v_best", n), ca.MX.sym("r_best")
        state = [v, B, r, u, Xn, mg, st, done, steps, v_best, r_best]
        step = -ca.solve(B, r)
        v1 = v + step
        u1, Xn1, r1, mg1, st1 = stride_fn(v1, X, Xg, p)
        ws = w * step
        B1 = B + ca.mtimes(r1 - r - ca.mtimes(B, step), ws.T) / ca.fmax(ca.dot(step, ws), self.tolerances.tiny)
        size1 = size(r1, st1)
        better = size1 < r_best
        take = ca.Function(f"{name}_broyden_step", [X, Xg, p, w] + state,
                           [v1, B1, r1, u1, Xn1, mg1, st1, converged(r1, st1), steps + 1,
                            ca.if_else(better, v1, v_best), ca.if_else(better, size1, r_best)])
        skip = ca.Function(f"{name}_broyden_done", [X, Xg, p, w] + state, state)
        maybe = ca.Function.conditional(f"{name}_broyden_maybe", [take], skip)

        u0, Xn0, r0, mg0, st0 = stride_fn(v0, X, Xg, p)
        done0 = converged(r0, st0)
        # the previous stride's Broyden matrix when there is one, else the AAS Jacobian
        # (a short-circuit if_else: evaluated only when needed)
        B0 = ca.if_else(_finite(ca.vec(B_prev)), B_prev, jac_aas(v0, X, Xg, p), True)
        w0 = broyden_weights(B0, self.tolerances.tiny)
        cur = [v0, B0, r0, u0, Xn0, mg0, st0, done0, ca.MX(0), v0, size(r0, st0)]
        for _ in range(BROYDEN_STEPS):
            cur = list(maybe(cur[7], X, Xg, p, w0, *cur))
        v_out, B_out, r_out, u_out, Xn_out, mg_out, st_out, done_out, steps_out, vb_out, _rb = cur
        return ca.Function(
            f"{name}_polish", [X, Xg, p, v0, B_prev],
            [v_out, u_out, Xn_out, r_out, mg_out, st_out, done_out, steps_out, vb_out, B_out],
            ["X", "X_goal", "p", "v0", "B_prev"],
            ["v", "u", "X_next", "r", "margins", "map_status", "done", "steps", "v_best", "B"],
        )

    def _build_cold(self, name: str, aas: "Deadbeat", from_warm: ca.Function, seeded: ca.Function) -> ca.Function:
        """The exact map's solve without a previous stride, ``(X, X_goal, p) -> (v0, <checks>,
        B)``: the warm start's solve (``from_warm``: Broyden steps from the AAS Jacobian,
        Newton from their best step when they do not converge) from the AAS deadbeat's
        solution, and, when the AAS solve fails or that solve fails a check, ``seeded``
        (Newton from the energy seed; ``B`` NaN), by :func:`_attempt_or_fallback`."""
        n = self.n
        X, Xg, p = ca.MX.sym("X", 2), ca.MX.sym("X_goal", 2), ca.MX.sym("p", 2)
        a = dict(zip(aas._fns["solve"].name_out(), aas._fns["solve"](X, Xg, p)))
        nan_B = ca.MX.nan(n, n)
        va = ca.MX.sym("v_aas", n)
        from_aas = ca.Function(f"{name}_from_aas", [X, Xg, p, va], [va] + list(from_warm(X, Xg, p, va, nan_B)))
        seed = ca.Function(f"{name}_seed_solve", [X, Xg, p], list(seeded(X, Xg, p)) + [nan_B])
        outs, _ = _attempt_or_fallback(f"{name}_aas", from_aas, [X, Xg, p, a["v"]],
                                       ca.logic_and(a["status"] == 0, _finite(a["v"])),
                                       list(seeded.name_out()).index("status"), X, Xg, p, seed)
        return ca.Function(f"{name}_cold", [X, Xg, p], outs, ["X", "X_goal", "p"], list(seeded.name_out()) + ["B"])

    def _build_warm(self, name: str, full: ca.Function, solve: ca.Function,
                    cold_carry: ca.Function | None = None) -> ca.Function:
        """``(X, X_goal, p, v_prev[, B_prev]) -> solve's outputs + warm [+ B]``: the solve from
        ``v_prev`` (the previous stride's unknowns) when it is finite, and from the energy
        seed (``solve``) when it is not or when the warm-started solve fails any check
        (``status != 0``), by :func:`_attempt_or_fallback`. ``warm`` is 1 when the
        warm-started result is used. When ``full`` takes a fifth input (``B_prev``, the
        previous stride's Broyden matrix) and returns ``B`` last, so does the result
        (``B`` NaN when neither the warm start nor ``cold_carry`` gave one); ``cold_carry``
        (``solve``'s outputs and ``B``), when given, is the solve without the warm start."""
        n = self.n
        carry = full.n_in() == 5
        X, Xg, p, vp = ca.MX.sym("X", 2), ca.MX.sym("X_goal", 2), ca.MX.sym("p", 2), ca.MX.sym("v_prev", n)
        ins = [X, Xg, p, vp] + ([ca.MX.sym("B_prev", n, n)] if carry else [])
        n_out = solve.n_out()
        names = list(solve.name_out())
        extra = [ca.MX.nan(n, n)] if carry else []
        # the solve from v_prev (v0 output = v_prev) when it is finite, kept if it passes
        # every check; else the solve without it
        try_warm = ca.Function(f"{name}_try_warm", ins, [vp] + list(full(*ins)))
        cold = cold_carry if carry and cold_carry is not None else ca.Function(
            f"{name}_cold_solve", [X, Xg, p], list(solve(X, Xg, p)) + extra)
        outs, use_warm = _attempt_or_fallback(f"{name}_warm", try_warm, ins, _finite(vp), names.index("status"),
                                              X, Xg, p, cold)
        res = outs[:n_out] + [use_warm] + outs[n_out:]
        return ca.Function(f"{name}_solve_warm" + ("_carry" if carry else ""), ins, res,
                           ["X", "X_goal", "p", "v_prev"] + (["B_prev"] if carry else []),
                           names + ["warm"] + (["B"] if carry else []))

    def latch_edge(self) -> ca.Function:
        """Models with a latch (``model.has_latch``, e.g. SLIP) only: ``(X, theta, p) -> L_f``
        (m), the force-liftoff leg length of the chosen map with the latch unused; a latch
        ``rho_lo >= L_f`` changes nothing."""
        if "latch_edge" not in self._fns:
            raise ValueError("latch_edge is defined for the SLIP model only (models with a latch)")
        return self._fns["latch_edge"]

    # ------------------------------------------------------------------ public
    def function(self) -> ca.Function:
        """The code-generatable deadbeat solve ``(X, X_goal, p) -> (u, status)``.

        ``status`` is a :class:`DeadbeatStatus` (0 when the goal is reached to
        tolerance within the limits); on failure ``u`` is whatever Newton stopped at
        and must not be used. No Ipopt fallback inside (it is not code-generatable).
        """
        return self._fns["public"]

    def warm_function(self, carry_jacobian: bool = False) -> ca.Function:
        """The code-generatable warm-started solve ``(X, X_goal, p, v_prev) -> (u, v, status,
        warm)``; with ``carry_jacobian`` ``(X, X_goal, p, v_prev, B_prev) -> (u, v, status,
        warm, B)``, where ``B`` is the exact map's Broyden matrix at the end of the warm
        start's steps (NaN when the warm start was not kept, and always for the AAS map)
        and the next call's ``B_prev`` (see :attr:`DeadbeatResult.broyden_matrix`).

        ``v_prev`` holds the previous stride's unknowns (``v`` of the previous call; SLIP
        ``[theta_td, s]``, TD-SLIP ``[theta_td, tau0, t_f]``): Newton starts there, and from
        the seeded solve (as :meth:`function`; on the exact map, first from the AAS
        deadbeat's solution) when ``v_prev`` has a non-finite entry or
        the warm-started solve fails any check. ``warm`` is 1 when the warm-started
        solve was kept. ``u`` and ``status`` are as for :meth:`function`; pass ``v`` as
        the next call's ``v_prev`` (NaN on the first stride).
        """
        if not isinstance(carry_jacobian, bool):
            raise ValueError(f"carry_jacobian must be True or False, got {carry_jacobian!r}")
        return self._fns["public_warm_carry" if carry_jacobian else "public_warm"]

    def batch(self, n: int, parallel: str = "serial") -> ca.Function:
        """``function_solve`` mapped over ``n`` columns (for tables): inputs ``X``,
        ``X_goal``, ``p`` as (2, n) matrices; outputs as :meth:`function` plus ``v``,
        ``X_next``, ``err``, ``map_status`` rows."""
        return self._fns["solve"].map(n, parallel)

    def _check(self, X, X_goal, p):
        X = as_vector("X", X, 2, ("z", "ydot"))
        X_goal = as_vector("X_goal", X_goal, 2, ("z", "ydot"))
        p = as_vector("p", p, 2, ("k", "d"))
        if X[0] <= 0:
            raise ValueError(f"X[z] (apex height, m) must be positive, got {X[0]}")
        if X_goal[0] <= 0:
            raise ValueError(f"X_goal[z] (goal apex height, m) must be positive, got {X_goal[0]}")
        if p[0] <= 0:
            raise ValueError(f"p[k] (spring, N/m) must be positive, got {p[0]}")
        if p[1] < 0:
            raise ValueError(f"p[d] (damping, N s/m) must be non-negative, got {p[1]}")
        return X, X_goal, p

    def _resolve_backend(self) -> None:
        """Build the compiled solve on first use (``compiled`` True or "auto"), else settle on the VM."""
        if self._native is None and self.compiled is not False:
            from slipcas.backends.compiled import NativeFunction, use_native

            # one library for both: the warm Function runs the seeded solve for a NaN previous
            if use_native(self.compiled, self._fns["warm_carry"], cheap=self.map_kind == "approx", what="deadbeat"):
                self._native = NativeFunction(self._fns["warm_carry"])
            else:
                self.compiled = False

    def _run_solve(self, X, X_goal, p, previous=None, jacobian=None) -> dict:
        """The seeded solve (``previous`` None) or, compiled only, the warm-started one."""
        names = list(self._fns["warm_carry"].name_out())
        self._resolve_backend()
        if self._native is not None:
            n = self.n
            prev = np.full(n, np.nan) if previous is None else previous
            B = np.full((n, n), np.nan) if jacobian is None else jacobian
            vals = self._native(X, X_goal, p, prev, B.ravel(order="F"))
            out = {k: np.array(val, dtype=float).ravel() for k, val in zip(names, vals)}
            out["B"] = out["B"].reshape(n, n, order="F")
            out["iterations"] = out["jacobians"] = None
        else:
            out = self._run_cold(X, X_goal, p)
        return out

    def _run_cold(self, X, X_goal, p) -> dict:
        """The solve without a previous stride on the VM, the same arithmetic as the
        compiled one: the exact map's from the AAS deadbeat's solution first
        (:meth:`_build_cold`), then Newton from the energy seed."""
        spent, spent_jac = 0, 0
        if self.map_kind == "exact":
            solve_aas = self._aas()._fns["solve"]
            a = dict(zip(solve_aas.name_out(), solve_aas(X, X_goal, p)))
            v_a = np.asarray(a["v"].full(), dtype=float).ravel()
            if int(a["status"]) == 0 and np.all(np.isfinite(v_a)):
                out = self._run_warm(X, X_goal, p, v_a)
                out["v0"] = v_a
                if int(out["status"][0]) == 0:
                    return out
                spent, spent_jac = out["iterations"], out["jacobians"]
        v0 = np.asarray(self._fns["seed"](X, X_goal, p).full(), dtype=float).ravel()
        out = self._run_from(X, X_goal, p, v0)
        out["v0"] = v0
        for key, extra in (("iterations", spent), ("jacobians", spent_jac)):
            out[key] = None if out[key] is None or extra is None else out[key] + extra
        return out

    def _run_from(self, X, X_goal, p, v0) -> dict:
        """Newton from ``v0`` and the checks, on the VM: the same arithmetic as ``full``, in
        two calls so that the rootfinder's iteration count is known."""
        names = ["v", "u", "X_next", "err", "t_err", "min_margin", "map_status", "status"]
        rf = self._fns["rf"]
        vs = rf(v0, np.concatenate([X, X_goal, p]))
        iterations = _iterations(rf)
        res = self._fns["check"](X, X_goal, p, v0, vs)
        out = {k: np.asarray(val.full(), dtype=float).ravel() for k, val in zip(names, res)}
        out["iterations"] = iterations
        # fast_newton evaluates residual and Jacobian once per iteration and once more
        out["jacobians"] = None if iterations is None else iterations + 1
        return out

    def _run_warm(self, X, X_goal, p, v0, jacobian=None) -> dict:
        """The warm-started solve from ``v0`` on the VM, the same arithmetic as the warm
        Function's first branch: the Broyden polish (exact map), and Newton from its best
        step when it does not converge; ``iterations`` counts the linear solves of both."""
        polish = self._fns["polish"]
        if polish is None:
            return self._run_from(X, X_goal, p, v0)
        n = self.n
        names = ["v", "u", "X_next", "err", "t_err", "min_margin", "map_status", "status"]
        B_prev = np.full((n, n), np.nan) if jacobian is None else jacobian
        *pol, done, steps, v_best, B = polish(X, X_goal, p, v0, B_prev)
        steps = int(steps)
        if int(done):
            res = self._fns["check_at"](X, X_goal, p, v0, *pol)
            out = {k: np.asarray(val.full(), dtype=float).ravel() for k, val in zip(names, res)}
            out["iterations"], out["jacobians"] = steps, 0
            out["B"] = np.asarray(B.full(), dtype=float)
            return out
        out = self._run_from(X, X_goal, p, np.asarray(v_best.full(), dtype=float).ravel())
        out["iterations"] = None if out["iterations"] is None else out["iterations"] + steps
        return out

    def solve(self, X, X_goal, p, previous=None, jacobian=None) -> DeadbeatResult:
        """The deadbeat control and how it was found.

        Parameters
        ----------
        X : array (2,)
            Current apex ``[z, ydot]`` (m, m/s).
        X_goal : array (2,)
            Goal apex ``[z*, ydot*]`` (m, m/s).
        p : array (2,)
            ``[k, d]`` (N/m, N s/m).
        previous : array (n,), optional
            The unknowns of the previous stride (:attr:`DeadbeatResult.command`): Newton
            starts there (the warm start) and, only if that solve fails any check, from
            the energy seed as without it. None or any non-finite entry: the seed.
        jacobian : array (n, n), optional
            Exact map: the previous stride's :attr:`DeadbeatResult.broyden_matrix`, where
            the warm start's Broyden steps start (None or non-finite: the AAS map's
            Jacobian at ``previous``). Ignored without ``previous`` and by the AAS map.

        Raises
        ------
        ValueError
            Bad inputs (naming the argument).
        InfeasibleGoal
            The goal cannot be reached to tolerance within the limits.
        """
        X, X_goal, p = self._check(X, X_goal, p)
        prev = self._previous(previous)
        B = self._jacobian_estimate(jacobian)
        spent = spent_jac = 0
        self._resolve_backend()
        if prev is not None and self._native is None:  # VM: separate calls, so the iterations are known
            out = self._run_warm(X, X_goal, p, prev, B)
            if int(out["status"][0]) == 0:
                return self._result(out, "newton", warm=True)
            spent, spent_jac = out["iterations"], out["jacobians"]
            out = self._run_solve(X, X_goal, p)
        elif prev is not None:
            out = self._run_solve(X, X_goal, p, prev, B)
        else:
            out = self._run_solve(X, X_goal, p)
        if int(out["status"][0]) == 0:
            return self._result(out, "newton", warm=bool(out.get("warm", [0])[0]), spent=spent, spent_jac=spent_jac)
        newton_reason = DeadbeatStatus(int(out["status"][0])).name
        if not self.fallback:
            raise InfeasibleGoal(f"Newton failed ({newton_reason}), fallback disabled", X_goal)
        return self._fallback(X, X_goal, p, out["v0"], newton_reason)

    def _jacobian_estimate(self, jacobian) -> np.ndarray | None:
        """``jacobian`` as an (n, n) float matrix, or None (start from the AAS Jacobian)."""
        if jacobian is None:
            return None
        n = self.n
        try:
            B = np.asarray(jacobian, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"jacobian must be a {n} x {n} matrix (a DeadbeatResult.broyden_matrix), "
                             f"got {jacobian!r}") from None
        if B.shape != (n, n):
            raise ValueError(f"jacobian must be a {n} x {n} matrix (a DeadbeatResult.broyden_matrix), "
                             f"got shape {B.shape}")
        return B if np.all(np.isfinite(B)) else None

    def _previous(self, previous) -> np.ndarray | None:
        """``previous`` as a float vector of the unknowns, or None (no warm start)."""
        if previous is None:
            return None
        try:
            v = np.asarray(previous, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ValueError(f"previous must be {self.n} numbers (the unknowns "
                             f"{list(self.model.deadbeat_unknowns)}), got {previous!r}") from None
        if v.size != self.n:
            raise ValueError(f"previous must be {self.n} numbers (the unknowns "
                             f"{list(self.model.deadbeat_unknowns)}), got {v.size}")
        return v if np.all(np.isfinite(v)) else None

    def __call__(self, X, X_goal, p, previous=None) -> np.ndarray:
        """The deadbeat control ``u`` (3,) for one stride from ``X`` to ``X_goal``
        (see :meth:`solve`)."""
        return self.solve(X, X_goal, p, previous).u

    def _result(self, out: dict, method: str, warm: bool = False, spent: int | None = 0,
                spent_jac: int | None = 0) -> DeadbeatResult:
        v = out["v"].copy()
        branch = "inject" if v[1] >= 0 else "remove"
        it, jac = out["iterations"], out.get("jacobians")
        total = None if it is None or spent is None else it + spent
        jacobians = None if jac is None or spent_jac is None else jac + spent_jac
        B = out.get("B")
        B = None if B is None or not np.all(np.isfinite(B)) else np.array(B, dtype=float)
        return DeadbeatResult(u=out["u"].copy(), X_reached=out["X_next"].copy(), residual=float(out["err"][0]),
                              method=method, branch=branch, iterations=it, command=v, warm=warm,
                              newton_iterations=total, jacobians=jacobians, broyden_matrix=B)

    # ------------------------------------------------------------------ fallback
    def _build_nlp(self):
        m, n, L = self.model, self.n, self.limits
        S = self._sym()
        v = S.sym("v", n)
        X, Xg, p = S.sym("X", 2), S.sym("X_goal", 2), S.sym("p", 2)
        st = self._stride(v, X, Xg, p)
        r_apex = st["r"][0:2]
        f = NLP_COST_SCALE * ca.sumsqr(r_apex)
        g = [st["margins"]]
        if n == 3:
            g.append(st["r_t"])
        g = ca.vertcat(*g)
        nm = st["margins"].numel()
        lbg = [0.0] * nm + ([0.0] if n == 3 else [])
        ubg = [math.inf] * nm + ([0.0] if n == 3 else [])
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.max_iter": 150, "ipopt.tol": 1e-12, "ipopt.acceptable_tol": 1e-9,
                "error_on_fail": False, "show_eval_warnings": False}
        if self.map_kind == "exact":
            opts["ipopt.hessian_approximation"] = "limited-memory"
        solver = ca.nlpsol(f"{m.name}_{self.map_kind}_deadbeat_nlp", "ipopt",
                           {"x": v, "p": ca.vertcat(X, Xg, p), "f": f, "g": g}, opts)
        lbx, ubx = m.deadbeat_bounds(L)
        return dict(solver=solver, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)

    def _fallback(self, X, X_goal, p, v0, newton_reason: str) -> DeadbeatResult:
        if self._nlp is None:
            self._nlp = self._build_nlp()
        nlp = self._nlp
        v0 = np.where(np.isfinite(v0), v0, 0.0)
        v0 = np.clip(v0, nlp["lbx"], nlp["ubx"])
        sol = nlp["solver"](x0=v0, p=np.concatenate([X, X_goal, p]), lbx=nlp["lbx"], ubx=nlp["ubx"],
                            lbg=nlp["lbg"], ubg=nlp["ubg"])
        v_nlp = np.asarray(sol["x"].full()).ravel()
        # polish: Newton from the NLP optimum reaches the goal exactly if it is reachable
        out = self._run_from(X, X_goal, p, v_nlp)
        if int(out["status"][0]) == 0:
            return self._result(out, "nlp")
        # report the NLP's optimum as the closest reachable apex (evaluated with the map)
        u, X_next, r, margins, status = self._fns["stride"](v_nlp, X, X_goal, p)
        u = np.asarray(u.full()).ravel()
        X_next = np.asarray(X_next.full()).ravel()
        ok = int(status) == 0 and np.all(np.isfinite(X_next))
        err = float(np.linalg.norm(X_next - X_goal) / np.linalg.norm(X_goal)) if ok else math.inf
        stats = nlp["solver"].stats()
        reason = (f"Newton: {newton_reason}; NLP ({stats.get('return_status', '?')}) "
                  f"best within limits misses by {err:.3g}; polish: {DeadbeatStatus(int(out['status'][0])).name}")
        if ok:
            raise InfeasibleGoal(reason, X_goal, X_next, u, err)
        raise InfeasibleGoal(reason + " (no valid stride found)", X_goal)


def _attempt_or_fallback(name: str, attempt: ca.Function, args: list, usable, status_index: int,
                         X, Xg, p, fallback: ca.Function) -> tuple[list, Any]:
    """``attempt(*args)`` when ``usable``, kept when its output ``status_index`` (a
    :class:`DeadbeatStatus`) is 0, else ``fallback(X, X_goal, p)`` (the same outputs); returns
    ``(outputs, kept)``. Both choices are ``Function.conditional`` branches: only the
    branches taken are evaluated (in the VM and in generated C). An unusable start gives a
    failed placeholder (NaN, status ``INVALID_INPUT``), never used."""
    ins = [ca.MX.sym(attempt.name_in(i), attempt.sparsity_in(i)) for i in range(attempt.n_in())]
    skip = [ca.MX.nan(attempt.size1_out(i), attempt.size2_out(i)) for i in range(attempt.n_out())]
    skip[status_index] = ca.MX(int(DeadbeatStatus.INVALID_INPUT))
    first = ca.Function.conditional(f"{name}_first", [ca.Function(f"{name}_skip", ins, skip)], attempt)(usable, *args)
    kept = first[status_index] == 0
    Xs, Xgs, ps = ca.MX.sym("X", 2), ca.MX.sym("X_goal", 2), ca.MX.sym("p", 2)
    W = [ca.MX.sym(f"w{i}", attempt.sparsity_out(i)) for i in range(attempt.n_out())]
    keep = ca.Function(f"{name}_keep", [Xs, Xgs, ps] + W, W)
    other = ca.Function(f"{name}_fallback", [Xs, Xgs, ps] + W, list(fallback(Xs, Xgs, ps)))
    outs = ca.Function.conditional(f"{name}_second", [keep], other)(ca.if_else(kept, 0, 1), X, Xg, p, *first)
    return list(outs), kept


def broyden_weights(B, tiny: float = DOUBLE.tiny):
    """The weights ``1 / c_j**2`` of the unknowns in the Broyden update (symbolic, any
    square ``B``): ``c_j`` is the norm of column ``j`` of ``B`` over the largest column
    norm, at least :data:`BROYDEN_SCALE_MIN` (all equal when ``B`` is zero)."""
    n = B.shape[1]
    c = ca.vertcat(*[ca.norm_2(B[:, j]) for j in range(n)])
    c = ca.fmax(c / ca.fmax(ca.mmax(c), tiny), BROYDEN_SCALE_MIN)
    return 1 / c**2


def warm_guess(last, before=None, factor: float = 0.0) -> np.ndarray:
    """The warm start of the next deadbeat solve from the unknowns of the last two strides
    (vectorised over columns: ``(n,)`` or ``(n, W)``).

    ``last + factor (last - before)``: with the adaptive update (3.8) of gain ``K_e`` the
    estimate, and with it the solution, approaches its limit geometrically by about
    ``1 - K_e`` per stride, so ``factor = 1 - K_e`` extrapolates that sequence (about a
    fifth fewer Newton iterations than starting at ``last``); ``factor = 0`` (a fixed
    estimate) starts at ``last``. Where ``before`` is not finite (one stride so far):
    ``last``; where ``last`` is not finite: NaN (no warm start: the seed).
    """
    last = np.asarray(last, dtype=float)
    if before is None or factor == 0.0:
        return last.copy()
    before = np.asarray(before, dtype=float)
    step = last - before
    ok = np.all(np.isfinite(step), axis=0)
    return np.where(ok, last + factor * np.where(ok, step, 0.0), last)


def _finite(e):
    ok = 1
    for i in range(e.numel()):
        ok = ca.logic_and(ok, ca.logic_and(e[i] == e[i], ca.fabs(e[i]) < math.inf))
    return ok


def _iterations(f: ca.Function) -> int | None:
    """Newton iterations of the last VM call of ``f`` (None if unavailable)."""
    try:
        stats = f.stats()
    except RuntimeError:
        return None
    for key in ("iter_count", "n_iter"):
        if key in stats:
            return int(stats[key])
    return None



def _approx_latch_edge(model, map_fn: ca.Function, options: dict) -> ca.Function:
    """SX Function ``(X, theta_td, p) -> L_f`` (m): the latch length below which the
    SLIP AAS' length condition (2.37) acts before the force condition (2.36), for
    ``rho_td = rho0``. With ``liftoff_newton = 0`` the AAS compares the latch with the
    frozen-exponential (2.29) at the force-liftoff time, otherwise with the unfrozen one."""
    from slipcas.maps.approx.common import normalize_options
    from slipcas.maps.approx.slip import frozen_exponential, rho_at, slip_stance

    opts = normalize_options(model, options)

    def build() -> ca.Function:
        X, th, p = ca.SX.sym("X", 2), ca.SX.sym("theta"), ca.SX.sym("p", 2)
        u = model.passive_controls(th, math.pi * ca.sqrt(model.m / p[0]))
        q = slip_stance(model, X, u, p, opts)
        s = q["s"]
        if opts["liftoff_newton"] == 0:
            edge = rho_at(s, q["t_c1"], frozen_exponential(s, opts["gamma"]))
        else:
            edge = rho_at(s, q["t_c1"])
        return ca.Function("slip_approx_latch_edge", [X, th, p],
                           [ca.fmin(edge * model.rho0, model.rho0)])

    return model.cached_function(("deadbeat_latch_edge",) + tuple(sorted(opts.items())), build)

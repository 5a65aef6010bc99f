"""The deadbeat equations of one model and map, symbolically: the unknowns' controls, the
scaled apex residual and the limit margins of a stride (:meth:`DeadbeatEquations.stride`),
its Jacobian from the exact map's forward tangents, and the energy-balance seed.

The solve graph (:mod:`~slipcas.control.deadbeat.graph`) and the Ipopt fallback
(:mod:`~slipcas.control.deadbeat.fallback`) are both written on these expressions.
"""
from __future__ import annotations

import math

import casadi as ca

from slipcas.backends.inline import inline_call
from slipcas.control.deadbeat.energy import apex_energy, neutral_angle_guess
from slipcas.control.deadbeat.limits import DeadbeatLimits
from slipcas.maps.approx.common import normalize_options
from slipcas.maps.approx.slip import frozen_exponential, rho_at, slip_stance
from slipcas.maps.exact import TANGENT_OUTPUTS
from slipcas.maps.outputs import MAP_OUTPUTS, output_index
from slipcas.models.base import HopperModel
from slipcas.precision import Tolerances

__all__ = ["DeadbeatEquations", "SEED_ANGLE_MIN"]

#: the seed's second touchdown angle (minus half the first sweep) is kept above this (rad)
SEED_ANGLE_MIN = -1.2


class DeadbeatEquations:
    """The deadbeat problem ``map(X, u(v), p) = X_goal`` of ``model`` in its unknowns ``v``.

    Parameters
    ----------
    model : HopperModel
        The hopper.
    map_kind : {"approx", "exact"}
        The map inverted.
    map_options : dict
        Its options (AAS options, or ``steps`` ... of the exact map).
    limits : DeadbeatLimits
        Resolved actuator limits (:meth:`DeadbeatLimits.resolved`).
    tolerances : Tolerances
        The arithmetic's tolerances (map option ``precision``).

    Attributes
    ----------
    map_fn : casadi.Function
        The inverted map (the exact map without its energy integrals: the solve needs
        neither, the values are the same and cheaper).
    n : int
        Number of unknowns (``len(model.deadbeat_unknowns)``).
    """

    def __init__(self, model: HopperModel, map_kind: str, map_options: dict, limits: DeadbeatLimits,
                 tolerances: Tolerances):
        self.model = model
        self.map_kind = map_kind
        self.map_options = dict(map_options)
        self.limits = limits
        self.tolerances = tolerances
        self.map_fn = (model.approx_map(**map_options) if map_kind == "approx"
                       else model.exact_map(**map_options, energy=False))
        self.n = len(model.deadbeat_unknowns)
        self._partials: ca.Function | None = None

    def sym(self):
        """The symbol type of the residual: SX for the AAS map, MX for the exact one."""
        return ca.SX if self.map_kind == "approx" else ca.MX

    def latch_edge(self, X, theta, p):
        """Force-liftoff leg length (m) of the chosen map with the latch unused."""
        m = self.model
        if self.map_kind == "approx":
            return _approx_latch_edge(m, self.map_fn, self.map_options)(X, theta, p)
        out = inline_call(self.map_fn, [X, m.passive_controls(theta, math.pi * ca.sqrt(m.m / p[0])), p])
        return ca.fmin(out[output_index("x_lo")][2], m.rho0)

    def controls(self, v, X, p):
        """The controls ``u`` (3) of the unknowns ``v``."""
        return self.model.deadbeat_controls(v, lambda theta: self.latch_edge(X, theta, p))

    def stride(self, v, X, Xg, p, u=None, out=None) -> dict:
        """Controls, map outputs, scaled residual and limit margins of unknowns ``v``
        (the controls ``u`` and the map's outputs ``out`` by name, when given, are used
        instead of being computed). Keys ``u, X_next, r, r_t, margins, status, t_lo,
        x_lo, x_td``; ``r`` is ``(X_next - X_goal) / |X_goal|`` (and, TD-SLIP, ``r_t``
        the torque-ramp equation)."""
        m, L = self.model, self.limits
        u = self.controls(v, X, p) if u is None else u
        out = dict(zip(MAP_OUTPUTS, inline_call(self.map_fn, [X, u, p]))) if out is None else out
        X_next, t_lo, x_b, status = out["X_next"], out["t_lo"], out["x_b"], out["status"]
        r = (X_next - Xg) / ca.norm_2(Xg)
        margins = [v[0] - L.theta_min, L.theta_max - v[0], x_b[2] - L.rho_min]
        extra, r_t = m.deadbeat_margins(v, u, t_lo, x_b, L)
        margins += list(extra)
        if r_t is not None:
            r = ca.vertcat(r, r_t)
        return dict(u=u, X_next=X_next, r=r, r_t=r_t, margins=ca.vertcat(*margins), status=status,
                    t_lo=t_lo, x_lo=out["x_lo"], x_td=out["x_td"])

    def stride_jacobian(self, v, X, Xg, p) -> dict:
        """:meth:`stride` of the exact map with ``J = dr/dv``, from one evaluation of the
        map's forward tangents along ``du/dv`` (:meth:`~slipcas.models.base.HopperModel.exact_tangent`:
        about 3 map evaluations for TD-SLIP's three unknowns, where CasADi's AD of the
        residual costs 5), chained with the residual's partial derivatives."""
        n = self.n
        u = self.controls(v, X, p)
        U_v = ca.densify(ca.jacobian(u, v))  # 3 x n
        tan = self.model.exact_tangent(n, **self.map_options, energy=False)
        res = dict(zip(tan.name_out(), inline_call(tan, [X, u, p, ca.MX.zeros(2, n), U_v, ca.MX.zeros(2, n)])))
        out = {name: res[name] for name in MAP_OUTPUTS}
        st = self.stride(v, X, Xg, p, u=u, out=out)
        # dr/dv = r_v + r_u U_v + sum over the map's outputs of r_out d(out)/dv
        names = list(TANGENT_OUTPUTS)
        parts = self.residual_partials()(v, u, X, Xg, p, *[out[name] for name in names], out["status"])
        J = parts[0] + ca.mtimes(parts[1], U_v)
        for P, name in zip(parts[2:], names):
            J = J + ca.mtimes(P, res["d" + name])
        st["J"] = J
        return st

    def residual_partials(self) -> ca.Function:
        """``(v, u, X, X_goal, p, <map outputs>) -> (r_v, r_u, r_<output>...)``: the partial
        derivatives of :meth:`stride`'s residual, the map's outputs held (vectorised)."""
        if self._partials is None:
            n = self.n
            v, u = ca.MX.sym("v", n), ca.MX.sym("u", 3)
            X, Xg, p = ca.MX.sym("X", 2), ca.MX.sym("X_goal", 2), ca.MX.sym("p", 2)
            f = self.map_fn
            outs = {name: ca.MX.sym(name, f.sparsity_out(name)) for name in TANGENT_OUTPUTS + ("status",)}
            full = dict(outs, valid=ca.MX(1))
            r = self.stride(v, X, Xg, p, u=u, out=full)["r"]
            jac = [ca.densify(ca.jacobian(r, v)), ca.densify(ca.jacobian(r, u))]
            jac += [ca.densify(ca.jacobian(r, ca.vec(outs[name]))) for name in TANGENT_OUTPUTS]
            self._partials = ca.Function("deadbeat_residual_partials",
                                         [v, u, X, Xg, p] + [outs[name] for name in TANGENT_OUTPUTS + ("status",)],
                                         jac)
        return self._partials

    def seed(self, X, Xg, p):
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
                               lambda theta: self.latch_edge(X, theta, p))


def _approx_latch_edge(model, map_fn: ca.Function, options: dict) -> ca.Function:
    """SX Function ``(X, theta_td, p) -> L_f`` (m): the latch length below which the
    SLIP AAS' length condition (2.37) acts before the force condition (2.36), for
    ``rho_td = rho0``. With ``liftoff_newton = 0`` the AAS compares the latch with the
    frozen-exponential (2.29) at the force-liftoff time, otherwise with the unfrozen one."""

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

"""The deadbeat's Ipopt fallback: when the code-generatable solve fails (Newton diverged,
or its solution breaks the :class:`~slipcas.control.deadbeat.limits.DeadbeatLimits`), a
small NLP minimises the apex error subject to the limits, and Newton from its optimum
polishes the solution; a goal still not reached to tolerance raises
:class:`~slipcas.control.deadbeat.status.InfeasibleGoal` with the closest reachable apex.
Not code-generatable (Ipopt), so not part of :mod:`~slipcas.control.deadbeat.graph`."""
from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from slipcas.control.deadbeat.equations import DeadbeatEquations
from slipcas.control.deadbeat.graph import CHECK_OUTPUTS, DeadbeatGraph, named
from slipcas.control.deadbeat.status import DeadbeatStatus, InfeasibleGoal

__all__ = ["IpoptFallback", "newton_from", "NLP_COST_SCALE"]

#: scale of the fallback NLP's cost (squared relative apex error), so that Ipopt's default
#: tolerances resolve apex errors of about 1e-6
NLP_COST_SCALE = 1e4


def newton_from(graph: DeadbeatGraph, X, X_goal, p, v0) -> dict:
    """Newton from ``v0`` and the checks, on the VM (the arithmetic of
    ``graph.newton_checked``, in two calls so that the rootfinder's iteration count is
    known): :data:`~slipcas.control.deadbeat.graph.CHECK_OUTPUTS` as float arrays, plus
    ``newton_iterations`` (Newton steps, None if unavailable) and ``jacobians`` (Jacobian
    evaluations of the inverted map: one per step and one more)."""
    rf = graph.newton
    vs = rf(v0, np.concatenate([X, X_goal, p]))
    iterations = newton_iterations(rf)
    res = graph.check(X, X_goal, p, v0, vs)
    out: dict[str, Any] = {k: np.asarray(val.full(), dtype=float).ravel() for k, val in zip(CHECK_OUTPUTS, res)}
    out["newton_iterations"] = iterations
    # fast_newton evaluates residual and Jacobian once per iteration and once more
    out["jacobians"] = None if iterations is None else iterations + 1
    return out


def newton_iterations(f: ca.Function) -> int | None:
    """Newton iterations of the last VM call of the rootfinder ``f`` (None if unavailable)."""
    try:
        stats = f.stats()
    except RuntimeError:
        return None
    for key in ("iter_count", "n_iter"):
        if key in stats:
            return int(stats[key])
    return None


class IpoptFallback:
    """The NLP ``min |X_next - X_goal|^2 / |X_goal|^2`` over the unknowns within the limits
    (TD-SLIP: subject to ``t_f = t_lo``), built on first use.

    Parameters
    ----------
    equations : DeadbeatEquations
        The deadbeat's equations (residual and limit margins).
    graph : DeadbeatGraph
        Its solve graph (Newton and the checks polish the NLP's optimum).
    """

    def __init__(self, equations: DeadbeatEquations, graph: DeadbeatGraph):
        self.equations = equations
        self.graph = graph
        self._nlp: dict | None = None

    def nlp(self) -> dict:
        """``solver`` (a CasADi ``nlpsol``), ``lbx, ubx, lbg, ubg``, built once."""
        if self._nlp is None:
            self._nlp = self._build()
        return self._nlp

    def _build(self) -> dict:
        eq = self.equations
        m, n, L = eq.model, eq.n, eq.limits
        S = eq.sym()
        v = S.sym("v", n)
        X, Xg, p = S.sym("X", 2), S.sym("X_goal", 2), S.sym("p", 2)
        st = eq.stride(v, X, Xg, p)
        f = NLP_COST_SCALE * ca.sumsqr(st["r"][0:2])
        g = [st["margins"]] + ([st["r_t"]] if n == 3 else [])
        nm = st["margins"].numel()
        lbg = [0.0] * nm + ([0.0] if n == 3 else [])
        ubg = [math.inf] * nm + ([0.0] if n == 3 else [])
        opts = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
                "ipopt.max_iter": 150, "ipopt.tol": 1e-12, "ipopt.acceptable_tol": 1e-9,
                "error_on_fail": False, "show_eval_warnings": False}
        if eq.map_kind == "exact":
            opts["ipopt.hessian_approximation"] = "limited-memory"
        solver = ca.nlpsol(f"{m.name}_{eq.map_kind}_deadbeat_nlp", "ipopt",
                           {"x": v, "p": ca.vertcat(X, Xg, p), "f": f, "g": ca.vertcat(*g)}, opts)
        lbx, ubx = m.deadbeat_bounds(L)
        return dict(solver=solver, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)

    def solve(self, X, X_goal, p, v0, newton_reason: str) -> dict:
        """The NLP from ``v0`` (non-finite entries 0, clipped to the bounds), then Newton
        from its optimum: :func:`newton_from`'s outputs when that reaches the goal.

        Raises
        ------
        InfeasibleGoal
            The polish fails: with the NLP's optimum as the closest reachable apex
            (evaluated with the map), or without one when its stride fails too.
        """
        nlp = self.nlp()
        v0 = np.clip(np.where(np.isfinite(v0), v0, 0.0), nlp["lbx"], nlp["ubx"])
        sol = nlp["solver"](x0=v0, p=np.concatenate([X, X_goal, p]), lbx=nlp["lbx"], ubx=nlp["ubx"],
                            lbg=nlp["lbg"], ubg=nlp["ubg"])
        v_nlp = np.asarray(sol["x"].full()).ravel()
        # polish: Newton from the NLP optimum reaches the goal exactly if it is reachable
        out = newton_from(self.graph, X, X_goal, p, v_nlp)
        if int(out["status"][0]) == 0:
            return out
        stride = self.graph.stride
        st = named(stride, stride(v_nlp, X, X_goal, p))
        u = np.asarray(st["u"].full()).ravel()
        X_next = np.asarray(st["X_next"].full()).ravel()
        ok = int(st["status"]) == 0 and np.all(np.isfinite(X_next))
        err = float(np.linalg.norm(X_next - X_goal) / np.linalg.norm(X_goal)) if ok else math.inf
        stats = nlp["solver"].stats()
        reason = (f"Newton: {newton_reason}; NLP ({stats.get('return_status', '?')}) "
                  f"best within limits misses by {err:.3g}; polish: {DeadbeatStatus(int(out['status'][0])).name}")
        if ok:
            raise InfeasibleGoal(reason, X_goal, X_next, u, err)
        raise InfeasibleGoal(reason + " (no valid stride found)", X_goal)

"""Floquet multipliers of the apex map and of closed loops at their goal.

- :func:`floquet`: eigenvalues of ``d map / d X`` at an apex (AD through the inlined map).
- :func:`deadbeat_multipliers`: the closed loop ``X -> plant(X, deadbeat(X, X_goal, p))``
  differentiated at ``X = X_goal``; the deadbeat control is a rootfinder solve, and its
  derivative with respect to ``X`` comes from the implicit function theorem (CasADi
  differentiates its rootfinder that way). With the deadbeat's own map as plant the
  multipliers are zero (one-stride convergence); with another plant they show how model
  mismatch slows it.
- :func:`adaptive_multipliers`: the adaptive controller's closed loop on the stacked state
  ``[z, ydot, k_hat, d_hat]`` (the deadbeat control on the estimate, the plant stride with
  the true parameters, the update law (3.8)), at the goal with ``p_hat = p_true``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from slipcas.analysis.fixed_point import sorted_multipliers
from slipcas.analysis.io import Result
from slipcas.analysis.plots import plot_multipliers
from slipcas.arguments import ArrayLike
from slipcas.backends.inline import inline_call
from slipcas.control.adaptive.update_law import update_function
from slipcas.errors import ArgumentError, Status, error_for_status
from slipcas.figures import PlotTarget, plot_to
from slipcas.maps.return_map import ReturnMap
from slipcas.models.base import as_vector, options_key

if TYPE_CHECKING:  # (matplotlib is imported only to draw)
    from matplotlib.axes import Axes

@dataclass
class FloquetResult(Result):
    """Multipliers of a map (or closed loop) at a point (SI units).

    Attributes
    ----------
    X : numpy.ndarray
        The point: the apex ``[z, ydot]`` (m, m/s), or ``[z, ydot, k_hat, d_hat]`` for the
        adaptive loop.
    J : numpy.ndarray (n, n)
        The Jacobian of the one-stride map there (AD).
    multipliers : numpy.ndarray (n,), complex
        Its eigenvalues, largest modulus first.
    stable : bool
        ``max |multiplier| < 1``.
    residual : float
        ``max |map(X) - X|``: how far the point is from being a fixed point.
    label : str
        What was linearised.
    """

    kind = "floquet"

    X: np.ndarray
    J: np.ndarray
    multipliers: np.ndarray
    stable: bool
    residual: float
    label: str = ""

    def __post_init__(self):
        self.X = np.asarray(self.X, dtype=float)
        self.J = np.asarray(self.J, dtype=float)
        self.multipliers = np.asarray(self.multipliers, dtype=complex)
        self.stable = bool(self.stable)
        self.residual = float(self.residual)

    @property
    def spectral_radius(self) -> float:
        """``max |multiplier|``."""
        return float(np.max(np.abs(self.multipliers)))

    def plot(self, target: PlotTarget = None, *, ax: Axes | None = None) -> Any:
        """The multipliers in the complex plane with the unit circle.

        ``target``: None (a new figure, returned), a file path (.png/.pdf/.svg, written; the
        path returned) or matplotlib axes (drawn into, returned); see :func:`slipcas.figures.plot_to`.
        ``ax=`` is the older name of an axes target."""

        return plot_to(ax if target is None else target,
                       lambda a: plot_multipliers([self.multipliers], ax=a[0], title=self.label), figsize=(4.8, 4.5))


def _result(X, J, Xn, label) -> FloquetResult:
    lam = sorted_multipliers(J)
    return FloquetResult(X=X, J=J, multipliers=lam, stable=bool(np.max(np.abs(lam)) < 1 - 1e-9),
                         residual=float(np.max(np.abs(np.asarray(Xn) - X))), label=label)


def floquet(rmap: ReturnMap, X: ArrayLike, u: ArrayLike, p: ArrayLike) -> FloquetResult:
    """Multipliers of the apex map ``rmap`` at apex ``X`` (m, m/s) under controls ``u``
    and parameters ``p = [k, d]`` (N/m, N s/m): eigenvalues of ``d map / d X`` (AD).

    Raises
    ------
    ArgumentError
        A ``ValueError`` naming a bad argument.
    StepError
        The stride from ``X`` cannot complete.
    """
    X, u, p = rmap.model.check_arguments(X, u, p)
    out = rmap.jacobian_eval(X, u, p, ("X",))
    if out["status"] != Status.OK:
        raise error_for_status(out["status"], {"z": X[0], "ydot": X[1]})
    return _result(X, out["J_X"], out["X_next"], f"{rmap.model.name} {rmap.kind} map")


def _plant_map(model, plant, default_kind: str, default_options: dict):
    """The plant's map Function and a cache key that names it by content (kind, options,
    model class and constants), so equal plants share one closed-loop Function."""
    if plant is None:
        plant = model.map(default_kind, **default_options)
    if not isinstance(plant, ReturnMap):
        raise ArgumentError(f"plant must be a ReturnMap (model.map(...)), got {plant!r}")
    pm = plant.model
    if type(pm) is not type(model) or (pm.m, pm.rho0, pm.g) != (model.m, model.rho0, model.g):
        raise ArgumentError("plant must be a map of the controller's model (same class and constants m, rho0, g)")
    return plant.function, (plant.kind, tuple(sorted(plant.options.items())))


def deadbeat_multipliers(deadbeat, X_goal, p, plant=None) -> FloquetResult:
    """Closed-loop multipliers of a deadbeat controller at its goal.

    The closed loop is ``X -> plant(X, u(X), p)`` with ``u(X) = deadbeat(X, X_goal, p)``;
    its Jacobian at ``X = X_goal`` is ``F_X + F_u du/dX``, with ``du/dX`` by the implicit
    function theorem through the deadbeat's Newton solve (AD of CasADi's rootfinder).

    Parameters
    ----------
    deadbeat : slipcas.control.Deadbeat
        The controller.
    X_goal : array (2,)
        The goal apex ``[z, ydot]`` (m, m/s).
    p : array (2,)
        ``[k, d]`` (N/m, N s/m), known to the controller and the plant.
    plant : ReturnMap, optional
        The stride the loop runs on; default the deadbeat's own map.

    Raises
    ------
    InfeasibleGoal
        The goal cannot be reached from itself.
    """
    model = deadbeat.model
    Xg = as_vector("X_goal", X_goal, 2, ("z", "ydot"))
    p = as_vector("p", p, 2, ("k", "d"))
    u_goal = deadbeat(Xg, Xg, p)  # raises InfeasibleGoal; checks the arguments
    plant_f, plant_key = _plant_map(model, plant, deadbeat.map_kind, deadbeat.map_options)
    key = ("analysis_deadbeat_loop", deadbeat.map_kind, options_key(model, deadbeat.map_kind, deadbeat.map_options),
           deadbeat.limits, plant_key)

    def build():
        X, Xgs, ps = ca.MX.sym("X", 2), ca.MX.sym("X_goal", 2), ca.MX.sym("p", 2)
        u, status = deadbeat.function()(X, Xgs, ps)
        Xn = inline_call(plant_f, [X, u, ps])[0]
        return ca.Function("deadbeat_closed_loop", [X, Xgs, ps], [Xn, ca.jacobian(Xn, X), u, status],
                           ["X", "X_goal", "p"], ["X_next", "J", "u", "status"])

    f = model.cached_function(key, build)
    Xn, J, u, status = f(Xg, Xg, p)
    J = np.asarray(J.full(), dtype=float)
    res = _result(Xg, J, np.asarray(Xn.full()).ravel(), f"deadbeat ({deadbeat.map_kind} map) closed loop at the goal")
    if int(status) != 0:  # the symbolic solve from its own seed did not reach the goal
        raise ArgumentError(f"the deadbeat solve at the goal reported status {int(status)} (u={u_goal.tolist()})")
    return res


def adaptive_multipliers(controller, X_goal, p_true, plant=None) -> FloquetResult:
    """Closed-loop multipliers of an :class:`~slipcas.control.AdaptiveController` at its
    goal, on the stacked state ``[z, ydot, k_hat, d_hat]``.

    One stride of the loop: ``u = deadbeat(X, X_goal, p_hat)``, ``X' = plant(X, u,
    p_true)``, ``p_hat' = update(X, u, X', p_hat)`` (3.8); linearised at ``X = X_goal``,
    ``p_hat = p_true`` (a fixed point of the loop when the predictor is the plant's map).

    Parameters
    ----------
    controller : AdaptiveController
    X_goal : array (2,)
        ``[z, ydot]`` (m, m/s).
    p_true : array (2,)
        The plant's ``[k, d]`` (N/m, N s/m), inside the controller's bounds.
    plant : ReturnMap, optional
        Default: the exact map of the controller's model.
    """
    model = controller.model
    Xg = as_vector("X_goal", X_goal, 2, ("z", "ydot"))
    pt = as_vector("p_true", p_true, 2, ("k", "d"))
    db = controller.deadbeat
    db(Xg, Xg, pt)  # raises InfeasibleGoal
    plant_f, plant_key = _plant_map(model, plant, "exact", {})
    upd = update_function(model, controller.predictor, gain=controller.gain, bounds=controller.bounds,
                          max_rel_step=controller.max_rel_step, rcond=controller.rcond, adapt=controller.adapt,
                          approx_options=controller.approx_options, exact_options=controller.exact_options)
    key = ("analysis_adaptive_loop", db.map_kind, options_key(model, db.map_kind, db.map_options), db.limits,
           controller.predictor, tuple(sorted(controller.approx_options.items())),
           tuple(sorted(controller.exact_options.items())), controller.gain, tuple(np.ravel(controller.bounds)),
           controller.max_rel_step, controller.rcond, controller.adapt, plant_key)

    def build():
        X, ph, Xgs, ps = ca.MX.sym("X", 2), ca.MX.sym("p_hat", 2), ca.MX.sym("X_goal", 2), ca.MX.sym("p", 2)
        u = db.function()(X, Xgs, ph)[0]
        Xn = inline_call(plant_f, [X, u, ps])[0]
        p_new = upd(X, u, Xn, ph)[0]
        s = ca.vertcat(X, ph)
        sn = ca.vertcat(Xn, p_new)
        return ca.Function("adaptive_closed_loop", [s, Xgs, ps], [sn, ca.jacobian(sn, s)],
                           ["s", "X_goal", "p"], ["s_next", "J"])

    f = model.cached_function(key, build)
    s0 = np.concatenate([Xg, pt])
    sn, J = f(s0, Xg, pt)
    return _result(s0, np.asarray(J.full(), dtype=float), np.asarray(sn.full()).ravel(),
                   f"adaptive ({controller.predictor} predictor, {controller.deadbeat_map} deadbeat) closed loop")

"""The adaptive update (3.4)-(3.8): the one implementation of the law and its guards.

:func:`law_function` is the law given the predictor's outputs; :func:`update_function`
(``adaptive_update``, for the study engine and C export) calls it inline after the
predictor, and :meth:`slipcas.control.AdaptiveController.observe` evaluates it (compiled
when the controller's predictor is, else in the CasADi VM) after calling its predictor.
The argument checks (:func:`check_settings`, :func:`check_bounds`) and the default box
(:func:`default_bounds`) live here too. The guards, first failing one wins:

1. ``X`` or ``u`` not finite, the predictor's ``valid`` flag 0 or its apex not finite
   -> ``SKIP_PREDICTION``;
2. ``X_next`` not finite -> ``SKIP_MEASUREMENT``;
3. ``J = dg/dp`` not finite -> ``SKIP_JACOBIAN``;
4. the relative Jacobian ``Js = J diag(max(|p_hat|, 1))`` has singular values
   ``s_max >= s_min`` (closed form for 2 x 2); not adapting -> ``DISABLED``;
   ``s_max == 0`` -> ``SKIP_JACOBIAN``;
5. ``s_min >= rcond s_max``: ``dq = Js^-1 e`` (``UPDATED``), otherwise the damped
   least-squares step ``dq = (Js'Js + lam^2 I)^-1 Js' e``, ``lam = rcond s_max``
   (``DAMPED``);
6. ``step = K_e dq scale``, scaled down as a whole so that no component exceeds
   ``max_rel_step * max(|p_hat|, [0, 1])``; ``p_new = clip(p_hat + step, bounds)``.

Before all of these, the checks :class:`~slipcas.control.AdaptiveController` makes when it
is constructed (where it raises ``ValueError``), so that generated C gets them too:

0. ``bounds`` not finite, or not ``0 < k_min < k_max`` and ``0 <= d_min < d_max``
   -> ``INVALID_BOUNDS``; ``p_hat`` not finite or outside the bounds (the controller's
   estimate always lies inside them) -> ``INVALID_ESTIMATE``.

Whenever an update is skipped or refused ``p_new = p_hat``. No Ipopt, no Python callbacks: the
predictor maps use ``fast_newton`` only, so the Function exports to C with
``casadi.CodeGenerator`` (see :mod:`slipcas.backends.compiled`).
"""
from __future__ import annotations

import math
from typing import Any, Sequence

import casadi as ca
import numpy as np

from slipcas.arguments import ArrayLike
from slipcas.backends.inline import inline_call
from slipcas.errors import StatusCode, describe
from slipcas.maps.hybrid import finite_all
from slipcas.models.base import options_key
from slipcas.models.registry import _BUILTIN, model_class
from slipcas.vocabulary import renamed_argument

__all__ = [
    "UpdateStatus", "STATUS_TEXT", "update_function", "law_function", "packed_law_function", "default_bounds",
    "check_bounds", "check_predictor",
    "check_settings", "predictor_function", "DEFAULT_MAP_OPTIONS",
]

#: AAS options used when ``approx_options`` is None. TD-SLIP takes the liftoff rate from the
#: end-of-stance momentum: with the thesis' variant the AAS closed loop at K_e = 0.5 shows
#: a growing period-2 oscillation (SSE_a 0.39 % after 15 adapted strides, fig3.10 setup,
#: scipy plant), with ``"end"`` it converges (4e-4 %).
#: the built-in models' :attr:`~slipcas.models.base.HopperModel.default_approx_options`, by name
#: (kept for callers that look them up by name; the models own them)
DEFAULT_MAP_OPTIONS: dict[str, dict[str, Any]] = {
    name: dict(model_class(name).default_approx_options) for name in _BUILTIN
}

#: update outcomes reported in :attr:`slipcas.control.adaptive.UpdateInfo.status`
UPDATED = "updated"
DAMPED = "damped"
DISABLED = "disabled"
SKIP_MEASUREMENT = "skipped: measured apex not finite"
SKIP_PREDICTION = "skipped: prediction failed"
SKIP_JACOBIAN = "skipped: Jacobian not finite"


class UpdateStatus(StatusCode):
    """``status`` output of ``adaptive_update`` (the :class:`UpdateInfo` statuses)."""

    UPDATED = 0
    DAMPED = 1
    DISABLED = 2
    SKIP_MEASUREMENT = 3
    SKIP_PREDICTION = 4
    SKIP_JACOBIAN = 5
    INVALID_BOUNDS = 6
    INVALID_ESTIMATE = 7


#: what each :class:`UpdateStatus` means
UPDATE_STATUS_MEANING = {
    "UPDATED": "plain update (3.8) applied",
    "DAMPED": "ill-conditioned Jacobian: damped least-squares step applied",
    "DISABLED": "prediction only, estimate unchanged",
    "SKIP_MEASUREMENT": "X_next not finite: estimate unchanged",
    "SKIP_PREDICTION": "X or u not finite, or the prediction failed: estimate unchanged",
    "SKIP_JACOBIAN": "Jacobian not finite or zero: estimate unchanged",
    "INVALID_BOUNDS": "bounds not finite or not 0 < k_min < k_max, 0 <= d_min < d_max: estimate "
                      "unchanged",
    "INVALID_ESTIMATE": "p_hat not finite or outside the bounds: estimate unchanged",
}
describe(UpdateStatus, UPDATE_STATUS_MEANING)


#: texts of the statuses the Python controller has no counterpart for (it raises
#: ``ValueError`` at construction instead)
INVALID_BOUNDS = "invalid_bounds"
INVALID_ESTIMATE = "invalid_estimate"


#: status code -> :attr:`slipcas.control.adaptive.UpdateInfo.status` text
STATUS_TEXT: dict[int, str] = {
    UpdateStatus.UPDATED: UPDATED,
    UpdateStatus.DAMPED: DAMPED,
    UpdateStatus.DISABLED: DISABLED,
    UpdateStatus.SKIP_MEASUREMENT: SKIP_MEASUREMENT,
    UpdateStatus.SKIP_PREDICTION: SKIP_PREDICTION,
    UpdateStatus.SKIP_JACOBIAN: SKIP_JACOBIAN,
    UpdateStatus.INVALID_BOUNDS: INVALID_BOUNDS,
    UpdateStatus.INVALID_ESTIMATE: INVALID_ESTIMATE,
}


#: default box of the estimate relative to ``p0 = [k0, d0]``: ``k`` in
#: ``[K_MIN_FACTOR k0, K_MAX_FACTOR k0]``, ``d`` in ``[0, D_MAX_FACTOR max(d0, D_MAX_FLOOR)]``
K_MIN_FACTOR, K_MAX_FACTOR, D_MAX_FACTOR, D_MAX_FLOOR = 0.01, 100.0, 100.0, 1.0

#: the predictor's stand-in inputs when ``X`` or ``u`` is not finite (its outputs are then
#: discarded): a NaN never enters its Newton solves
_SAFE_X = (1.0, 1.0)


def default_bounds(p0: ArrayLike) -> np.ndarray:
    """The controller's default box for an initial estimate ``p0 = [k, d]``:
    ``k`` in ``[0.01 k0, 100 k0]`` (N/m), ``d`` in ``[0, 100 max(d0, 1)]`` (N s/m).

    Returns
    -------
    numpy.ndarray (2, 2)
        ``[[k_min, k_max], [d_min, d_max]]``.
    """
    p0 = np.asarray(p0, dtype=float).reshape(-1)
    return np.array([[K_MIN_FACTOR * p0[0], K_MAX_FACTOR * p0[0]],
                     [0.0, D_MAX_FACTOR * max(p0[1], D_MAX_FLOOR)]])


def check_bounds(bounds) -> np.ndarray:
    """``bounds`` as a (2, 2) array, or :class:`ValueError` naming ``bounds``.

    Parameters
    ----------
    bounds : ((k_min, k_max), (d_min, d_max))
        Box of the estimate (N/m, N s/m); finite, ``0 < k_min < k_max`` and
        ``0 <= d_min < d_max``.

    Returns
    -------
    numpy.ndarray (2, 2)
    """
    b = np.asarray(bounds, dtype=float)
    if b.shape != (2, 2) or not np.all(np.isfinite(b)):
        raise ValueError(f"bounds must be ((k_min, k_max), (d_min, d_max)), finite, got {bounds!r}")
    if not (0 < b[0, 0] < b[0, 1]) or not (0 <= b[1, 0] < b[1, 1]):
        raise ValueError(f"bounds must have 0 < k_min < k_max and 0 <= d_min < d_max, got {bounds!r}")
    return b


def check_predictor(predictor: str, name: str = "predictor") -> str:
    """``predictor`` if it is ``"approx"`` or ``"exact"``, else :class:`ValueError` naming ``name``."""
    if predictor not in ("approx", "exact"):
        raise ValueError(f"{name} must be 'approx' or 'exact', got {predictor!r}")
    return predictor


def check_settings(gain: float, max_rel_step: float, rcond: float) -> tuple[float, float, float]:
    """The update's settings as floats, or :class:`ValueError` naming the bad one.

    Parameters
    ----------
    gain : float
        ``K_e`` of (3.8), in (0, 1].
    max_rel_step : float
        Cap on one update relative to the estimate, > 0.
    rcond : float
        Relative singular-value threshold for the damped step, in (0, 1).

    Returns
    -------
    (gain, max_rel_step, rcond) : tuple of float
    """
    gain = float(gain)
    if not (math.isfinite(gain) and 0 < gain <= 1):
        raise ValueError(f"gain (K_e) must lie in (0, 1], got {gain}")
    if not (math.isfinite(max_rel_step) and max_rel_step > 0):
        raise ValueError(f"max_rel_step must be positive, got {max_rel_step}")
    if not (math.isfinite(rcond) and 0 < rcond < 1):
        raise ValueError(f"rcond must lie in (0, 1), got {rcond}")
    return gain, float(max_rel_step), float(rcond)


def predictor_function(model, kind: str, tangent_directions: int | None = None, **map_options: Any) -> ca.Function:
    """The Function ``(X, u, p) -> (X_pred, J, valid)`` of a map, cached on ``model``.

    Parameters
    ----------
    model : HopperModel
        :class:`~slipcas.Slip` or :class:`~slipcas.TdSlip`.
    kind : {"approx", "exact"}
        ``model.approx_map(**map_options)`` (AAS) or ``model.exact_map(**map_options)``
        (ESM).
    tangent_directions : int, optional
        Exact map: ``J`` from the map's tangent of at least this many directions
        (:meth:`ReturnMap.jacobian` ``directions``; the same numbers), for code generation.
    **map_options
        Passed to the map builder.

    Returns
    -------
    casadi.Function
        ``X_pred`` (2,), ``J = d X_pred / d p`` (2 x 2) by AD and ``valid`` (1/0).
    """
    check_predictor(kind)

    def build() -> ca.Function:
        # the map's public Jacobian (slipcas.maps.return_map: the inlined map, only the p block)
        jac = model.map(kind, **map_options).jacobian(("p",), directions=tangent_directions)
        X, u, p = ca.MX.sym("X", 2), ca.MX.sym("u", 3), ca.MX.sym("p", 2)
        Xn, J, valid, _ = inline_call(jac, [X, u, p])
        return ca.Function(
            f"{model.name}_{kind}_predictor", [X, u, p], [Xn, J, valid],
            ["X", "u", "p"], ["X_pred", "J", "valid"],
        )

    key = ("adaptive_predictor", kind, options_key(model, kind, map_options))
    return model.cached_function(key + (() if tangent_directions is None else (tangent_directions,)), build)


def limit_step(p, step, max_rel_step, lo, hi):
    """The step cap and box of every estimator: ``step`` scaled down as a whole so that no
    component exceeds ``max_rel_step * max(|p|, [0, 1])``, then ``p + step`` clipped to
    ``[lo, hi]``. Returns ``(step, p_new, limited)``, ``limited`` 1 when capped or clipped."""
    cap = max_rel_step * ca.fmax(ca.fabs(p), ca.DM([0.0, 1.0]))
    ratio = ca.mmax(ca.fabs(step) / cap)
    capped = ratio > 1
    step = ca.if_else(capped, step / ratio, step)
    new = p + step
    clipped = ca.fmin(ca.fmax(new, lo), hi)
    was_clipped = ca.logic_or(clipped[0] != new[0], clipped[1] != new[1])
    return step, clipped, ca.logic_or(capped, was_clipped)


def _solve2(A: ca.MX, b: ca.MX) -> ca.MX:
    """``A^-1 b`` for a 2 x 2 ``A`` by Cramer's rule."""
    det = A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0]
    return ca.vertcat(A[1, 1] * b[0] - A[0, 1] * b[1], A[0, 0] * b[1] - A[1, 0] * b[0]) / det


def _singular_values(A: ca.MX) -> tuple[ca.MX, ca.MX]:
    """Closed-form singular values ``(s_max, s_min)`` of a 2 x 2 matrix."""
    q1 = ca.sqrt((A[0, 0] + A[1, 1]) ** 2 + (A[1, 0] - A[0, 1]) ** 2)
    q2 = ca.sqrt((A[0, 0] - A[1, 1]) ** 2 + (A[1, 0] + A[0, 1]) ** 2)
    return (q1 + q2) / 2, ca.fabs(q1 - q2) / 2


#: inputs and outputs of :func:`law_function`
LAW_INPUTS = ["X", "u", "pred_X", "pred_J", "pred_valid", "X_next", "p_hat", "bounds", "gain", "max_rel_step",
              "rcond", "adapt"]
UPDATE_OUTPUTS = ["p_new", "e", "J", "status", "X_pred", "cond", "damping", "step", "limited"]

_LAW: list[ca.Function] = []


def law_function() -> ca.Function:
    """The update (3.8) and its guards given the predictor's outputs: the one copy of the
    law, used inline by :func:`update_function` (``adaptive_update``) and called by
    :meth:`slipcas.control.AdaptiveController.observe` (VM or compiled).

    Returns
    -------
    casadi.Function
        ``adaptive_update_law`` with inputs ``X`` (2), ``u`` (3) (only checked for
        finiteness), ``pred_X`` (2), ``pred_J`` (2 x 2), ``pred_valid`` (1) (the predictor's outputs
        at ``X, u, p_hat``; ignored when ``X`` or ``u`` is not finite), ``X_next`` (2),
        ``p_hat`` (2), ``bounds`` (2 x 2), ``gain``, ``max_rel_step``, ``rcond`` and
        ``adapt`` (1/0), and the outputs of ``adaptive_update``. Built once per process.
    """
    if not _LAW:
        _LAW.append(_build_law())
    return _LAW[0]


_PACKED: list[ca.Function] = []


def packed_law_function() -> ca.Function:
    """:func:`law_function` with its inputs stacked into one vector ``args`` and its outputs
    into one vector ``outs`` (each matrix column-major, in the order of
    :data:`LAW_INPUTS` and :data:`UPDATE_OUTPUTS`): one conversion per call instead of 21,
    so that calling it from Python costs less than the numpy arithmetic it replaces.
    Expanded to SX once per process."""
    if not _PACKED:
        law = law_function()
        sizes = [law.sparsity_in(i).shape for i in range(law.n_in())]
        V = ca.MX.sym("args", sum(r * c for r, c in sizes))
        parts, k = [], 0
        for r, c in sizes:
            parts.append(ca.reshape(V[k:k + r * c], r, c))
            k += r * c
        outs = law.call(parts, True)
        packed = ca.Function("adaptive_update_law_packed", [V], [ca.vertcat(*[ca.vec(o) for o in outs])],
                             ["args"], ["outs"])
        _PACKED.append(packed.expand())
    return _PACKED[0]


def _build_law() -> ca.Function:
    X, u, X_pred, J = ca.MX.sym("X", 2), ca.MX.sym("u", 3), ca.MX.sym("X_pred", 2), ca.MX.sym("J", 2, 2)
    valid, Xn, p, B = ca.MX.sym("valid"), ca.MX.sym("X_next", 2), ca.MX.sym("p_hat", 2), ca.MX.sym("bounds", 2, 2)
    gain, max_rel_step, rcond, adapt = (ca.MX.sym(n) for n in LAW_INPUTS[8:])
    lo, hi = B[:, 0], B[:, 1]
    # the constructor's checks of AdaptiveController (check_bounds, p0), as statuses
    bounds_ok = ca.logic_and(
        finite_all(ca.vec(B)),
        ca.logic_and(ca.logic_and(0 < B[0, 0], B[0, 0] < B[0, 1]),
                     ca.logic_and(0 <= B[1, 0], B[1, 0] < B[1, 1])),
    )
    estimate_ok = ca.logic_and(
        finite_all(p),
        ca.logic_and(ca.logic_and(lo[0] <= p[0], p[0] <= hi[0]), ca.logic_and(lo[1] <= p[1], p[1] <= hi[1])),
    )

    in_ok = finite_all(ca.vertcat(X, u))
    nan2 = ca.DM([math.nan, math.nan])
    pred_ok = ca.logic_and(in_ok, ca.logic_and(valid == 1, finite_all(X_pred)))
    meas_ok = finite_all(Xn)
    jac_ok = finite_all(ca.vec(J))
    e = Xn - X_pred

    scale = ca.fmax(ca.fabs(p), 1.0)
    Js = ca.horzcat(J[:, 0] * scale[0], J[:, 1] * scale[1])
    s_max, s_min = _singular_values(Js)
    cond = ca.if_else(s_min > 0, s_max / s_min, math.inf)
    plain = s_min >= rcond * s_max
    lam = rcond * s_max
    dq_plain = _solve2(Js, e)
    dq_damped = _solve2(ca.mtimes(Js.T, Js) + lam**2 * ca.DM.eye(2), ca.mtimes(Js.T, e))
    dq = ca.if_else(plain, dq_plain, dq_damped)
    step = gain * dq * scale
    step, clipped, limited = limit_step(p, step, max_rel_step, lo, hi)
    new_ok = finite_all(clipped)

    # the status chain, first failing check wins
    U, D, DIS = int(UpdateStatus.UPDATED), int(UpdateStatus.DAMPED), int(UpdateStatus.DISABLED)
    SM, SP, SJ = (int(UpdateStatus.SKIP_MEASUREMENT), int(UpdateStatus.SKIP_PREDICTION),
                  int(UpdateStatus.SKIP_JACOBIAN))
    status = ca.if_else(plain, U, D)
    status = ca.if_else(new_ok, status, SJ)
    status = ca.if_else(s_max == 0, SJ, status)
    status = ca.if_else(adapt == 1, status, DIS)
    status = ca.if_else(jac_ok, status, SJ)
    status = ca.if_else(meas_ok, status, SM)
    status = ca.if_else(pred_ok, status, SP)
    status = ca.if_else(estimate_ok, status, int(UpdateStatus.INVALID_ESTIMATE))
    status = ca.if_else(bounds_ok, status, int(UpdateStatus.INVALID_BOUNDS))

    applied = ca.logic_or(status == U, status == D)
    p_new = ca.if_else(applied, clipped, p)
    has_e = ca.logic_and(pred_ok, meas_ok)
    has_cond = ca.logic_and(has_e, jac_ok)
    out = [
        p_new,
        ca.if_else(has_e, e, nan2),
        ca.if_else(in_ok, J, ca.DM.nan(2, 2)),
        status,
        ca.if_else(in_ok, X_pred, nan2),
        ca.if_else(has_cond, cond, math.nan),
        ca.if_else(ca.logic_and(applied, ca.logic_not(plain)), lam, 0.0),
        p_new - p,
        ca.if_else(applied, limited, 0),
    ]
    inputs = [X, u, X_pred, J, valid, Xn, p, B, gain, max_rel_step, rcond, adapt]
    return ca.Function("adaptive_update_law", inputs, out, LAW_INPUTS, UPDATE_OUTPUTS)


def update_function(
    model,
    predictor: str = "approx",
    gain: float = 0.5,
    bounds: Sequence[Sequence[float]] | None = None,
    max_rel_step: float = 0.5,
    rcond: float = 1e-6,
    adapt: bool = True,
    approx_options: dict | None = None,
    exact_options: dict | None = None,
    map_options: dict | None = None,
    tangent_directions: int | None = None,
) -> ca.Function:
    """The update of :meth:`AdaptiveController.observe` as a ``casadi.Function``.

    Parameters
    ----------
    model : HopperModel
        :class:`~slipcas.Slip` or :class:`~slipcas.TdSlip`.
    predictor : {"approx", "exact"}
        The predictor ``g`` of (3.4): the AAS map or the exact map (ESM).
    gain : float
        ``K_e`` of (3.8), in (0, 1].
    bounds : ((k_min, k_max), (d_min, d_max)), optional
        Box for the estimate (N/m, N s/m), built in as constants. When None (default)
        the Function takes it as a fifth input ``bounds`` (2 x 2, rows ``k, d``, columns
        ``min, max``), because the controller's default box depends on the initial
        estimate (:func:`default_bounds`).
    max_rel_step, rcond : float
        As for :class:`~slipcas.control.AdaptiveController`.
    adapt : bool
        False: predict and report only (status ``DISABLED``, ``p_new = p_hat``), the
        non-adaptive configuration.
    approx_options, exact_options : dict, optional
        Options of the AAS map (default: the model's ``default_approx_options``) or of
        the exact map (e.g. ``{"steps": 8}``), as for the controller.
    map_options : dict, optional
        Deprecated name of ``approx_options``.
    tangent_directions : int, optional
        Exact predictor: its Jacobian from the map's tangent of at least this many
        directions (:func:`predictor_function`); the C export of the exact controller
        passes the deadbeat's number of unknowns, so the two share one tangent's code.

    Returns
    -------
    casadi.Function
        ``adaptive_update`` with inputs ``X`` (2, m, m/s), ``u`` (3), ``X_next`` (2,
        measured apex), ``p_hat`` (2, N/m, N s/m) [, ``bounds`` (2 x 2)] and outputs
        ``p_new`` (2), ``e`` (2, prediction error ``X_next - X_pred``; NaN when the
        prediction failed), ``J`` (2 x 2, ``dg/dp``), ``status`` (:class:`UpdateStatus`),
        ``X_pred`` (2), ``cond`` (condition number of ``Js``; inf if singular),
        ``damping`` (``lam``, 0 for a plain step), ``step`` (``p_new - p_hat``),
        ``limited`` (1 when capped or clipped).
    """
    check_predictor(predictor)
    gain, max_rel_step, rcond = check_settings(gain, max_rel_step, rcond)
    if map_options is not None:
        renamed_argument("update_function", "map_options", "approx_options")
        approx_options = map_options if approx_options is None else approx_options
    if approx_options is None:
        approx_options = dict(model.default_approx_options)
    opts = dict(approx_options) if predictor == "approx" else dict(exact_options or {})
    if bounds is not None:
        check_bounds(bounds)
    key: tuple = ("update_law", predictor, options_key(model, predictor, opts), gain, None if bounds is None
           else tuple(np.asarray(bounds, dtype=float).ravel()), max_rel_step, rcond, bool(adapt))
    if tangent_directions is not None and predictor == "exact":
        key += (("tangent_directions", int(tangent_directions)),)
        opts = {**opts, "tangent_directions": int(tangent_directions)}

    def build() -> ca.Function:
        return _build(model, predictor, opts, gain, bounds, max_rel_step, rcond, bool(adapt))

    return model.cached_function(key, build)


def _build(model, predictor: str, opts: dict[str, Any], gain: float, bounds, max_rel_step: float,
           rcond: float, adapt: bool) -> ca.Function:
    pred = predictor_function(model, predictor, **opts)
    X, u, Xn, p = ca.MX.sym("X", 2), ca.MX.sym("u", 3), ca.MX.sym("X_next", 2), ca.MX.sym("p_hat", 2)
    inputs, names = [X, u, Xn, p], ["X", "u", "X_next", "p_hat"]
    if bounds is None:
        B = ca.MX.sym("bounds", 2, 2)
        inputs.append(B)
        names.append("bounds")
    else:
        B = ca.MX(ca.DM(np.asarray(bounds, dtype=float)))
    in_ok = finite_all(ca.vertcat(X, u))
    Xs = ca.if_else(in_ok, X, ca.DM(list(_SAFE_X)))
    us = ca.if_else(in_ok, u, ca.DM([0.0, model.rho0, model.rho0]))
    X_pred, J, valid = pred(Xs, us, p)
    settings = [ca.MX(v) for v in (gain, max_rel_step, rcond, float(adapt))]
    out = law_function().call([X, u, X_pred, J, valid, Xn, p, B, *settings], True)
    return ca.Function("adaptive_update", inputs, out, names, UPDATE_OUTPUTS)

"""The promise of every exported function, enforced in the graph: **status 0 means every
output is finite**, and the outputs a firmware copies without looking (the control ``u``,
the estimate ``p_new``, its covariance ``P_new``) are finite on every status.

Extreme inputs that are still "valid" (``k = 1e300``, a denormal ``g``, one window sample
of ``1e300``) can overflow inside a computation whose own checks pass; NaN or inf inputs
of an estimate pass straight through "estimate unchanged". :func:`guard` wraps an
export's Function so that:

* if the status is 0 but an output is not finite, the status becomes the table's
  not-finite code (:func:`not_finite_status`: ``SOLVER_FAILED`` for a map, ``NOT_FINITE``
  for the deadbeat and the apex estimate, ``SKIP_PREDICTION`` (estimate unchanged) for the
  updates, ``INVALID`` for the vertical-hop model);
* ``u`` is the fallback control whenever the status is not 0 or ``u`` is not finite;
* a ``p_new`` that is not finite is ``p_hat``, or, where that is not finite either, the
  model's reference estimate (:func:`safe_estimate`); ``P_new`` likewise with ``P`` and
  :func:`~slipcas.control.adaptive.estimators.default_covariance` of that estimate. With a
  guarded update ``p_new`` therefore equals ``p_hat`` whenever the status says
  "estimate unchanged".

Documented NaN sentinels stay (``v`` after a failed deadbeat, ``e`` and ``cond`` of a
skipped update): they come with a non-zero status.
"""
from __future__ import annotations

import casadi as ca

from slipcas.codegen.defaults import example_defaults
from slipcas.codegen.status import not_finite_status
from slipcas.control.adaptive.estimators import default_covariance
from slipcas.maps.hybrid import finite_all

__all__ = ["not_finite_status", "guard", "safe_estimate"]


def safe_estimate(model) -> list[float]:
    """A finite ``[k (N/m), d (N s/m)]`` for a ``p_new`` whose ``p_hat`` was not finite:
    the centre of the model's reference range (thesis Table 3.1 / 3.3, scaled to its
    constants; TD-SLIP ``[4800, 9]``)."""
    return [float(v) for v in example_defaults(model)["p_true"]]


def _first_finite(*candidates):
    """The first of ``candidates`` whose entries are all finite (the last one otherwise)."""
    out = candidates[-1]
    for c in reversed(candidates[:-1]):
        out = ca.if_else(finite_all(c), c, out)
    return out


def guard(function: ca.Function, table: str, model, fallback_control=None) -> ca.Function:
    """``function`` (an export: dense outputs, the last one ``status``) with the finite
    promise of the module docstring enforced; same name, inputs and outputs."""
    ins = [ca.MX.sym(function.name_in(i), function.sparsity_in(i)) for i in range(function.n_in())]
    names_in = list(function.name_in())
    outs = dict(zip(function.name_out(), function.call(ins)))
    status = outs["status"]
    values = [outs[n] for n in function.name_out() if n != "status"]
    status = ca.if_else(ca.logic_and(status == 0, ca.logic_not(finite_all(*values))), not_finite_status()[table],
                        status)
    arg = dict(zip(names_in, ins))
    if "u" in outs and fallback_control is not None:
        fb = ca.DM(list(fallback_control))
        outs["u"] = ca.if_else(ca.logic_and(status == 0, finite_all(outs["u"])), outs["u"], fb)
    if "p_new" in outs:
        p_hat = arg.get("p_hat")
        cands = [outs["p_new"]] + ([p_hat] if p_hat is not None else []) + [ca.DM(safe_estimate(model))]
        outs["p_new"] = _first_finite(*cands)
    if "P_new" in outs:
        P_in = arg.get("P")
        cands = [outs["P_new"]] + ([P_in] if P_in is not None else []) + [ca.DM(default_covariance(safe_estimate(model)))]
        outs["P_new"] = _first_finite(*cands)
    outs["status"] = status
    return ca.Function(function.name(), ins, [outs[n] for n in function.name_out()], names_in,
                       list(function.name_out()))

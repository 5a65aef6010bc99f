"""Calling a return map inside a larger symbolic expression, inlined.

A plain call ``f(X, u, p)`` of an MX Function puts one *call node* into the outer
graph. Differentiating through a call node makes CasADi build ``f``'s forward or
reverse derivative Function, which takes only ``f``'s inputs and outputs and so has to
evaluate ``f``'s intermediate values (its event times, its stance segments, its
Newton iterations) a second time. Inlining the call copies ``f``'s expression graph
into the outer one instead: the nominal values are computed once and the derivative
reuses them. For the exact map this makes a Jacobian about 25 % cheaper, and a deadbeat
solve over it 20-40 % cheaper (its Newton iterations differentiate the map; measured with
``benchmarks/exact_map.py`` and ``benchmarks/deadbeat.py``).
"""
from __future__ import annotations

from typing import Sequence

import casadi as ca


def inline_call(f: ca.Function, args: Sequence) -> list:
    """Outputs of ``f`` at symbolic ``args``, with ``f``'s graph inlined.

    Parameters
    ----------
    f : casadi.Function
        Any Function; an SX Function called with SX arguments is inlined anyway.
    args : sequence
        One symbolic (MX or SX) expression per input of ``f``, in order.

    Returns
    -------
    list
        One expression per output of ``f``.
    """
    args = list(args)
    if len(args) != f.n_in():
        raise ValueError(f"{f.name()} takes {f.n_in()} inputs, got {len(args)}")
    if not any(isinstance(a, ca.MX) for a in args):
        return list(f.call(args))
    return list(f.call([ca.MX(a) for a in args], True, False))

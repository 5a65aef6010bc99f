"""Fixed-step explicit Runge-Kutta integration as CasADi expressions.

The stance of every map is integrated with the 8th-order DOP853 tableau used at a
*fixed* number of steps over a segment whose duration is an unknown of the map: the
independent variable is scaled to ``s in [0, 1]``, ``t = t0 + s*T``.  The result is a
plain expression graph: CasADi differentiates it exactly (forward and reverse) and
exports it to C, which adaptive integrators (cvodes, idas) cannot do.
"""
from __future__ import annotations

from typing import Callable

import casadi as ca

from slipcas.maps.tableau import N_STAGES, A, B, C

Rhs = Callable[[ca.SX, ca.SX], ca.SX]


def rk8_step(rhs: Rhs, x: ca.SX, t: ca.SX, h: ca.SX) -> ca.SX:
    """One explicit 8th-order Runge-Kutta step of ``x' = rhs(t, x)``.

    Parameters
    ----------
    rhs : callable
        ``rhs(t, x)`` returning the time derivative as a CasADi expression.
    x, t, h : casadi.SX
        State, time at the start of the step (s), and step length (s).
    """
    k: list[ca.SX] = []
    for i in range(N_STAGES):
        xi = x
        for j, a in enumerate(A[i]):
            if a != 0.0:
                xi = xi + h * a * k[j]
        k.append(rhs(t + C[i] * h, xi))
    out = x
    for b, ki in zip(B, k):
        if b != 0.0:
            out = out + h * b * ki
    return out


def integrate_fixed(rhs: Rhs, x0: ca.SX, t0: ca.SX, duration: ca.SX, steps: int) -> list[ca.SX]:
    """Integrate over ``[t0, t0 + duration]`` in ``steps`` equal steps.

    Returns the list of states at the ``steps + 1`` nodes (the first is ``x0``).
    A zero duration is allowed and returns ``x0`` at every node.
    """
    h = duration / steps
    nodes = [x0]
    x = x0
    for i in range(steps):
        x = rk8_step(rhs, x, t0 + i * h, h)
        nodes.append(x)
    return nodes

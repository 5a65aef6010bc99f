"""Energy balance seeds of the deadbeat solve (thesis (3.10)-(3.12), (3.19)-(3.22)) and
the SLIP signed leg command.

All functions take CasADi expressions (SX or MX) and return expressions, SI units.

The SLIP leg command is one signed length ``s`` (m):

* ``s >= 0`` injects energy: ``rho_td = rho0 - s``, ``rho_lo = rho0``;
* ``s < 0`` removes energy: ``rho_td = rho0``, ``rho_lo = L_f + s``, where ``L_f`` is the
  leg length at which the chosen map lifts off by the force condition (2.34) when the
  latch is not used (``rho_lo = rho0``). With damping ``L_f < rho0``: a latch length in
  ``[L_f, rho0]`` changes nothing (a flat map, a singular Newton step), so measuring
  ``rho_lo`` from ``L_f`` makes the map continuous and strictly monotone in ``s``
  through ``s = 0``; the two branches meet at the same stride and there is no
  switching logic to chatter.
"""
from __future__ import annotations

import math

import casadi as ca


def apex_energy(model, X):
    """Mechanical energy at apex ``m g z + m ydot**2/2`` (J)."""
    return model.m * model.g * X[0] + 0.5 * model.m * X[1] ** 2


def neutral_angle_guess(model, X, p):
    """First guess of the symmetric-stride touchdown angle (rad): the hip travels
    ``ydot t_s`` during a stance of half a natural period ``t_s = pi sqrt(m/k)``,
    symmetric about the vertical."""
    t_s = math.pi * ca.sqrt(model.m / p[0])
    ratio = ca.fmin(X[1] * t_s / (2 * model.rho0), 0.8)
    return -ca.asin(ratio)


def slip_controls(model, theta, s, latch_edge):
    """SLIP controls ``[theta_td, rho_td, rho_lo]`` (rad, m, m) from the signed command
    ``s`` (m) and the force-liftoff leg length ``latch_edge`` (m)."""
    rho0 = model.rho0
    rho_td = ca.if_else(s >= 0, rho0 - s, rho0)
    rho_lo = ca.if_else(s >= 0, rho0, latch_edge + s)
    return ca.vertcat(theta, rho_td, rho_lo)


def slip_command_seed(model, k, dE, latch_edge):
    """Signed leg command (m) from the energy balance (3.10): ``dE`` (J) is the energy
    the stride must gain relative to the same stride with ``s = 0`` (which already
    pays the damping loss (3.12) and the spring energy left at force liftoff).

    Inject ``k s**2/2 = dE``; remove by latching shorter than ``latch_edge``, leaving
    ``k((rho0-rho_lo)**2 - (rho0-latch_edge)**2)/2 = -dE`` in the leg.
    """
    inject = ca.sqrt(2 * ca.fmax(dE, 0) / k)
    a = model.rho0 - latch_edge
    remove = a - ca.sqrt(a**2 + 2 * ca.fmax(-dE, 0) / k)
    return ca.if_else(dE >= 0, inject, remove)


def tdslip_torque_seed(dE, dtheta):
    """Ramp amplitude (N m) from (3.22): the ramp ``tau0 (1 - t/t_f)`` with ``t_f = t_lo``
    does work ``~ tau0 dtheta/2`` at a constant leg rate over the stance sweep
    ``dtheta`` (rad); ``dE`` (J) is the energy to supply beyond the unactuated stride
    (whose losses are (3.19)-(3.21))."""
    return 2 * dE / ca.fmax(dtheta, 0.05)

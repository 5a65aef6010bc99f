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

from slipcas.models.slip import slip_command_seed, slip_controls
from slipcas.models.tdslip import tdslip_torque_seed

__all__ = ["apex_energy", "neutral_angle_guess", "slip_command_seed", "slip_controls", "tdslip_torque_seed"]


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

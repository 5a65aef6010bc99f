"""The damped SLIP with leg-length control (LLC)."""
from __future__ import annotations

import casadi as ca
import numpy as np

from slipcas.errors import ArgumentError
from slipcas.model import HopperModel


class Slip(HopperModel):
    """Damped SLIP with leg-length control.

    Controls ``u = [theta_td, rho_td, rho_lo]`` (rad, m, m). In flight the leg is held at
    ``rho_td <= rho0`` (spring pre-compressed); touchdown when the hip height equals
    ``rho_td*cos(theta_td)`` while descending, and the pre-load is released. During
    decompression the leg latches at ``rho_lo``: liftoff is the first instant after
    bottom at which the leg force ``k(rho0-rho) - d rho_d`` falls to 0 (2.34) or ``rho``
    reaches ``rho_lo`` (2.35).

    Parameters
    ----------
    m : float
        Body mass (kg), default 1 (thesis Table 3.1).
    rho0 : float
        Leg rest length (m), default 1 (assumed; the thesis does not state it).
    g : float
        Gravity (m/s^2).
    """

    name = "slip"
    control_names = ("theta_td", "rho_td", "rho_lo")
    control_units = ("rad", "m", "m")
    ranges = {
        "z": (1.25, 1.75),
        "ydot": (1.25, 2.75),
        "k": (800.0, 2000.0),
        "d": (3.0, 15.0),
    }

    def __init__(self, m: float = 1.0, rho0: float = 1.0, g: float = 9.81):
        super().__init__(m=m, rho0=rho0, g=g)

    def touchdown_length(self, u):
        return u[1]

    def liftoff_residual(self, x, u, p):
        force_len = (self.rho0 - x[2]) - p[1] / p[0] * x[3]
        return ca.fmin(force_len, u[2] - x[2])

    def argument_ok(self, u, p):
        return ca.logic_and(
            ca.logic_and(p[0] > 0, p[1] >= 0),
            ca.logic_and(
                ca.logic_and(u[1] > 0, u[1] <= self.rho0),
                ca.logic_and(ca.logic_and(u[2] > 0, u[2] <= self.rho0), ca.fabs(u[0]) < np.pi / 2),
            ),
        )

    def _check_controls(self, u: np.ndarray) -> None:
        for i, label in ((1, "rho_td"), (2, "rho_lo")):
            if not 0 < u[i] <= self.rho0:
                raise ArgumentError(
                    f"u[{label}] (m) must lie in (0, rho0={self.rho0}], got {u[i]}"
                )

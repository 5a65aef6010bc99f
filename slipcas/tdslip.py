"""The torque-actuated dissipative SLIP (TD-SLIP)."""
from __future__ import annotations

import casadi as ca
import numpy as np

from slipcas.errors import ArgumentError
from slipcas.model import HopperModel


class TdSlip(HopperModel):
    """Torque-actuated dissipative SLIP.

    Controls ``u = [theta_td, tau0, t_f]`` (rad, N m, s). The leg touches down at its
    rest length ``rho0``; the hip applies the ramp (2.40)
    ``tau(t) = tau0*(1 - t/t_f)`` for ``0 <= t <= t_f`` (``t`` from touchdown), else 0;
    liftoff when the leg force ``k(rho0-rho) - d rho_d`` falls to zero (2.34).

    Parameters
    ----------
    m : float
        Body mass (kg), default 4 (thesis Table 3.3).
    rho0 : float
        Leg rest length (m), default 0.225 (the robot's leg, chapter 4).
    g : float
        Gravity (m/s^2).
    """

    name = "tdslip"
    control_names = ("theta_td", "tau0", "t_f")
    control_units = ("rad", "N m", "s")
    ranges = {
        "z": (0.25, 0.35),
        "ydot": (1.2, 1.8),
        "k": (4200.0, 5400.0),
        "d": (3.0, 15.0),
    }
    time_varying = True

    def __init__(self, m: float = 4.0, rho0: float = 0.225, g: float = 9.81):
        super().__init__(m=m, rho0=rho0, g=g)

    def touchdown_length(self, u):
        return self.rho0 + 0 * u[0]

    def torque(self, t, u, on=1):
        return on * u[1] * (1 - t / u[2])

    def torque_end_time(self, u):
        return u[2]

    def liftoff_residual(self, x, u, p):
        return (self.rho0 - x[2]) - p[1] / p[0] * x[3]

    def argument_ok(self, u, p):
        return ca.logic_and(
            ca.logic_and(p[0] > 0, p[1] >= 0),
            ca.logic_and(u[2] > 0, ca.fabs(u[0]) < np.pi / 2),
        )

    def _check_controls(self, u: np.ndarray) -> None:
        if not u[2] > 0:
            raise ArgumentError(f"u[t_f] (torque ramp duration, s) must be positive, got {u[2]}")

"""The damped SLIP with leg-length control (LLC)."""
from __future__ import annotations

from typing import Any, Callable, Sequence

import casadi as ca
import numpy as np

from slipcas.errors import ArgumentError
from slipcas.models.base import Expr, HopperModel


def slip_controls(model, theta, s, latch_edge):
    """SLIP controls ``[theta_td, rho_td, rho_lo]`` (rad, m, m) from the signed command
    ``s`` (m) and the force-liftoff leg length ``latch_edge`` (m)."""
    rho0 = model.rho0
    rho_td = ca.if_else(s >= 0, rho0 - s, rho0)
    rho_lo = ca.if_else(s >= 0, rho0, latch_edge + s)
    return ca.vertcat(theta, rho_td, rho_lo)


def _lazy(unused, placeholder, value):
    """``value()`` where it is needed and ``placeholder`` where ``unused`` holds: for MX a
    short-circuit ``if_else``, so the latch edge (an extra evaluation of the exact map) is
    computed only on the remove branch; SX evaluates both (``value()`` is cheap there)."""
    x = value()
    if isinstance(x, ca.MX):
        return ca.if_else(unused, placeholder, x, True)
    return x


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
    m_leg : float
        Leg mass (kg), default 0: the stopper collision (4.3) at liftoff
        (:meth:`~slipcas.models.base.HopperModel.stopper_collision`).
    """

    name = "slip"
    label = "SLIP"
    thesis_table = "Table 3.2"
    control_names = ("theta_td", "rho_td", "rho_lo")
    control_units = ("rad", "m", "m")
    ranges = {
        "z": (1.25, 1.75),
        "ydot": (1.25, 2.75),
        "k": (800.0, 2000.0),
        "d": (3.0, 15.0),
    }

    def __init__(self, m: float = 1.0, rho0: float = 1.0, g: float = 9.81, m_leg: float = 0.0):
        super().__init__(m=m, rho0=rho0, g=g, m_leg=m_leg)

    def touchdown_length(self, u: Expr) -> Expr:
        return u[1]

    def liftoff_residual(self, x: Expr, u: Expr, p: Expr) -> Expr:
        force_len = (self.rho0 - x[2]) - p[1] / p[0] * x[3]
        return ca.fmin(force_len, u[2] - x[2])

    def argument_ok(self, u: Expr, p: Expr) -> Expr:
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

    # ------------------------------------------------------------------ model hooks
    approx_family = "slip"
    deadbeat_limit_fields = ("theta_min", "theta_max", "rho_min", "latch_margin")
    deadbeat_unknowns = ("theta_td", "s")
    has_latch = True
    typical_controls = {"theta_td": (-0.4, -0.05), "rho_td": (0.9, 1.0), "rho_lo": (0.9, 1.0)}

    def typical_control_scale(self) -> tuple[float, float, float]:
        """Leg lengths in :attr:`typical_controls` are in units of ``rho0``."""
        return (1.0, self.rho0, self.rho0)

    def sample_typical_controls(self, theta: np.ndarray, p: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """One of ``rho_td`` / ``rho_lo`` shortened by up to 15 % / 5 % of ``rho0``."""
        n = len(theta)
        delta = rng.uniform(-0.05, 0.15, n) * self.rho0
        rho_td = np.where(delta > 0, self.rho0 - delta, self.rho0)
        rho_lo = np.where(delta < 0, self.rho0 + delta, self.rho0)
        return np.column_stack([theta, rho_td, rho_lo])

    def example_control(self) -> list[float]:
        """``[-0.2 rad, 0.97 rho0, rho0]``."""
        return [-0.2, 0.97 * self.rho0, self.rho0]

    def latch_length(self, u: Expr) -> Expr | None:
        return u[2]

    def passive_controls(self, theta: Expr, t_s: Expr) -> Expr:
        return ca.vertcat(theta, self.rho0, self.rho0)

    def deadbeat_controls(self, v: Expr, latch_edge: Callable[[Expr], Expr]) -> Expr:
        """Unknowns ``[theta_td, s]``: the signed leg command ``s`` (m) of
        :func:`slip_controls`."""
        return slip_controls(self, v[0], v[1], _lazy(v[1] >= 0, self.rho0, lambda: latch_edge(v[0])))

    def deadbeat_margins(self, v: Expr, u: Expr, t_lo: Expr, x_b: Expr,
                         limits: Any) -> tuple[list[Expr], Expr | None]:
        L = limits
        return [u[1] - L.rho_min, u[2] - L.rho_min, u[2] - x_b[2] - L.latch_margin], None

    def deadbeat_seed(self, theta: Expr, ok: Expr, dE: Expr, sweep: Expr, t_lo: Expr, t_s: Expr, p: Expr,
                      latch_edge: Callable[[Expr], Expr]) -> Expr:
        s = slip_command_seed(self, p[0], dE, _lazy(dE >= 0, self.rho0, lambda: latch_edge(theta)))
        return ca.vertcat(theta, ca.if_else(ok, s, 0))

    def deadbeat_bounds(self, limits: Any) -> tuple[list[float], list[float]]:
        L = limits
        return [L.theta_min, L.rho_min - self.rho0], [L.theta_max, self.rho0 - L.rho_min]

    def deadbeat_limits_text(self, limits: Any) -> str:
        L = limits
        return (f"theta_td in [{L.theta_min:.6g}, {L.theta_max:.6g}] rad, leg lengths >= {L.rho_min:.6g} m, "
                f"latch margin {L.latch_margin:.6g} m")

    def fallback_control(self) -> list[float]:
        """``[-0.2 rad, rho0, rho0]``: a neutral leg, neither shortened nor latched."""
        return [-0.2, self.rho0, self.rho0]

    def control_range_problem(self, u: np.ndarray) -> str | None:
        if not (np.all(u[:, 1:] > 0) and np.all(u[:, 1:] <= self.rho0 * (1 + 1e-12))):
            return f"leg lengths rho_td, rho_lo outside (0, rho0 = {self.rho0:g}] m"
        return None

    def check_control_entries(self, argument: str, v: Sequence[float]) -> None:
        for n, x in zip(self.control_names[1:], v[1:]):
            if not 0 < x <= self.rho0:
                raise ValueError(f"{argument} {n} (m) must lie in (0, rho0 = {self.rho0}], got {x}")

    def display_controls(self, u: list) -> tuple[list, list[str], list[str]]:
        """The signed leg command: ``rho0 - rho_td`` and ``rho0 - rho_lo`` (one picture for
        both branches)."""
        return [u[0], self.rho0 - u[1], self.rho0 - u[2]], ["theta_td", "rho0 - rho_td", "rho0 - rho_lo"], \
            ["rad", "m", "m"]

"""The torque-actuated dissipative SLIP (TD-SLIP)."""
from __future__ import annotations

import math
from typing import Any, Callable, Sequence

import casadi as ca
import numpy as np

from slipcas.arguments import ArrayLike
from slipcas.errors import ArgumentError
from slipcas.models.base import Expr, HopperModel


def tdslip_torque_seed(dE, dtheta):
    """Ramp amplitude (N m) from (3.22): the ramp ``tau0 (1 - t/t_f)`` with ``t_f = t_lo``
    does work ``~ tau0 dtheta/2`` at a constant leg rate over the stance sweep
    ``dtheta`` (rad); ``dE`` (J) is the energy to supply beyond the unactuated stride
    (whose losses are (3.19)-(3.21))."""
    return 2 * dE / ca.fmax(dtheta, 0.05)


class TdSlip(HopperModel):
    """Torque-actuated dissipative SLIP.

    Controls ``u = [theta_td, tau0, t_f]`` (rad, N m, s). The leg touches down at its
    rest length ``rho0``; the hip applies the ramp (2.40)
    ``tau(t) = tau0*(1 - t/t_f)`` for ``0 <= t <= t_f`` (``t`` from touchdown), else 0;
    liftoff when the leg force ``k(rho0-rho) - d rho_d`` falls to zero (2.34).
    With ``torque_profile="constant"`` the hip torque is ``tau0`` for ``0 <= t <= t_f``
    instead (the thesis robot's open-loop running, section 4.3: a ``t_f`` beyond liftoff
    keeps it on through the whole stance); the exact map and the scipy reference take it
    from :meth:`torque`, the approximate map (AAS) has no such profile and refuses it.

    Parameters
    ----------
    m : float
        Body mass (kg), default 4 (thesis Table 3.3).
    rho0 : float
        Leg rest length (m), default 0.225 (the robot's leg, chapter 4).
    g : float
        Gravity (m/s^2).
    m_leg : float
        Leg mass (kg), default 0: the stopper collision (4.3) at liftoff
        (:meth:`~slipcas.models.base.HopperModel.stopper_collision`).
    torque_profile : {"ramp", "constant"}
        Shape of the hip torque in stance (default the thesis' ramp (2.40)).
    """

    name = "tdslip"
    label = "TD-SLIP"
    thesis_table = "Table 3.4"
    control_names = ("theta_td", "tau0", "t_f")
    control_units = ("rad", "N m", "s")
    ranges = {
        "z": (0.25, 0.35),
        "ydot": (1.2, 1.8),
        "k": (4200.0, 5400.0),
        "d": (3.0, 15.0),
    }
    time_varying = True
    constants = ("m", "rho0", "g", "m_leg", "torque_profile")
    #: the hip-torque shape in stance (one of :attr:`TORQUE_PROFILES`)
    torque_profile: str
    #: the hip-torque shapes :meth:`torque` knows
    TORQUE_PROFILES = ("ramp", "constant")

    def __init__(self, m: float = 4.0, rho0: float = 0.225, g: float = 9.81,
                 torque_profile: str = "ramp", m_leg: float = 0.0):
        if torque_profile not in self.TORQUE_PROFILES:
            raise ArgumentError(f"torque_profile must be one of {self.TORQUE_PROFILES}, got "
                                f"{torque_profile!r}")
        super().__init__(m=m, rho0=rho0, g=g, m_leg=m_leg)
        object.__setattr__(self, "torque_profile", torque_profile)

    def __repr__(self) -> str:
        extra = "" if self.torque_profile == "ramp" else f", torque_profile={self.torque_profile!r}"
        return f"TdSlip(m={self.m!r}, rho0={self.rho0!r}, g={self.g!r}{extra}{self._m_leg_text()})"

    def __setstate__(self, state: dict) -> None:
        state.setdefault("torque_profile", "ramp")
        super().__setstate__(state)

    def map_options(self, kind: str, options: dict | None = None) -> dict:
        if kind == "approx" and self.torque_profile != "ramp":
            raise ArgumentError(
                f"the approximate map (AAS) of TD-SLIP is derived for the torque ramp (2.40) only; "
                f"it has no {self.torque_profile!r} torque profile: use the exact map, or "
                f"TdSlip(torque_profile='ramp')")
        return super().map_options(kind, options)

    def touchdown_length(self, u: Expr) -> Expr:
        return self.rho0 + 0 * u[0]

    def torque(self, t: Expr, u: Expr, on: Expr = 1) -> Expr:
        if self.torque_profile == "constant":
            return on * u[1] + 0 * t
        return on * u[1] * (1 - t / u[2])

    def torque_samples(self, t: ArrayLike, u: ArrayLike) -> np.ndarray:
        """Hip torque (N m) at stance times ``t`` (s from touchdown, array), zero after ``t_f``."""
        t = np.asarray(t, dtype=float)
        on = (t >= 0) & (t <= float(u[2]))
        shape = np.ones_like(t) if self.torque_profile == "constant" else 1 - t / float(u[2])
        return np.where(on, float(u[1]) * shape, 0.0)

    def torque_controls(self, t: ArrayLike, tau: ArrayLike, t_stance: float) -> tuple[float, float]:
        """``(tau0, t_f)`` (N m, s) of this model's torque profile fitted to measured hip
        torques ``tau`` (N m) at stance times ``t`` (s from touchdown) of a stance lasting
        ``t_stance`` (s): a least-squares line through the samples where the torque is on
        (ramp), or their mean with ``t_f`` the last sample on, beyond the stance (``10
        t_stance``) when the torque stays on until liftoff (constant)."""
        t = np.asarray(t, float)
        tau = np.asarray(tau, float)
        on = np.abs(tau) > 1e-9 * max(1.0, float(np.max(np.abs(tau), initial=0.0)))
        if on.sum() < 2:
            return 0.0, max(t_stance, 1e-3)
        tt, qq = t[on], tau[on]
        if self.torque_profile == "constant":
            last_on = bool(on[-1])
            return float(np.mean(qq)), (10.0 * t_stance if last_on else float(tt[-1]))
        slope, icpt = np.polyfit(tt, qq, 1)
        if icpt == 0 or slope * icpt >= 0:  # no decreasing ramp: a constant torque till the end
            return float(icpt), 10.0 * t_stance
        return float(icpt), float(-icpt / slope)

    def torque_end_time(self, u: Expr) -> Expr | None:
        return u[2]

    def liftoff_residual(self, x: Expr, u: Expr, p: Expr) -> Expr:
        return (self.rho0 - x[2]) - p[1] / p[0] * x[3]

    def argument_ok(self, u: Expr, p: Expr) -> Expr:
        return ca.logic_and(
            ca.logic_and(p[0] > 0, p[1] >= 0),
            ca.logic_and(u[2] > 0, ca.fabs(u[0]) < np.pi / 2),
        )

    def _check_controls(self, u: np.ndarray) -> None:
        if not u[2] > 0:
            raise ArgumentError(f"u[t_f] (torque ramp duration, s) must be positive, got {u[2]}")

    # ------------------------------------------------------------------ model hooks
    approx_family = "tdslip"
    #: the AAS whose torque term is evaluated at the ramp's end (the more accurate variant)
    default_approx_options = {"variant": "end"}
    deadbeat_limit_fields = ("theta_min", "theta_max", "rho_min", "tau_max", "t_f_min", "t_f_max")
    deadbeat_unknowns = ("theta_td", "tau0", "t_f")
    typical_controls = {"theta_td": (-0.45, -0.1), "tau0": (0.0, 10.0), "t_f": (0.04, 0.15)}

    def sample_typical_controls(self, theta: np.ndarray, p: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """``tau0`` in [0, 10] N m and ``t_f`` within +-25 % of the half natural period
        ``pi sqrt(m/k)``."""
        n = len(theta)
        tau0 = rng.uniform(0.0, 10.0, n)
        t_f = np.pi * np.sqrt(self.m / p[:, 0]) * rng.uniform(0.75, 1.25, n)
        return np.column_stack([theta, tau0, t_f])

    def example_control(self) -> list[float]:
        """``[-0.3 rad, 3 N m, 0.09 s]``."""
        return [-0.3, 3.0, 0.09]

    def passive_controls(self, theta: Expr, t_s: Expr) -> Expr:
        return ca.vertcat(theta, 0, t_s)

    def deadbeat_controls(self, v: Expr, latch_edge: Callable[[Expr], Expr]) -> Expr:
        """Unknowns ``[theta_td, tau0, t_f]`` are the controls."""
        return ca.vertcat(v[0], v[1], v[2])

    def deadbeat_margins(self, v: Expr, u: Expr, t_lo: Expr, x_b: Expr,
                         limits: Any) -> tuple[list[Expr], Expr | None]:
        """Torque and ramp-duration limits; the third equation ``t_f = t_lo`` (the ramp ends
        at liftoff) in units of ``sqrt(rho0/g)``."""
        L = limits
        tscale = math.sqrt(self.rho0 / self.g)
        return [L.tau_max - ca.fabs(v[1]), v[2] - L.t_f_min, L.t_f_max - v[2]], (v[2] - t_lo) / tscale

    def deadbeat_seed(self, theta: Expr, ok: Expr, dE: Expr, sweep: Expr, t_lo: Expr, t_s: Expr, p: Expr,
                      latch_edge: Callable[[Expr], Expr]) -> Expr:
        tau0 = tdslip_torque_seed(dE, sweep)
        return ca.vertcat(theta, ca.if_else(ok, tau0, 0), ca.if_else(ok, t_lo, t_s))

    def deadbeat_bounds(self, limits: Any) -> tuple[list[float], list[float]]:
        L = limits
        return [L.theta_min, -L.tau_max, L.t_f_min], [L.theta_max, L.tau_max, L.t_f_max]

    def deadbeat_limits_text(self, limits: Any) -> str:
        L = limits
        return (f"theta_td in [{L.theta_min:.6g}, {L.theta_max:.6g}] rad, |tau0| <= {L.tau_max:.6g} N m, "
                f"t_f in [{L.t_f_min:.6g}, {L.t_f_max:.6g}] s, bottom leg length >= {L.rho_min:.6g} m")

    def fallback_control(self) -> list[float]:
        """``[-0.25 rad, 0 N m, 0.1 s]``: no hip torque."""
        return [-0.25, 0.0, 0.1]

    def control_range_problem(self, u: np.ndarray) -> str | None:
        if not np.all(u[:, 2] > 0):
            return "torque ramp duration t_f must be positive [s]"
        return None

    def check_control_entries(self, argument: str, v: Sequence[float]) -> None:
        if not v[2] > 0:
            raise ValueError(f"{argument} t_f (s) must be positive, got {v[2]}")

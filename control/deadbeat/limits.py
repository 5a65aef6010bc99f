"""Actuator and safety limits of a deadbeat controller, with per-model defaults."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from slipcas.arguments import finite_float

if TYPE_CHECKING:  # (the limits are plain numbers: no model import needed to hold them)
    from slipcas.models.base import HopperModel


@dataclass(frozen=True)
class DeadbeatLimits:
    """Limits a deadbeat control must respect (``None`` fields take a model default).

    Parameters
    ----------
    theta_min, theta_max : float
        Touchdown leg angle range (rad). Default ``[-pi/3, pi/6]`` (forward running
        touches down with ``theta_td < 0``).
    rho_min : float
        Minimum leg length (m): commanded SLIP lengths ``rho_td``, ``rho_lo`` and the
        leg length at bottom. Default ``0.6 rho0``.
    latch_margin : float
        SLIP only: the latch length ``rho_lo`` must exceed the bottom leg length by at
        least this much (m), away from the edge where the AAS' frozen-exponential bottom
        and the true bottom disagree. Default ``0.01 rho0``.
    tau_max : float
        TD-SLIP only: maximum ``|tau0|`` (N m). Default 20 N m (about three times the
        constant 7 N m stance torque of the thesis' robot, section 4.3).
    t_f_min, t_f_max : float
        TD-SLIP only: torque ramp duration range (s). Default 0.02 s to 0.3 s.
    """

    theta_min: float | None = None
    theta_max: float | None = None
    rho_min: float | None = None
    latch_margin: float | None = None
    tau_max: float | None = None
    t_f_min: float | None = None
    t_f_max: float | None = None

    def resolved(self, model: HopperModel) -> "DeadbeatLimits":
        """A copy with every ``None`` replaced by the default for ``model``; checks values.

        Raises
        ------
        ValueError
            Naming the field for a non-finite or inconsistent value.
        """
        defaults = model.deadbeat_limit_defaults()
        values = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            values[f.name] = finite_float(f"limits.{f.name}", defaults[f.name] if v is None else v)
        if not -math.pi / 2 < values["theta_min"] < values["theta_max"] < math.pi / 2:
            raise ValueError(
                "limits.theta_min < limits.theta_max must lie in (-pi/2, pi/2) rad, got "
                f"{values['theta_min']}, {values['theta_max']}"
            )
        if not 0 < values["rho_min"] < model.rho0:
            raise ValueError(f"limits.rho_min (m) must lie in (0, rho0={model.rho0}), got {values['rho_min']}")
        if values["latch_margin"] < 0:
            raise ValueError(f"limits.latch_margin (m) must be >= 0, got {values['latch_margin']}")
        if values["tau_max"] <= 0:
            raise ValueError(f"limits.tau_max (N m) must be positive, got {values['tau_max']}")
        if not 0 < values["t_f_min"] < values["t_f_max"]:
            raise ValueError(
                f"limits.t_f_min < limits.t_f_max must be positive (s), got {values['t_f_min']}, {values['t_f_max']}"
            )
        return DeadbeatLimits(**values)

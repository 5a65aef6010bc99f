"""The thesis' open-loop running of the robot (section 4.3): a fixed touchdown angle of
-25 deg and a constant hip torque of 7 N m through the whole stance, on the robot plant.

The robot ran "a limited number of steps" this way, at a measured hop frequency of
3.5 Hz, a speed of 1.41 m/s and a duty cycle of 0.22. :func:`run_open_loop` runs the same
open loop on a :class:`~slipcas.control.plants.RobotPlant` of a TD-SLIP with the
constant-torque profile until it falls (or ``strides`` pass) and reports the same gait
numbers.

Setups (:data:`OPEN_LOOP_SETUPS`): ``robot`` is the thesis robot as identified in its
Table 4.2 (``k = 2350 N/m``, ``d = 6.09 N s/m``, ``m = 2.58 kg``, ``rho0 = 0.225 m``)
with a leg of 0.3 kg (an assumption: the thesis gives no leg mass); ``robot-massless`` the
same without leg mass; ``table-3.3`` the simulation robot of chapter 3 (``m = 4 kg``,
``k = 4800 N/m``, ``d = 9 N s/m``). Every run starts at the apex ``[0.30 m, 1.41 m/s]``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from slipcas.control.simulation.loop import simulate
from slipcas.control.simulation.robot import RobotPlant
from slipcas.errors import ArgumentError
from slipcas.models.tdslip import TdSlip

__all__ = ["OPEN_LOOP_SETUPS", "THESIS_GAIT", "OpenLoopResult", "run_open_loop", "THETA_TD", "TORQUE"]

#: the open loop of section 4.3: touchdown angle (rad) and constant hip torque (N m)
THETA_TD = -math.radians(25.0)
TORQUE = 7.0
#: the gait the thesis measured on the robot (section 4.3)
THESIS_GAIT = {"hop_frequency": 3.5, "speed": 1.41, "duty_cycle": 0.22}
#: setup name -> (model constants, p_true [k, d], m_leg (kg))
OPEN_LOOP_SETUPS: dict[str, tuple[dict, tuple[float, float], float]] = {
    "robot": (dict(m=2.58, rho0=0.225), (2350.0, 6.09), 0.3),
    "robot-massless": (dict(m=2.58, rho0=0.225), (2350.0, 6.09), 0.0),
    "table-3.3": (dict(m=4.0, rho0=0.225), (4800.0, 9.0), 0.0),
}
X0 = (0.30, 1.41)


class _FixedControl:
    """The open-loop controller: the same control every stride, no estimate."""

    def __init__(self, model, u):
        self.model = model
        self.u = np.asarray(u, float)
        self.p = np.full(2, np.nan)

    def control(self, X, X_goal):
        return self.u.copy()


@dataclass
class OpenLoopResult:
    """One open-loop run: the simulation record, the true apex states and the gait."""

    setup: str
    strides: int
    status: str
    X_true: np.ndarray
    t_stride: np.ndarray
    t_stance: np.ndarray
    distance: float
    gait: dict = field(default_factory=dict)

    def summary(self) -> str:
        g = self.gait
        lines = [f"open-loop-4.3 ({self.setup}): {self.strides} strides, then {self.status}"]
        for key, unit in (("hop_frequency", "Hz"), ("speed", "m/s"), ("duty_cycle", "-")):
            lines.append(f"  {key:14s} {g.get(key, math.nan):8.3f} {unit:4s} (thesis {THESIS_GAIT[key]:g})")
        return "\n".join(lines)


def run_open_loop(setup: str = "robot", strides: int = 30, sensor=None, seed: int | None = 0) -> OpenLoopResult:
    """Run the open loop of section 4.3 until the hopper falls or ``strides`` pass.

    Parameters
    ----------
    setup : str
        A name of :data:`OPEN_LOOP_SETUPS`.
    strides : int
        Most strides to run.
    sensor : optional
        The plant's sensor (default None: the open loop needs no measurement).
    seed : int, optional
        Seed of the plant.

    Returns
    -------
    OpenLoopResult
        Its ``gait`` holds ``hop_frequency`` (Hz, 1 / mean stride time), ``speed`` (m/s,
        distance / time), ``duty_cycle`` (mean stance time / stride time) over the
        completed strides (NaN without any).

    Raises
    ------
    ArgumentError
        An unknown setup or ``strides < 1``.
    """

    if setup not in OPEN_LOOP_SETUPS:
        raise ArgumentError(f"setup must be one of {list(OPEN_LOOP_SETUPS)}, got {setup!r}")
    if int(strides) < 1:
        raise ArgumentError(f"strides must be at least 1, got {strides!r}")
    consts, p_true, m_leg = OPEN_LOOP_SETUPS[setup]
    model = TdSlip(torque_profile="constant", **consts)
    plant = RobotPlant(model, p_true, m_leg=m_leg, tau_max=TORQUE, sensor=sensor, seed=seed)
    ctl = _FixedControl(model, [THETA_TD, TORQUE, 10.0])  # t_f far beyond liftoff: on all stance
    res = simulate(ctl, plant, X0, goals=X0, strides=int(strides), adapt_from=int(strides) + 1)
    n = res.n_strides
    t_stride, t_stance = np.asarray(res.t_stride, float), np.asarray(res.t_lo, float)
    distance = float(plant.y)
    gait = {"hop_frequency": math.nan, "speed": math.nan, "duty_cycle": math.nan}
    if n:
        T = float(np.sum(t_stride))
        gait = {"hop_frequency": n / T, "speed": distance / T, "duty_cycle": float(np.mean(t_stance / t_stride))}
    return OpenLoopResult(setup=setup, strides=n, status=res.status, X_true=np.array(plant.X_true),
                          t_stride=t_stride, t_stance=t_stance, distance=distance, gait=gait)


#: the command-line scenario name (``slipcas scenario open-loop-4.3``)
SCENARIO_NAME = "open-loop-4.3"
SCENARIO_TITLE = "open-loop running of the robot (section 4.3): -25 deg, 7 N m through stance, until it falls"


def run_all(strides: int | None = None) -> dict[str, OpenLoopResult]:
    """:func:`run_open_loop` of every setup of :data:`OPEN_LOOP_SETUPS`."""
    return {s: run_open_loop(s, strides=strides or 30) for s in OPEN_LOOP_SETUPS}


def to_csv(results: dict[str, OpenLoopResult], path) -> None:
    """One row per apex of every run: ``setup, stride, z [m], ydot [m/s], t_stride [s],
    t_stance [s]`` (the last apex has no stride times)."""
    import csv

    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["setup", "stride", "z [m]", "ydot [m/s]", "t_stride [s]", "t_stance [s]"])
        for name, r in results.items():
            for i, X in enumerate(r.X_true):
                ts = r.t_stride[i] if i < len(r.t_stride) else math.nan
                tl = r.t_stance[i] if i < len(r.t_stance) else math.nan
                w.writerow([name, i, f"{X[0]:.9g}", f"{X[1]:.9g}", f"{ts:.9g}", f"{tl:.9g}"])


def draw(results: dict[str, OpenLoopResult], path) -> None:
    """Apex height and speed against the stride for every setup, the thesis' speed beside."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator

    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    for name, r in results.items():
        n = np.arange(len(r.X_true))
        ax[0].plot(n, r.X_true[:, 0], "o-", label=f"{name} ({r.strides} strides, {r.status.split(':')[0]})")
        ax[1].plot(n, r.X_true[:, 1], "o-", label=name)
    ax[1].axhline(THESIS_GAIT["speed"], color="0.4", ls="--", label="thesis' measured speed")
    ax[0].set_ylabel("apex height z [m]")
    ax[1].set_ylabel("apex speed ydot [m/s]")
    for a in ax:
        a.set_xlabel("apex (stride)")
        a.xaxis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))
        a.grid(alpha=0.3)
        a.legend(fontsize=7)
    fig.suptitle("Open-loop running, -25 deg touchdown, 7 N m through stance (thesis section 4.3)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)

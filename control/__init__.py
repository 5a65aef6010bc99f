"""slipcas.control: deadbeat control by inverting a return map, deadbeat tables,
once-per-step adaptive control (eq. 3.8) and stride-by-stride simulation.

Controllers take a model and a map; simulations take any plant callable
``(X, u) -> X_next``, so a real robot can stand in for the simulator.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

#: subpackages (``slipcas.control.plants`` is the public path of
#: :mod:`slipcas.control.simulation.plants`)
_SUBPACKAGES = {"deadbeat": "slipcas.control.deadbeat", "adaptive": "slipcas.control.adaptive",
                "simulation": "slipcas.control.simulation", "studies": "slipcas.control.studies",
                "plants": "slipcas.control.simulation.plants"}

__getattr__, __dir__, __all__ = lazy_exports(__name__, _SUBPACKAGES)

if TYPE_CHECKING:  # the same names, for type checkers (``X as X``: re-exported)
    from slipcas.control.adaptive.controller import AdaptiveController as AdaptiveController
    from slipcas.control.adaptive.controller import UpdateInfo as UpdateInfo
    from slipcas.control.adaptive.update_law import UpdateStatus as UpdateStatus
    from slipcas.control.deadbeat.limits import DeadbeatLimits as DeadbeatLimits
    from slipcas.control.deadbeat.solver import Deadbeat as Deadbeat
    from slipcas.control.deadbeat.solver import DeadbeatResult as DeadbeatResult
    from slipcas.control.deadbeat.solver import DeadbeatStatus as DeadbeatStatus
    from slipcas.control.deadbeat.solver import InfeasibleGoal as InfeasibleGoal
    from slipcas.control.deadbeat.table import DeadbeatTable as DeadbeatTable
    from slipcas.control.deadbeat.table import TableFileError as TableFileError
    from slipcas.control.deadbeat.table import build_table as build_table
    from slipcas.control.simulation.loop import SimulationResult as SimulationResult
    from slipcas.control.simulation.loop import simulate as simulate
    from slipcas.control.simulation.protocols import Controller as Controller
    from slipcas.control.simulation.protocols import Plant as Plant
    from slipcas.control.simulation.robot import RobotPlant as RobotPlant
    from slipcas.control.studies.montecarlo import StudyResult as StudyResult
    from slipcas.control.studies.montecarlo import run_study as run_study
    from slipcas.control.studies.scenarios import run_scenario as run_scenario

"""Stride-by-stride closed loop: what it calls on a controller and a plant
(:mod:`~slipcas.control.simulation.protocols`: :class:`Controller`, :class:`Plant`), one stride
(:mod:`~slipcas.control.simulation.step`), the loop (:mod:`~slipcas.control.simulation.loop`, :func:`~slipcas.control.simulation.loop.simulate`) and its record
(:class:`SimulationResult`), the outcome vocabulary shared with the study engine
(:mod:`~slipcas.control.simulation.outcome`), plants (:mod:`~slipcas.control.simulation.plants`, also ``slipcas.control.plants``), goal schedules
(:mod:`~slipcas.control.simulation.goals`) and the result figure (:mod:`~slipcas.control.simulation.result_plot`)."""
from __future__ import annotations

from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

__getattr__, __dir__, _ALL = lazy_exports(__name__)

if TYPE_CHECKING:  # the public names (``X as X``: re-exported), read by lazy_exports and type checkers
    from slipcas.control.simulation.goals import Goals as Goals
    from slipcas.control.simulation.goals import GoalSchedule as GoalSchedule
    from slipcas.control.simulation.goals import as_goal_schedule as as_goal_schedule
    from slipcas.control.simulation.goals import sinusoid_goal as sinusoid_goal
    from slipcas.control.simulation.goals import step_goal as step_goal
    from slipcas.control.simulation.loop import SimulationResult as SimulationResult
    from slipcas.control.simulation.loop import simulate as simulate
    from slipcas.control.simulation.plants import ModelPlant as ModelPlant
    from slipcas.control.simulation.plants import plant_from_model as plant_from_model
    from slipcas.control.simulation.protocols import ControlLaw as ControlLaw
    from slipcas.control.simulation.protocols import Controller as Controller
    from slipcas.control.simulation.protocols import MeasuringPlant as MeasuringPlant
    from slipcas.control.simulation.protocols import Plant as Plant
    from slipcas.control.simulation.protocols import RecordingController as RecordingController
    from slipcas.control.simulation.protocols import ReportingPlant as ReportingPlant
    from slipcas.control.simulation.protocols import UpdateReport as UpdateReport
    from slipcas.control.simulation.protocols import as_controller as as_controller
    from slipcas.control.simulation.protocols import as_plant as as_plant
    from slipcas.control.simulation.step import Stride as Stride
    from slipcas.control.simulation.step import closed_loop_step as closed_loop_step

__all__ = ["simulate", "SimulationResult", "ModelPlant", "plant_from_model", "GoalSchedule", "Goals",
           "as_goal_schedule", "step_goal", "sinusoid_goal", "ControlLaw", "Controller", "RecordingController", "Plant",
           "ReportingPlant", "MeasuringPlant", "UpdateReport", "as_controller", "as_plant", "Stride",
           "closed_loop_step"]

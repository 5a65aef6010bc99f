"""Stride-by-stride closed loop: what it calls on a controller and a plant
(:mod:`~slipcas.control.simulation.protocols`: :class:`Controller`, :class:`Plant`), one stride
(:mod:`~slipcas.control.simulation.step`), the loop (:mod:`~slipcas.control.simulation.loop`, :func:`~slipcas.control.simulation.loop.simulate`) and its record
(:class:`SimulationResult`), the outcome vocabulary shared with the study engine
(:mod:`~slipcas.control.simulation.outcome`), plants (:mod:`~slipcas.control.simulation.plants`, also ``slipcas.control.plants``), goal schedules
(:mod:`~slipcas.control.simulation.goals`) and the result figure (:mod:`~slipcas.control.simulation.result_plot`)."""
from __future__ import annotations

from slipcas.control.simulation.goals import Goals, GoalSchedule, as_goal_schedule, sinusoid_goal, step_goal
from slipcas.control.simulation.loop import SimulationResult, simulate
from slipcas.control.simulation.plants import ModelPlant, plant_from_model
from slipcas.control.simulation.protocols import (
    ControlLaw,
    Controller,
    MeasuringPlant,
    Plant,
    RecordingController,
    ReportingPlant,
    UpdateReport,
    as_controller,
    as_plant,
)
from slipcas.control.simulation.step import Stride, closed_loop_step

__all__ = ["simulate", "SimulationResult", "ModelPlant", "plant_from_model", "GoalSchedule", "Goals",
           "as_goal_schedule", "step_goal", "sinusoid_goal", "ControlLaw", "Controller", "RecordingController", "Plant",
           "ReportingPlant", "MeasuringPlant", "UpdateReport", "as_controller", "as_plant", "Stride",
           "closed_loop_step"]

"""Stride-by-stride closed loop: what it calls on a controller and a plant
(:mod:`~slipcas.control.simulation.protocols`: :class:`Controller`, :class:`Plant`), one stride
(:mod:`~slipcas.control.simulation.step`), the loop (:mod:`~slipcas.control.simulation.loop`, :func:`~slipcas.control.simulation.loop.simulate`) and its record
(:class:`SimulationResult`), the outcome vocabulary shared with the study engine
(:mod:`~slipcas.control.simulation.outcome`), plants (:mod:`~slipcas.control.simulation.plants`, also ``slipcas.control.plants``), goal schedules
(:mod:`~slipcas.control.simulation.goals`) and the result figure (:mod:`~slipcas.control.simulation.result_plot`)."""
from __future__ import annotations

from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

#: public name -> the module that defines it (imported on first use)
_EXPORTS = {
    "GoalSchedule": "slipcas.control.simulation.goals",
    "Goals": "slipcas.control.simulation.goals",
    "as_goal_schedule": "slipcas.control.simulation.goals",
    "sinusoid_goal": "slipcas.control.simulation.goals",
    "step_goal": "slipcas.control.simulation.goals",
    "SimulationResult": "slipcas.control.simulation.loop",
    "simulate": "slipcas.control.simulation.loop",
    "ModelPlant": "slipcas.control.simulation.plants",
    "plant_from_model": "slipcas.control.simulation.plants",
    "ControlLaw": "slipcas.control.simulation.protocols",
    "Controller": "slipcas.control.simulation.protocols",
    "MeasuringPlant": "slipcas.control.simulation.protocols",
    "Plant": "slipcas.control.simulation.protocols",
    "RecordingController": "slipcas.control.simulation.protocols",
    "ReportingPlant": "slipcas.control.simulation.protocols",
    "UpdateReport": "slipcas.control.simulation.protocols",
    "as_controller": "slipcas.control.simulation.protocols",
    "as_plant": "slipcas.control.simulation.protocols",
    "Stride": "slipcas.control.simulation.step",
    "closed_loop_step": "slipcas.control.simulation.step",
}
__getattr__, __dir__, _ALL = lazy_exports(__name__, _EXPORTS)

if TYPE_CHECKING:  # the same names, for type checkers
    from slipcas.control.simulation.goals import (
        Goals,
        GoalSchedule,
        as_goal_schedule,
        sinusoid_goal,
        step_goal,
    )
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

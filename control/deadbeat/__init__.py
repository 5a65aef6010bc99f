"""Deadbeat control: the control that makes the next apex the goal, found by inverting a
return map (:mod:`~slipcas.control.deadbeat.solver`), its energy seeds (:mod:`~slipcas.control.deadbeat.energy`) and limits
(:mod:`~slipcas.control.deadbeat.limits`), and precomputed deadbeat tables (:mod:`~slipcas.control.deadbeat.table`)."""
from __future__ import annotations

from slipcas.control.deadbeat.limits import DeadbeatLimits
from slipcas.control.deadbeat.solver import Deadbeat, DeadbeatResult, DeadbeatStatus, InfeasibleGoal
from slipcas.control.deadbeat.table import DeadbeatTable, LookupInfo, TableFileError, build_table

__all__ = ["Deadbeat", "DeadbeatLimits", "DeadbeatResult", "DeadbeatStatus", "InfeasibleGoal",
           "DeadbeatTable", "LookupInfo", "TableFileError", "build_table"]

"""Deadbeat control: the control that makes the next apex the goal, found by inverting a
return map. The numeric front end :class:`Deadbeat` (:mod:`~slipcas.control.deadbeat.solver`)
runs the code-generatable solve of :mod:`~slipcas.control.deadbeat.graph` (named CasADi
Functions on the equations of :mod:`~slipcas.control.deadbeat.equations`) and, when it fails,
the Ipopt fallback (:mod:`~slipcas.control.deadbeat.fallback`); status codes in
:mod:`~slipcas.control.deadbeat.status`, energy seeds in :mod:`~slipcas.control.deadbeat.energy`,
limits in :mod:`~slipcas.control.deadbeat.limits`, and precomputed deadbeat tables in
:mod:`~slipcas.control.deadbeat.table`."""
from __future__ import annotations

from slipcas.control.deadbeat.limits import DeadbeatLimits
from slipcas.control.deadbeat.solver import Deadbeat, DeadbeatResult, DeadbeatStatus, InfeasibleGoal
from slipcas.control.deadbeat.table import DeadbeatTable, LookupInfo, TableFileError, build_table

__all__ = ["Deadbeat", "DeadbeatLimits", "DeadbeatResult", "DeadbeatStatus", "InfeasibleGoal",
           "DeadbeatTable", "LookupInfo", "TableFileError", "build_table"]

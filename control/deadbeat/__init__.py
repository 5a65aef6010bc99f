"""Deadbeat control: the control that makes the next apex the goal, found by inverting a
return map. The numeric front end :class:`Deadbeat` (:mod:`~slipcas.control.deadbeat.solver`)
runs the code-generatable solve of :mod:`~slipcas.control.deadbeat.graph` (named CasADi
Functions on the equations of :mod:`~slipcas.control.deadbeat.equations`) and, when it fails,
the Ipopt fallback (:mod:`~slipcas.control.deadbeat.fallback`); status codes in
:mod:`~slipcas.control.deadbeat.status`, energy seeds in :mod:`~slipcas.control.deadbeat.energy`,
limits in :mod:`~slipcas.control.deadbeat.limits`, and precomputed deadbeat tables in
:mod:`~slipcas.control.deadbeat.table`."""
from __future__ import annotations

from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

__getattr__, __dir__, _ALL = lazy_exports(__name__)

if TYPE_CHECKING:  # the public names (``X as X``: re-exported), read by lazy_exports and type checkers
    from slipcas.control.deadbeat.limits import DeadbeatLimits as DeadbeatLimits
    from slipcas.control.deadbeat.solver import Deadbeat as Deadbeat
    from slipcas.control.deadbeat.solver import DeadbeatResult as DeadbeatResult
    from slipcas.control.deadbeat.solver import DeadbeatStatus as DeadbeatStatus
    from slipcas.control.deadbeat.solver import InfeasibleGoal as InfeasibleGoal
    from slipcas.control.deadbeat.table import DeadbeatTable as DeadbeatTable
    from slipcas.control.deadbeat.table import LookupInfo as LookupInfo
    from slipcas.control.deadbeat.table import TableFileError as TableFileError
    from slipcas.control.deadbeat.table import build_table as build_table

__all__ = ["Deadbeat", "DeadbeatLimits", "DeadbeatResult", "DeadbeatStatus", "InfeasibleGoal",
           "DeadbeatTable", "LookupInfo", "TableFileError", "build_table"]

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

#: public name -> the module that defines it (imported on first use)
_EXPORTS = {
    "DeadbeatLimits": "slipcas.control.deadbeat.limits",
    "Deadbeat": "slipcas.control.deadbeat.solver",
    "DeadbeatResult": "slipcas.control.deadbeat.solver",
    "DeadbeatStatus": "slipcas.control.deadbeat.solver",
    "InfeasibleGoal": "slipcas.control.deadbeat.solver",
    "DeadbeatTable": "slipcas.control.deadbeat.table",
    "LookupInfo": "slipcas.control.deadbeat.table",
    "TableFileError": "slipcas.control.deadbeat.table",
    "build_table": "slipcas.control.deadbeat.table",
}
__getattr__, __dir__, _ALL = lazy_exports(__name__, _EXPORTS)

if TYPE_CHECKING:  # the same names, for type checkers
    from slipcas.control.deadbeat.limits import DeadbeatLimits
    from slipcas.control.deadbeat.solver import Deadbeat, DeadbeatResult, DeadbeatStatus, InfeasibleGoal
    from slipcas.control.deadbeat.table import DeadbeatTable, LookupInfo, TableFileError, build_table

__all__ = ["Deadbeat", "DeadbeatLimits", "DeadbeatResult", "DeadbeatStatus", "InfeasibleGoal",
           "DeadbeatTable", "LookupInfo", "TableFileError", "build_table"]

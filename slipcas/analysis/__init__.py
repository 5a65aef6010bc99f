"""Gait analysis on the return maps: periodic gaits (fixed points of the apex map), their
Floquet multipliers, continuation along a parameter, viability kernels and basins of
attraction of controllers.

All functions take a :class:`~slipcas.maps.return_map.ReturnMap` (``model.map(...)``) or a
model; results are dataclasses with ``save``/``load`` (``.npz``) and ``plot()``.
"""
from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

#: public name -> the module that defines it (imported on first use)
_EXPORTS = {
    "BasinResult": "slipcas.analysis.basin",
    "ParameterBasinResult": "slipcas.analysis.basin",
    "basin": "slipcas.analysis.basin",
    "parameter_basin": "slipcas.analysis.basin",
    "ContinuationResult": "slipcas.analysis.continuation",
    "continuation": "slipcas.analysis.continuation",
    "NoFixedPoint": "slipcas.analysis.errors",
    "NoViableCell": "slipcas.analysis.errors",
    "FixedPoint": "slipcas.analysis.fixed_point",
    "find_fixed_point": "slipcas.analysis.fixed_point",
    "FloquetResult": "slipcas.analysis.floquet",
    "adaptive_multipliers": "slipcas.analysis.floquet",
    "deadbeat_multipliers": "slipcas.analysis.floquet",
    "floquet": "slipcas.analysis.floquet",
    "load_result": "slipcas.analysis.io",
    "ViabilityResult": "slipcas.analysis.viability",
    "apex_speed": "slipcas.analysis.viability",
    "viability": "slipcas.analysis.viability",
}
__getattr__, __dir__, _ALL = lazy_exports(__name__, _EXPORTS, eager=("basin", "continuation", "floquet", "viability"))

if TYPE_CHECKING:  # the same names, for type checkers
    from slipcas.analysis.basin import BasinResult, ParameterBasinResult, basin, parameter_basin
    from slipcas.analysis.continuation import ContinuationResult, continuation
    from slipcas.analysis.errors import NoFixedPoint, NoViableCell
    from slipcas.analysis.fixed_point import FixedPoint, find_fixed_point
    from slipcas.analysis.floquet import FloquetResult, adaptive_multipliers, deadbeat_multipliers, floquet
    from slipcas.analysis.io import load_result
    from slipcas.analysis.viability import ViabilityResult, apex_speed, viability

__all__ = [
    "BasinResult",
    "ContinuationResult",
    "FixedPoint",
    "FloquetResult",
    "NoFixedPoint",
    "NoViableCell",
    "ParameterBasinResult",
    "ViabilityResult",
    "adaptive_multipliers",
    "apex_speed",
    "basin",
    "continuation",
    "deadbeat_multipliers",
    "find_fixed_point",
    "floquet",
    "load_result",
    "parameter_basin",
    "viability",
]

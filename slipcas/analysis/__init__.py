"""Gait analysis on the return maps: periodic gaits (fixed points of the apex map), their
Floquet multipliers, continuation along a parameter, viability kernels and basins of
attraction of controllers.

All functions take a :class:`~slipcas.maps.return_map.ReturnMap` (``model.map(...)``) or a
model; results are dataclasses with ``save``/``load`` (``.npz``) and ``plot()``.
"""
from slipcas.analysis.basin import BasinResult, ParameterBasinResult, basin, parameter_basin
from slipcas.analysis.continuation import ContinuationResult, continuation
from slipcas.analysis.errors import NoFixedPoint, NoViableCell
from slipcas.analysis.fixed_point import FixedPoint, find_fixed_point
from slipcas.analysis.floquet import (
    FloquetResult,
    adaptive_multipliers,
    deadbeat_multipliers,
    floquet,
)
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

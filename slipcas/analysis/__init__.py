"""Gait analysis on the return maps: periodic gaits (fixed points of the apex map), their
Floquet multipliers, continuation along a parameter, viability kernels and basins of
attraction of controllers.

All functions take a :class:`~slipcas.maps.return_map.ReturnMap` (``model.map(...)``) or a
model; results are dataclasses with ``save``/``load`` (``.npz``) and ``plot()``.
"""
from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

__getattr__, __dir__, _ALL = lazy_exports(__name__, eager=("basin", "continuation", "floquet", "viability"))

if TYPE_CHECKING:  # the public names (``X as X``: re-exported), read by lazy_exports and type checkers
    from slipcas.analysis.basin import BasinResult as BasinResult
    from slipcas.analysis.basin import ParameterBasinResult as ParameterBasinResult
    from slipcas.analysis.basin import basin as basin
    from slipcas.analysis.basin import parameter_basin as parameter_basin
    from slipcas.analysis.continuation import ContinuationResult as ContinuationResult
    from slipcas.analysis.continuation import continuation as continuation
    from slipcas.analysis.errors import NoFixedPoint as NoFixedPoint
    from slipcas.analysis.errors import NoViableCell as NoViableCell
    from slipcas.analysis.fixed_point import FixedPoint as FixedPoint
    from slipcas.analysis.fixed_point import find_fixed_point as find_fixed_point
    from slipcas.analysis.floquet import FloquetResult as FloquetResult
    from slipcas.analysis.floquet import adaptive_multipliers as adaptive_multipliers
    from slipcas.analysis.floquet import deadbeat_multipliers as deadbeat_multipliers
    from slipcas.analysis.floquet import floquet as floquet
    from slipcas.analysis.io import load_result as load_result
    from slipcas.analysis.viability import ViabilityResult as ViabilityResult
    from slipcas.analysis.viability import apex_speed as apex_speed
    from slipcas.analysis.viability import viability as viability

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

"""slipcas: spring-mass hopper models, return maps, control and identification on CasADi.

Conventions (state order, signs, units) are on the documentation's conventions page
(``docs/conventions.rst``):
apex state ``X = [z, ydot]`` (m, m/s), parameters ``p = [k, d]`` (N/m, N s/m).
"""
from slipcas import _legacy
from slipcas._version import __version__
from slipcas.errors import (
    ApexBelowTouchdown,
    ArgumentError,
    CompileError,
    HipHitsGround,
    LegAngleOutOfRange,
    NoBottom,
    NoCompression,
    NoLiftoff,
    NoNextApex,
    OutsideApproximation,
    Overdamped,
    SensorError,
    SlipcasError,
    SolverFailed,
    Status,
    StepError,
    UnsafeCacheError,
)

__all__ = [
    "__version__",
    "Slip",
    "TdSlip",
    "StrideResult",
    "ReturnMap",
    "Status",
    "SlipcasError",
    "ArgumentError",
    "CompileError",
    "UnsafeCacheError",
    "SensorError",
    "StepError",
    "ApexBelowTouchdown",
    "NoCompression",
    "NoBottom",
    "NoLiftoff",
    "HipHitsGround",
    "LegAngleOutOfRange",
    "NoNextApex",
    "SolverFailed",
    "OutsideApproximation",
    "Overdamped",
]


_legacy.install()  # old module paths (slipcas.exact_map, ...) keep importing

#: Subpackages reachable as attributes (``slipcas.control``) without an explicit import.
_SUBPACKAGES = ("control", "identification", "models", "maps", "backends", "codegen", "cli", "compiled", "analysis")


#: public names defined in modules that import casadi (imported on first use)
_LAZY = {"Slip": "slipcas.models.slip", "TdSlip": "slipcas.models.tdslip", "StrideResult": "slipcas.maps.outputs",
         "ReturnMap": "slipcas.maps.return_map"}


def __getattr__(name):  # lazy: importing slipcas does not build CasADi graphs
    import importlib

    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    if name in _SUBPACKAGES:
        return importlib.import_module(f"slipcas.{name}")
    raise AttributeError(f"module 'slipcas' has no attribute {name!r}")


def __dir__() -> list[str]:
    """Every public name, also the lazily imported ones (for ``dir()`` and tab completion)."""
    return sorted(set(globals()) | set(__all__) | set(_SUBPACKAGES))

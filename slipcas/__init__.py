"""slipcas: spring-mass hopper models, return maps, control and identification on CasADi.

Conventions (state order, signs, units) are on the documentation's conventions page
(``docs/conventions.rst``):
apex state ``X = [z, ydot]`` (m, m/s), parameters ``p = [k, d]`` (N/m, N s/m).
"""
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
    "Status",
    "SlipcasError",
    "ArgumentError",
    "CompileError",
    "UnsafeCacheError",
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


#: Subpackages reachable as attributes (``slipcas.control``) without an explicit import.
_SUBPACKAGES = ("control", "identification", "analysis")


def __getattr__(name):  # lazy: importing slipcas does not build CasADi graphs
    if name == "Slip":
        from slipcas.slip import Slip

        return Slip
    if name == "TdSlip":
        from slipcas.tdslip import TdSlip

        return TdSlip
    if name in _SUBPACKAGES:
        import importlib

        return importlib.import_module(f"slipcas.{name}")
    raise AttributeError(f"module 'slipcas' has no attribute {name!r}")


def __dir__() -> list[str]:
    """Every public name, also the lazily imported ones (for ``dir()`` and tab completion)."""
    return sorted(set(globals()) | set(__all__) | set(_SUBPACKAGES))

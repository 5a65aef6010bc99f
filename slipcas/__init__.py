"""slipcas: spring-mass hopper models, return maps, control and identification on CasADi.

Conventions (state order, signs, units) are on the documentation's conventions page
(``docs/conventions.rst``):
apex state ``X = [z, ydot]`` (m, m/s), parameters ``p = [k, d]`` (N/m, N s/m).
"""
from typing import TYPE_CHECKING

from slipcas import _legacy
from slipcas._lazy import lazy_exports
from slipcas._version import __version__

_legacy.install()  # old module paths (slipcas.exact_map, ...) keep importing

#: subpackages reachable as attributes (``slipcas.control``) without an explicit import
_SUBPACKAGES = {name: f"slipcas.{name}" for name in (
    "control", "identification", "models", "maps", "backends", "codegen", "cli", "compiled", "analysis")}

__getattr__, __dir__, _ALL = lazy_exports(__name__, _SUBPACKAGES)
__all__ = ["__version__", *_ALL]

if TYPE_CHECKING:  # the same names, for type checkers (``X as X``: re-exported)
    from slipcas.errors import ApexBelowTouchdown as ApexBelowTouchdown
    from slipcas.errors import ArgumentError as ArgumentError
    from slipcas.errors import CompileError as CompileError
    from slipcas.errors import HipHitsGround as HipHitsGround
    from slipcas.errors import LegAngleOutOfRange as LegAngleOutOfRange
    from slipcas.errors import NoBottom as NoBottom
    from slipcas.errors import NoCompression as NoCompression
    from slipcas.errors import NoLiftoff as NoLiftoff
    from slipcas.errors import NoNextApex as NoNextApex
    from slipcas.errors import OutsideApproximation as OutsideApproximation
    from slipcas.errors import Overdamped as Overdamped
    from slipcas.errors import SensorError as SensorError
    from slipcas.errors import SlipcasError as SlipcasError
    from slipcas.errors import SolverFailed as SolverFailed
    from slipcas.errors import Status as Status
    from slipcas.errors import StepError as StepError
    from slipcas.errors import UnsafeCacheError as UnsafeCacheError
    from slipcas.maps.outputs import StrideResult as StrideResult
    from slipcas.maps.return_map import ReturnMap as ReturnMap
    from slipcas.models.slip import Slip as Slip
    from slipcas.models.tdslip import TdSlip as TdSlip

"""Hopper models: dynamics, constants and every model-specific choice (the *problem*).

A model (:class:`HopperModel` subclass) holds its constants (``m``, ``rho0``, ``g``), its
stance dynamics and the hooks through which maps, controllers, the study and the C export
ask it what differs between models (controls, seeds, limits, fallback control, AAS
options). Nothing outside this package checks a model's name.
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__)

if TYPE_CHECKING:  # the same names, for type checkers (``X as X``: re-exported)
    from slipcas.models.base import HopperModel as HopperModel
    from slipcas.models.registry import model_class as model_class
    from slipcas.models.registry import model_from_name as model_from_name
    from slipcas.models.registry import model_names as model_names
    from slipcas.models.registry import register_model as register_model
    from slipcas.models.slip import Slip as Slip
    from slipcas.models.tdslip import TdSlip as TdSlip

"""Hopper models: dynamics, constants and every model-specific choice (the *problem*).

A model (:class:`HopperModel` subclass) holds its constants (``m``, ``rho0``, ``g``), its
stance dynamics and the hooks through which maps, controllers, the study and the C export
ask it what differs between models (controls, seeds, limits, fallback control, AAS
options). Nothing outside this package checks a model's name.
"""
from __future__ import annotations

import importlib

from slipcas.models.registry import model_class, model_from_name, model_names, register_model

#: names defined in modules that import casadi (imported on first use, so that the CLI can
#: refuse a bad argument before casadi is loaded)
_LAZY = {"HopperModel": "slipcas.models.base", "Slip": "slipcas.models.slip", "TdSlip": "slipcas.models.tdslip"}

__all__ = ["HopperModel", "Slip", "TdSlip", "model_class", "model_from_name", "model_names",
           "register_model"]


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'slipcas.models' has no attribute {name!r}")


def __dir__() -> list[str]:
    """Every public name, also the lazily imported ones."""
    return sorted(set(globals()) | set(__all__))

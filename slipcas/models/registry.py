"""The model registry: every hopper model by its ``name``, for whatever picks a model from
text (the CLI, saved tables, studies, benchmarks).

Importing this module is cheap (the built-in models are imported on first use, so the CLI's
``--help`` does not load CasADi).

>>> from slipcas.models.registry import model_from_name
>>> model_from_name("tdslip", m=4.0).name
'tdslip'
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from slipcas.errors import ArgumentError

if TYPE_CHECKING:
    from slipcas.models.base import HopperModel

__all__ = ["MODELS", "model_class", "model_from_name", "model_names", "register_model"]

#: the built-in models: name -> "module:Class", imported on first use
_BUILTIN = {"slip": "slipcas.models.slip:Slip", "tdslip": "slipcas.models.tdslip:TdSlip"}
#: registered model classes by ``name`` (the built-ins once :func:`model_class` loaded them)
MODELS: dict[str, type] = {}


def model_names() -> tuple[str, ...]:
    """Names of every registered model, built-ins first (``("slip", "tdslip", ...)``)."""
    return tuple(_BUILTIN) + tuple(n for n in MODELS if n not in _BUILTIN)


def register_model(cls: type) -> type:
    """Register a :class:`~slipcas.models.base.HopperModel` subclass under its ``name`` (usable as a
    class decorator); returns ``cls``.

    Raises
    ------
    ArgumentError
        ``cls`` is not a HopperModel subclass with a ``name``, or another class has the name.
    """
    from slipcas.models.base import HopperModel  # noqa: F811 - the registry itself imports no casadi

    if not (isinstance(cls, type) and issubclass(cls, HopperModel)) or not isinstance(getattr(cls, "name", None), str):
        raise ArgumentError(f"cls must be a HopperModel subclass with a name, got {cls!r}")
    other = MODELS.get(cls.name)
    if other is None and cls.name in _BUILTIN:
        other = model_class(cls.name)
    if other is not None and other is not cls:
        raise ArgumentError(f"model name {cls.name!r} is already registered for {other.__name__}")
    MODELS[cls.name] = cls
    return cls


def model_class(name: str) -> "type[HopperModel]":
    """The model class registered as ``name``.

    Raises
    ------
    ArgumentError
        A ``ValueError`` naming the model and listing the known names.
    """
    if isinstance(name, str) and name not in MODELS and name in _BUILTIN:
        module, attr = _BUILTIN[name].split(":")
        MODELS[name] = getattr(importlib.import_module(module), attr)
    cls = MODELS.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ArgumentError(f"model must be {' or '.join(repr(n) for n in model_names())}, got {name!r}")
    return cls


def model_from_name(name: str, **constants: Any) -> "HopperModel":
    """A model instance ``model_class(name)(**constants)`` (constants ``m``, ``rho0``, ``g``
    in kg, m, m/s^2; the model's defaults for those not given)."""
    return model_class(name)(**constants)

"""The model registry: every hopper model by its ``name``, for whatever picks a model from
text (the CLI, saved tables, studies, benchmarks).

>>> from slipcas.registry import model_from_name
>>> model_from_name("tdslip", m=4.0).name
'tdslip'
"""
from __future__ import annotations

from typing import Any

from slipcas.errors import ArgumentError
from slipcas.model import HopperModel

__all__ = ["MODELS", "model_class", "model_from_name", "register_model"]

#: model classes by ``name``; :func:`register_model` adds one
MODELS: dict[str, type[HopperModel]] = {}


def register_model(cls: type[HopperModel]) -> type[HopperModel]:
    """Register a :class:`~slipcas.model.HopperModel` subclass under its ``name`` (usable as a
    class decorator); returns ``cls``.

    Raises
    ------
    ArgumentError
        ``cls`` is not a HopperModel subclass with a ``name``, or another class has the name.
    """
    if not (isinstance(cls, type) and issubclass(cls, HopperModel)) or not isinstance(getattr(cls, "name", None), str):
        raise ArgumentError(f"cls must be a HopperModel subclass with a name, got {cls!r}")
    other = MODELS.get(cls.name)
    if other is not None and other is not cls:
        raise ArgumentError(f"model name {cls.name!r} is already registered for {other.__name__}")
    MODELS[cls.name] = cls
    return cls


def model_class(name: str) -> type[HopperModel]:
    """The model class registered as ``name``.

    Raises
    ------
    ArgumentError
        A ``ValueError`` naming the model and listing the known names.
    """
    cls = MODELS.get(name) if isinstance(name, str) else None
    if cls is None:
        raise ArgumentError(f"model must be one of {', '.join(repr(n) for n in MODELS)}, got {name!r}")
    return cls


def model_from_name(name: str, **constants: Any) -> HopperModel:
    """A model instance ``model_class(name)(**constants)`` (constants ``m``, ``rho0``, ``g``
    in kg, m, m/s^2; the model's defaults for those not given)."""
    return model_class(name)(**constants)


def _register_builtin() -> None:
    from slipcas.slip import Slip
    from slipcas.tdslip import TdSlip

    register_model(Slip)
    register_model(TdSlip)


_register_builtin()

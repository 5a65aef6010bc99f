"""The words of the public API, defined once (listed on the design page, "One vocabulary").

* **kind** -- which return map: ``"exact"`` (the exact map, the thesis' ESM) or
  ``"approx"`` (the approximate analytic map, AAS). Arguments that pick the map of a role
  are named after the role and take a kind: ``Deadbeat(model, map=kind)``,
  ``AdaptiveController(predictor=kind, deadbeat=kind)``, ``build_table(map=kind)``,
  ``plant_from_model(kind=...)``, ``model.evaluate(kind=...)``.
* **map options** -- the options of one map kind as a dict, ``map_options={...}``; where a
  component builds maps of both kinds, ``approx_options={...}`` and
  ``exact_options={...}``.
* **compiled** -- ``True`` (compile to C, fail if no compiler), ``False`` (CasADi's
  virtual machine) or ``"auto"`` (C when a compiler is found, else the VM, with one line
  on stderr).
* **model** -- a :class:`~slipcas.models.HopperModel` instance, or its registered name
  (``"slip"``, ``"tdslip"``) where only the default constants make sense.
* **results** -- dataclasses with attributes, never bare dicts: :class:`StrideResult`,
  ``DeadbeatResult``, ``UpdateInfo``, ``SimulationResult``, ``StudyResult``.

The old spellings (``approx=True`` on ``evaluate``, ``method=`` on plants, ``**options``
on ``Deadbeat`` and ``build_table``, ``map_options=`` meaning the AAS options of a
controller) keep working until slipcas ``REMOVED_IN`` (:mod:`slipcas._version`) with a
:class:`DeprecationWarning` that names the new spelling and that release.
"""
from __future__ import annotations

import warnings
from typing import Any, Literal

from slipcas._version import REMOVED_IN
from slipcas.errors import ArgumentError

__all__ = ["MAP_KINDS", "Compiled", "check_kind", "resolve_kind", "check_compiled", "renamed_argument",
           "warn_deprecated"]

#: the two map kinds
MAP_KINDS = ("exact", "approx")

#: the ``compiled=`` argument: compiled C (True), the CasADi VM (False) or ``"auto"``
Compiled = bool | Literal["auto"]


def check_kind(kind: Any, name: str = "kind") -> str:
    """``kind`` if it is a map kind, else :class:`~slipcas.ArgumentError` naming ``name``."""
    if kind not in MAP_KINDS:
        raise ArgumentError(f"{name} must be 'exact' or 'approx', got {kind!r}")
    return kind


def resolve_kind(kind: Any, approx: bool | None = None, name: str = "kind") -> str:
    """The map kind from ``kind``, or from the deprecated ``approx`` flag when given."""
    if approx is not None:
        warn_deprecated("approx=True/False is deprecated: use kind='approx' / kind='exact'",
                        stacklevel=4)
        if approx not in (True, False):
            raise ArgumentError(f"approx must be True or False, got {approx!r}")
        return "approx" if approx else "exact"
    return check_kind(kind, name)


def check_compiled(compiled: Any, name: str = "compiled") -> Compiled:
    """``compiled`` if it is ``True``, ``False`` or ``"auto"``."""
    if compiled is True or compiled is False:
        return compiled
    if compiled == "auto":
        return "auto"
    raise ArgumentError(f"{name} must be True, False or 'auto', got {compiled!r}")


def renamed_argument(where: str, old: str, new: str, stacklevel: int = 3) -> None:
    """Warn that argument ``old`` of ``where`` is now spelled ``new``."""
    warn_deprecated(f"{where}: {old}= is deprecated, use {new}=", stacklevel=stacklevel + 1)


def warn_deprecated(message: str, stacklevel: int = 3) -> None:
    """A :class:`DeprecationWarning` of ``message``, with the release that removes the old
    spelling (``REMOVED_IN``) appended."""
    warnings.warn(f"{message} (removed in slipcas {REMOVED_IN})", DeprecationWarning, stacklevel=stacklevel)

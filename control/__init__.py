"""slipcas.control: deadbeat control by inverting a return map, deadbeat tables,
once-per-step adaptive control (eq. 3.8) and stride-by-stride simulation.

Controllers take a model and a map; simulations take any plant callable
``(X, u) -> X_next``, so a real robot can stand in for the simulator.
"""
from __future__ import annotations

import importlib

# Imported eagerly: the submodule and the function share the name ``simulate``; binding
# the function here, after the submodule's first import, keeps ``slipcas.control.simulate``
# the function for ``from slipcas.control import simulate`` and attribute access.
from slipcas.control.simulate import SimulationResult, simulate  # noqa: F401

_EXPORTS = {
    "Deadbeat": "slipcas.control.deadbeat",
    "DeadbeatLimits": "slipcas.control.deadbeat",
    "InfeasibleGoal": "slipcas.control.deadbeat",
    "DeadbeatTable": "slipcas.control.table",
    "build_table": "slipcas.control.table",
    "AdaptiveController": "slipcas.control.adaptive",
}

__all__ = sorted([*_EXPORTS, "simulate", "SimulationResult"])


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    raise AttributeError(f"module 'slipcas.control' has no attribute {name!r}")


def __dir__() -> list[str]:
    """Every public name, also the lazily imported ones (for ``dir()`` and tab completion)."""
    return sorted(set(globals()) | set(__all__))

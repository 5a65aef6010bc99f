"""slipcas.control: deadbeat control by inverting a return map, deadbeat tables,
once-per-step adaptive control (eq. 3.8) and stride-by-stride simulation.

Controllers take a model and a map; simulations take any plant callable
``(X, u) -> X_next``, so a real robot can stand in for the simulator.
"""
from __future__ import annotations

import importlib

#: public name -> module that defines it (imported on first use: importing slipcas.control
#: builds no CasADi graph)
_EXPORTS = {
    "Deadbeat": "slipcas.control.deadbeat.solver",
    "DeadbeatLimits": "slipcas.control.deadbeat.limits",
    "DeadbeatResult": "slipcas.control.deadbeat.solver",
    "DeadbeatStatus": "slipcas.control.deadbeat.solver",
    "InfeasibleGoal": "slipcas.control.deadbeat.solver",
    "DeadbeatTable": "slipcas.control.deadbeat.table",
    "TableFileError": "slipcas.control.deadbeat.table",
    "build_table": "slipcas.control.deadbeat.table",
    "AdaptiveController": "slipcas.control.adaptive.controller",
    "UpdateInfo": "slipcas.control.adaptive.controller",
    "UpdateStatus": "slipcas.control.adaptive.update_law",
    "simulate": "slipcas.control.simulation.loop",
    "Controller": "slipcas.control.simulation.protocols",
    "Plant": "slipcas.control.simulation.protocols",
    "SimulationResult": "slipcas.control.simulation.loop",
    "RobotPlant": "slipcas.control.simulation.robot",
    "run_study": "slipcas.control.studies.montecarlo",
    "StudyResult": "slipcas.control.studies.montecarlo",
    "run_scenario": "slipcas.control.studies.scenarios",
}
#: subpackages (``slipcas.control.plants`` is the public path of
#: :mod:`slipcas.control.simulation.plants`)
_SUBPACKAGES = {"deadbeat": "slipcas.control.deadbeat", "adaptive": "slipcas.control.adaptive",
                "simulation": "slipcas.control.simulation", "studies": "slipcas.control.studies",
                "plants": "slipcas.control.simulation.plants"}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(_EXPORTS[name]), name)
    if name in _SUBPACKAGES:
        return importlib.import_module(_SUBPACKAGES[name])
    raise AttributeError(f"module 'slipcas.control' has no attribute {name!r}")


def __dir__() -> list[str]:
    """Every public name, also the lazily imported ones (for ``dir()`` and tab completion)."""
    return sorted(set(globals()) | set(__all__) | set(_SUBPACKAGES))

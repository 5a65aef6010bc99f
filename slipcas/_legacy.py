"""Module paths of slipcas 0.x before the re-layout into subpackages, kept importable.

``import slipcas.exact_map`` (or ``from slipcas.control.table import build_table``) returns
the module at its new path (the same module object, so private names and monkeypatching
work) and warns once with a :class:`DeprecationWarning` naming the new path. The paths
that the conventions promise -- ``slipcas.compiled`` and ``slipcas.control.plants`` -- stay
without a warning. ``slipcas.control.simulate`` is the function; its former module is
:mod:`slipcas.control.simulation.loop`.
"""
from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
import warnings

from slipcas._version import REMOVED_IN

#: old module path -> new module path
MOVED: dict[str, str] = {
    "slipcas.model": "slipcas.models.base",
    "slipcas.slip": "slipcas.models.slip",
    "slipcas.tdslip": "slipcas.models.tdslip",
    "slipcas.registry": "slipcas.models.registry",
    "slipcas.sampling": "slipcas.models.sampling",
    "slipcas.exact_map": "slipcas.maps.exact",
    "slipcas.hybrid": "slipcas.maps.hybrid",
    "slipcas.integrate": "slipcas.maps.integrate",
    "slipcas.tableau": "slipcas.maps.tableau",
    "slipcas.reference": "slipcas.maps.reference",
    "slipcas.trajectory": "slipcas.maps.trajectory",
    "slipcas.approx": "slipcas.maps.approx.common",
    "slipcas.approx_slip": "slipcas.maps.approx.slip",
    "slipcas.approx_tdslip": "slipcas.maps.approx.tdslip",
    "slipcas.inline": "slipcas.backends.inline",
    "slipcas.compiled": "slipcas.backends.compiled",
    "slipcas.codegen_templates": "slipcas.codegen.templates",
    "slipcas.codegen_native": "slipcas.codegen.native",
    "slipcas.control.energy": "slipcas.control.deadbeat.energy",
    "slipcas.control.limits": "slipcas.control.deadbeat.limits",
    "slipcas.control.table": "slipcas.control.deadbeat.table",
    "slipcas.control.update_law": "slipcas.control.adaptive.update_law",
    "slipcas.control.goals": "slipcas.control.simulation.goals",
    "slipcas.control.plants": "slipcas.control.simulation.plants",
    "slipcas.control.result_plot": "slipcas.control.simulation.result_plot",
    "slipcas.control.study": "slipcas.control.studies.montecarlo",
    "slipcas.control.study_engine": "slipcas.control.studies.engine",
    "slipcas.control.study_report": "slipcas.control.studies.report",
    "slipcas.control.scenarios": "slipcas.control.studies.scenarios",
    "slipcas.control.scenario_plots": "slipcas.control.studies.scenario_plots",
}
#: old paths that are public for good (no warning)
KEPT = frozenset({"slipcas.compiled", "slipcas.control.plants"})


class _MovedModuleFinder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Meta-path finder that answers an old path with the module at its new path."""

    def __init__(self) -> None:
        self._specs: dict[int, object] = {}

    def find_spec(self, fullname, path=None, target=None):
        if fullname not in MOVED:
            return None
        return importlib.util.spec_from_loader(fullname, self)

    def create_module(self, spec):
        new = MOVED[spec.name]
        if spec.name not in KEPT:
            warnings.warn(f"{spec.name} moved to {new}; the old path is removed in slipcas {REMOVED_IN}",
                          DeprecationWarning, stacklevel=2)
        module = importlib.import_module(new)
        self._specs[id(module)] = module.__spec__  # the import system overwrites it; restored below
        return module

    def exec_module(self, module) -> None:
        module.__spec__ = self._specs.pop(id(module), module.__spec__)


def install() -> None:
    """Put the finder on ``sys.meta_path`` (once)."""
    if not any(isinstance(f, _MovedModuleFinder) for f in sys.meta_path):
        sys.meta_path.append(_MovedModuleFinder())

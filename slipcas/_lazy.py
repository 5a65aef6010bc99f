"""Public names of a package imported on first use: the one style of the package
``__init__`` files.

A package lists its public names and the module that defines each; importing the package
imports none of them (no CasADi graph, no scipy), and ``from package import name`` or
``package.name`` imports the defining module then::

    _EXPORTS = {"Deadbeat": "slipcas.control.deadbeat.solver", ...}
    __getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)

A public function that shares its module's name (``slipcas.analysis.viability``, the
function, in the module of that name) goes in ``eager``: importing the submodule would
otherwise leave the module, not the function, as the package attribute.
"""
from __future__ import annotations

import importlib
import importlib.util
import sys
from typing import Any, Callable, Iterable, Mapping


def lazy_exports(package: str, exports: Mapping[str, str], subpackages: Mapping[str, str] | None = None,
                 eager: Iterable[str] = ()) -> tuple[Callable[[str], Any], Callable[[], list[str]], list[str]]:
    """``(__getattr__, __dir__, __all__)`` for the package named ``package``.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    exports : mapping
        Public name -> the module that defines it.
    subpackages : mapping, optional
        Attribute -> module reachable as an attribute without an explicit import.
    eager : iterable of str
        Names of ``exports`` bound at once (a function named like its module).
    """
    exports = dict(exports)
    subpackages = dict(subpackages or {})
    module = sys.modules[package]
    for name in eager:
        setattr(module, name, getattr(importlib.import_module(exports[name]), name))

    def __getattr__(name: str) -> Any:
        if name in exports:
            value = getattr(importlib.import_module(exports[name]), name)
            setattr(module, name, value)  # found in the module's dict from now on
            return value
        if name in subpackages:
            return importlib.import_module(subpackages[name])
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        """Every public name, also those not imported yet (``dir()``, tab completion)."""
        return sorted(set(vars(module)) | set(exports) | set(subpackages))

    return __getattr__, __dir__, sorted(exports)


def lazy_import(name: str) -> Any:
    """The module ``name``, executed on its first attribute access
    (:class:`importlib.util.LazyLoader`): how the command line declares the layers it runs
    at module level yet refuses a bad argument before any of them (casadi, scipy) loads.
    A module imported already is returned as it is."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.find_spec(name)
    if spec is None or spec.loader is None:
        raise ModuleNotFoundError(f"no module named {name!r}", name=name)
    loader = importlib.util.LazyLoader(spec.loader)
    spec.loader = loader
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    loader.exec_module(module)
    parent, _, child = name.rpartition(".")
    if parent and not hasattr(sys.modules[parent], child):  # as an import binds it
        setattr(sys.modules[parent], child, module)
    return module

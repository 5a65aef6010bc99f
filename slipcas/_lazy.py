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

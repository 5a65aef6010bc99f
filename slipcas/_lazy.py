"""Public names of a package imported on first use: the one style of the package
``__init__`` files.

A package imports its public names under ``if TYPE_CHECKING:`` (what type checkers read)
and hands the rest to :func:`lazy_exports`, which reads that block as the table of where
each name is defined; importing the package imports none of them (no CasADi graph, no
scipy), and ``from package import name`` or ``package.name`` imports the defining module
then::

    __getattr__, __dir__, __all__ = lazy_exports(__name__)

    if TYPE_CHECKING:
        from slipcas.control.deadbeat.solver import Deadbeat as Deadbeat

A public function that shares its module's name (``slipcas.analysis.viability``, the
function, in the module of that name) goes in ``eager``: importing the submodule would
otherwise leave the module, not the function, as the package attribute.
"""
from __future__ import annotations

import ast
import importlib
import importlib.util
import sys
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping


def _declared(package: str, path: str) -> dict[str, str]:
    """Name -> defining module of the imports in the ``if TYPE_CHECKING:`` block of the
    package ``__init__`` at ``path`` (relative imports resolved against ``package``)."""
    tree = ast.parse(Path(path).read_text())
    out: dict[str, str] = {}
    for node in tree.body:
        if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING":
            for imp in node.body:
                if isinstance(imp, ast.ImportFrom):
                    base = imp.module or ""
                    if imp.level:
                        parts = package.split(".")
                        base = ".".join(parts[:len(parts) - imp.level + 1] + ([base] if base else []))
                    out.update({a.asname or a.name: base for a in imp.names})
    return out


def lazy_exports(package: str, subpackages: Mapping[str, str] | None = None, eager: Iterable[str] = ()
                 ) -> tuple[Callable[[str], Any], Callable[[], list[str]], list[str]]:
    """``(__getattr__, __dir__, __all__)`` for the package named ``package``, whose public
    names are the imports of its ``if TYPE_CHECKING:`` block (written once: type checkers
    read them as imports, this function as the table of where each name is defined).

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    subpackages : mapping, optional
        Attribute -> module reachable as an attribute without an explicit import.
    eager : iterable of str
        Names bound at once (a function named like its module).
    """
    module = sys.modules[package]
    exports = _declared(package, module.__file__)
    subpackages = dict(subpackages or {})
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

"""The layers of the package, bottom up, written once: ``tests/test_layout.py`` checks the
imports of the code against them and ``docs/figures/make_figures.py`` draws them.

A module may import, at module level, the modules of its own layer and of any layer below
it; never one above. The ranks are the design: the maps take any model object
they are given, the controllers take a map or any plant, and the command line, the C export
and the gait analysis sit on top of everything they drive.
"""
from __future__ import annotations

import ast
from pathlib import Path

#: (layer name, packages in it bottom up); a package's rank is its position in this list
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("foundation", ("slipcas._version", "slipcas._lazy", "slipcas.errors", "slipcas.vocabulary",
                    "slipcas.precision", "slipcas.arguments", "slipcas.atomic", "slipcas.progress",
                    "slipcas.figures", "slipcas._legacy", "slipcas._layout")),
    ("evaluation", ("slipcas.backends", "slipcas.cluster")),
    ("maps", ("slipcas.maps",)),
    ("models", ("slipcas.models", "slipcas.estimation")),
    ("control", ("slipcas.control.deadbeat", "slipcas.control.simulation", "slipcas.control.adaptive",
                 "slipcas.control.studies", "slipcas.control")),
    ("identification", ("slipcas.identification", "slipcas.identification.running")),
    ("analysis and C export", ("slipcas.analysis", "slipcas.codegen")),
    ("command line", ("slipcas", "slipcas.cli", "slipcas.__main__")),
)

#: source folder of each top package (``control/`` and ``identification/`` are installed
#: inside ``slipcas``)
FOLDERS = {"slipcas": "slipcas", "slipcas.control": "control", "slipcas.identification": "identification"}


def rank(package: str) -> int:
    """Position of the layer that holds ``package`` in :data:`LAYERS` (0: the bottom)."""
    return next(i for i, (_, pkgs) in enumerate(LAYERS) if package in pkgs)


def layer_of(package: str) -> str:
    """The name of the layer that holds ``package``."""
    return next(name for name, pkgs in LAYERS if package in pkgs)


def modules(root: Path | None = None) -> dict[str, Path]:
    """Every module of the package: dotted name -> file. ``root``: a repository checkout
    (its ``slipcas/``, ``control/`` and ``identification/`` folders); default: wherever the
    installed packages are."""
    import importlib

    folders = ({pkg: root / folder for pkg, folder in FOLDERS.items()} if root is not None else
               {pkg: Path(importlib.import_module(pkg).__file__).parent for pkg in FOLDERS})
    out = {}
    for pkg, folder in folders.items():
        others = [f for p, f in folders.items() if p != pkg and f.is_relative_to(folder)]
        for path in sorted(folder.rglob("*.py")):
            if any(path.is_relative_to(o) for o in others):
                continue
            parts = path.relative_to(folder).with_suffix("").parts
            out[".".join((pkg, *parts)).removesuffix(".__init__")] = path
    return out


def package_of(module: str) -> str:
    """The package of :data:`LAYERS` that holds ``module`` (the longest listed prefix)."""
    listed = sorted((p for _, pkgs in LAYERS for p in pkgs), key=len, reverse=True)
    for p in listed:
        if module == p or module.startswith(p + "."):
            return p
    raise KeyError(f"{module} is in no package of slipcas._layout.LAYERS: add it to its layer")


def module_imports(path: Path, name: str) -> set[str]:
    """The package modules that the module ``name`` (file ``path``) imports at module level,
    lazily declared ones (``lazy_import("...")``) included; functions and classes not, nor
    a package ``__init__``'s ``if TYPE_CHECKING:`` block (the names it re-exports, imported
    only by type checkers)."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()

    def visit(nodes):
        for node in nodes:
            if isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    parts = package.split(".")
                    base = ".".join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
                found.add(base)
            elif isinstance(node, ast.Import):
                found.update(a.name for a in node.names)
            elif isinstance(node, (ast.If, ast.Try)):
                if path.name == "__init__.py" and getattr(getattr(node, "test", None), "id", "") == "TYPE_CHECKING":
                    continue
                visit(node.body)
                visit(getattr(node, "orelse", []))
                for h in getattr(node, "handlers", []):
                    visit(h.body)
            elif isinstance(node, ast.Assign) and isinstance(node.value, ast.Call) \
                    and getattr(node.value.func, "id", "") == "lazy_import" and node.value.args \
                    and isinstance(node.value.args[0], ast.Constant):
                found.add(node.value.args[0].value)

    visit(tree.body)
    return {m for m in found if m == "slipcas" or m.startswith("slipcas.")}


def import_graph(root: Path | None = None) -> dict[tuple[str, str], int]:
    """``(package, imported package) -> number of module-level imports`` between
    different packages of :data:`LAYERS`."""
    edges: dict[tuple[str, str], int] = {}
    for name, path in modules(root).items():
        src = package_of(name)
        for target in module_imports(path, name):
            dst = package_of(target)
            if dst != src:
                edges[(src, dst)] = edges.get((src, dst), 0) + 1
    return edges

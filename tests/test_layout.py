"""The layout shows the architecture: every package folder is installed, the layers import
only downwards, the old module paths still import (warning once) and the conventions'
paths import without a warning."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest
import tomllib

from slipcas._legacy import KEPT, MOVED

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = {"slipcas": ROOT / "slipcas", "slipcas.control": ROOT / "control",
           "slipcas.identification": ROOT / "identification"}


def _package_folders() -> set[str]:
    out = set()
    for pkg, folder in FOLDERS.items():
        for init in folder.rglob("__init__.py"):
            rel = init.parent.relative_to(folder).parts
            out.add(".".join((pkg, *rel)))
    # data folders are packages too (namespace packages holding package data)
    out.add("slipcas.identification.data")
    return out


def test_pyproject_lists_every_package_folder():
    """A non-editable install takes only the listed packages: a folder missing from the
    list would import from a checkout and be missing from a wheel."""
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    assert listed == _package_folders()


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(a.name for a in node.names)
    return names


def _modules_under(folder: Path):
    for path in sorted(folder.rglob("*.py")):
        yield path, _imports(path)


def test_core_layers_import_only_downwards():
    """In slipcas/, only codegen/, cli/ and analysis/ (which linearises and runs the
    controllers: closed-loop multipliers, basins) reach control and identification; the maps and
    backends never import control; models, maps and backends never import codegen or cli;
    codegen's spec, templates and native never import its exports (no cycle)."""
    up = ("slipcas.control", "slipcas.identification")
    bad = []
    for path, names in _modules_under(ROOT / "slipcas"):
        rel = path.relative_to(ROOT).as_posix()
        top = rel.split("/")[1]
        if top in ("codegen", "cli", "analysis") or rel in ("slipcas/_legacy.py", "slipcas/__main__.py"):
            continue
        for n in names:
            if n.startswith(up) or n.startswith(("slipcas.codegen", "slipcas.cli")):
                bad.append(f"{rel} imports {n}")
    for name in ("spec.py", "templates.py", "native.py"):
        names = _imports(ROOT / "slipcas" / "codegen" / name)
        bad += [f"codegen/{name} imports {n}" for n in names if n.startswith("slipcas.codegen.exports")]
    assert bad == []


def test_identification_does_not_import_control():
    bad = [f"{p.relative_to(ROOT)}: {n}" for p, names in _modules_under(ROOT / "identification")
           for n in names if n.startswith("slipcas.control")]
    assert bad == []


OLD_PATHS = r"""
import importlib, sys, warnings
from slipcas._legacy import MOVED, KEPT
out = []
for old, new in sorted(MOVED.items()):
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        mod = importlib.import_module(old)
    dep = [x for x in w if issubclass(x.category, DeprecationWarning) and new in str(x.message)]
    same = mod is importlib.import_module(new) and mod.__spec__.name == new
    out.append(f"{old} {same} {len(dep) == (0 if old in KEPT else 1)}")
print("\n".join(out))
"""


def test_old_module_paths_import_the_same_module_and_warn():
    out = subprocess.run([sys.executable, "-c", OLD_PATHS], capture_output=True, text=True, timeout=300,
                         check=True).stdout.strip().split("\n")
    assert out == [f"{old} True True" for old in sorted(MOVED)]


CONVENTION_PATHS = """
import slipcas
from slipcas.compiled import NativeFunction
from slipcas.control.plants import plant_from_model
from slipcas.control import DeadbeatTable, Deadbeat, AdaptiveController, InfeasibleGoal, simulate
from slipcas.identification import read_hop_log, identify, synthesize_hop_log
import slipcas.control.plants as plants
print(callable(simulate), plants.plant_from_model is plant_from_model, slipcas.control.plants is plants)
"""


def test_paths_the_conventions_name_import_without_warnings():
    r = subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c", CONVENTION_PATHS],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["True", "True", "True"]


def test_simulate_is_the_function_not_a_module():
    import slipcas.control
    import slipcas.control.simulation.loop  # noqa: F401  (importing the module must not rebind it)

    assert callable(slipcas.control.simulate)
    assert slipcas.control.simulate is slipcas.control.simulation.loop.simulate


@pytest.mark.parametrize("old", sorted(KEPT))
def test_kept_paths_are_in_the_moved_table(old):
    assert old in MOVED


#: the command line's package discovers its subcommand modules instead of exporting names
NOT_LIBRARY_PACKAGES = {"slipcas.cli"}


def _init_exports(path: Path) -> tuple[set[str], bool]:
    """The names imported under ``if TYPE_CHECKING:`` and whether the package uses
    ``lazy_exports``."""
    tree = ast.parse(path.read_text())
    typed: set[str] = set()
    uses = False
    for node in tree.body:
        if isinstance(node, ast.If) and getattr(node.test, "id", "") == "TYPE_CHECKING":
            typed = {a.asname or a.name for n in node.body if isinstance(n, ast.ImportFrom) for a in n.names}
        if isinstance(node, ast.Assign) and "lazy_exports" in ast.unparse(node.value):
            uses = True
    return typed, uses


def test_package_inits_are_lazy_in_one_style():
    """Every package ``__init__`` that exports names declares them once, as imports under
    ``if TYPE_CHECKING:`` that ``slipcas._lazy.lazy_exports`` resolves on first use; every
    declared name and every name of ``__all__`` resolves."""
    import importlib

    checked = 0
    for pkg, folder in FOLDERS.items():
        for init in sorted(folder.rglob("__init__.py")):
            rel = init.parent.relative_to(folder).parts
            name = ".".join((pkg, *rel))
            if name in NOT_LIBRARY_PACKAGES:
                continue
            typed, uses = _init_exports(init)
            if not typed:
                assert "import" not in "".join(
                    ln for ln in init.read_text().splitlines(True) if ln.startswith(("from slipcas", "from ."))), name
                continue
            assert uses, f"{name} does not use lazy_exports"
            module = importlib.import_module(name)
            for n in typed:
                assert getattr(module, n) is not None, f"{name}.{n}"
            assert all(hasattr(module, n) for n in module.__all__), name
            checked += 1
    assert checked >= 10


#: the imports of the package that stay inside functions, each with its reason: the log
#: readers dispatch to the bag reader and the synthetic log, which build on the readers'
#: records (a cycle at module level); the model registry imports no casadi
LOCAL_IMPORTS = {
    ("identification/log_io.py", ".rosbag_io"), ("identification/log_io.py", ".synthetic"),
    ("identification/rosbag_io.py", ".log_io"), ("identification/rosbag_io.py", ".running.log_io"),
    ("identification/running/log_io.py", "..log_io"), ("identification/running/log_io.py", "..rosbag_io"),
    ("identification/synthetic.py", ".log_io"), ("slipcas/models/registry.py", "slipcas.models.base"),
}


def test_dependencies_are_visible_at_module_level():
    """Who uses whom is read off the top of each module: the package imports its own
    modules at module level (upper layers included: codegen, analysis and cli import
    control and identification there), except the few cycles named in LOCAL_IMPORTS."""
    found = set()
    for folder in ("slipcas", "control", "identification"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            for fn in ast.walk(ast.parse(path.read_text())):
                if not isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    continue
                for node in ast.walk(fn):
                    if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("slipcas")):
                        found.add((path.relative_to(ROOT).as_posix(), "." * node.level + (node.module or "")))
                    elif isinstance(node, ast.Import):
                        found |= {(path.relative_to(ROOT).as_posix(), a.name) for a in node.names
                                  if a.name.startswith("slipcas")}
    assert found - LOCAL_IMPORTS == set()


def test_layers_as_written_in_slipcas_layout():
    """Every module belongs to a package of ``slipcas._layout.LAYERS`` and imports, at module
    level (lazily declared imports included), only its own layer and the layers below; the
    design page's figure is drawn from the same graph."""
    from slipcas import _layout

    mods = _layout.modules(ROOT)
    assert all(_layout.package_of(m) for m in mods)
    up = [f"{a} ({_layout.layer_of(a)}) imports {b} ({_layout.layer_of(b)})"
          for (a, b) in _layout.import_graph(ROOT) if _layout.rank(b) > _layout.rank(a)]
    assert up == []
    # and the graph is not empty: the check reads real imports
    assert ("slipcas.maps", "slipcas.backends") in _layout.import_graph(ROOT)

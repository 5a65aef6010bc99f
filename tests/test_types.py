"""The public API type-checks: mypy, with the configuration of pyproject.toml, reports no
error in the modules that define what ``slipcas``, ``slipcas.control`` and
``slipcas.identification`` export (the package ships ``py.typed``, so users' type checkers
read these hints)."""
from __future__ import annotations

import importlib
import os
import subprocess
import sys
from pathlib import Path

import pytest
import tomllib

ROOT = Path(__file__).resolve().parents[1]

#: the public modules: those defining the names of the three public ``__init__`` files (their
#: imports and lazy ``_EXPORTS`` tables) and the subpackages users import from (models, maps,
#: backends, estimation, analysis, codegen's ``generate``) and the two whose types the public
#: signatures use (ArrayLike, PlotTarget), as paths of the installed layout
#: (``slipcas/control`` is the checkout's ``control/``). Their imports are read for types only.
PUBLIC = (
    "slipcas/__init__.py", "slipcas/errors.py", "slipcas/vocabulary.py", "slipcas/precision.py",
    "slipcas/arguments.py", "slipcas/figures.py",
    "slipcas/models", "slipcas/maps", "slipcas/backends", "slipcas/estimation", "slipcas/analysis",
    "slipcas/codegen/__init__.py", "slipcas/codegen/exports.py",
    "slipcas/control/__init__.py", "slipcas/control/simulation", "slipcas/control/adaptive",
    "slipcas/control/deadbeat", "slipcas/control/studies",
    "slipcas/identification/__init__.py", "slipcas/identification/fit.py",
    "slipcas/identification/result.py", "slipcas/identification/log_io.py",
    "slipcas/identification/segmentation.py", "slipcas/identification/synthetic.py",
    "slipcas/identification/running",
)


def _installed_layout(where: Path) -> Path:
    """A tree of symbolic links with the installed layout (``slipcas/control`` ->
    ``control/``), so that mypy sees every module under its public name and follows
    ``slipcas.control...`` imports into the checkout."""
    pkg = where / "slipcas"
    pkg.mkdir(parents=True, exist_ok=True)
    links = {p.name: p for p in (ROOT / "slipcas").iterdir() if p.name != "__pycache__"}
    links.update(control=ROOT / "control", identification=ROOT / "identification")
    for name, target in links.items():
        link = pkg / name
        if link.is_symlink() and Path(os.readlink(link)) == target:
            continue
        if link.is_symlink():
            link.unlink()
        link.symlink_to(target, target_is_directory=target.is_dir())
    for stale in pkg.iterdir():
        if stale.is_symlink() and stale.name not in links:
            stale.unlink()
    return where


def _covered(module: str) -> bool:
    path = module.replace(".", "/")
    return any(path == p.removesuffix(".py").removesuffix("/__init__") or path.startswith(p + "/")
               for p in PUBLIC)


def test_the_list_holds_every_module_that_defines_a_public_name():
    """Each name of the three packages' ``__all__`` is defined in a module of the list (a new
    export from another module fails here, rather than leaving the check), and every path of
    the list exists in the checkout."""
    checkout = {"slipcas/control": ROOT / "control", "slipcas/identification": ROOT / "identification"}
    for path in PUBLIC:
        head = "/".join(path.split("/")[:2])
        real = checkout[head] / path[len(head) + 1:] if head in checkout else ROOT / path
        assert real.exists(), path
    missing = set()
    for package in ("slipcas", "slipcas.control", "slipcas.identification"):
        pkg = importlib.import_module(package)
        for name in pkg.__all__:
            module = getattr(getattr(pkg, name), "__module__", None) or package
            if module.startswith("slipcas") and not _covered(module):
                missing.add(f"{package}.{name} (from {module})")
    assert not missing, sorted(missing)


def test_mypy_is_clean_on_the_public_modules(request):
    pytest.importorskip("mypy", reason="mypy is in the test extra")
    cache = getattr(request.config, "cache", None)  # (None under -p no:cacheprovider)
    base = Path(cache.mkdir("mypy")) if cache is not None else request.getfixturevalue("tmp_path")
    try:
        tree = _installed_layout(base / "tree")
    except OSError as exc:  # pragma: no cover - a file system without symbolic links
        pytest.skip(f"no symbolic links here: {exc}")
    assert "mypy" in tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]
    run = subprocess.run(
        [sys.executable, "-m", "mypy", "--config-file", str(ROOT / "pyproject.toml"),
         "--cache-dir", str(base / "cache"), "--no-color-output", "--no-error-summary", *PUBLIC],
        cwd=tree, capture_output=True, text=True, timeout=600)
    errors = run.stdout.strip()
    assert run.returncode == 0 and not errors, f"mypy found errors (exit {run.returncode}):\n{errors}\n{run.stderr}"

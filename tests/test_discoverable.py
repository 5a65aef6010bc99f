"""A new user's first look: ``dir()`` lists every public name, the version lives once,
long work shows progress, first-time compilation says so, results plot themselves."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

DIR_CHECK = r"""
import sys, slipcas, slipcas.control as c, slipcas.identification as i
lazy_before = [m for m in ("slipcas.control.adaptive", "slipcas.control.table", "slipcas.slip")
               if m in sys.modules]
listed = {m.__name__: [n for n in m.__all__ if n not in dir(m)] for m in (slipcas, c, i)}
lazy_after_dir = [m for m in ("slipcas.control.adaptive", "slipcas.control.table", "slipcas.slip")
                  if m in sys.modules]
unresolved = [f"{m.__name__}.{n}" for m in (slipcas, c, i) for n in m.__all__ if getattr(m, n, None) is None]
print(lazy_before, listed, lazy_after_dir, unresolved,
      "AdaptiveController" in dir(c), "control" in dir(slipcas), "Slip" in dir(slipcas))
"""


def test_dir_lists_every_public_name_and_stays_lazy():
    """Fresh interpreter: dir() shows the lazy names (AdaptiveController, Slip) without
    importing their modules, and every name in ``__all__`` resolves."""
    out = subprocess.run([sys.executable, "-c", DIR_CHECK], capture_output=True, text=True,
                         timeout=120, check=True).stdout.strip()
    empty = {"slipcas": [], "slipcas.control": [], "slipcas.identification": []}
    assert out == f"[] {empty} [] [] True True True"


def test_subpackages_are_attributes():
    import slipcas
    import slipcas.control

    assert slipcas.control is sys.modules["slipcas.control"]
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        slipcas.nope  # noqa: B018


def test_version_lives_in_one_place():
    """pyproject.toml takes the version from slipcas/_version.py; no second literal."""
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    import slipcas

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    attr = project["tool"]["setuptools"]["dynamic"]["version"]["attr"]
    assert attr == "slipcas._version.__version__"
    assert slipcas.__version__.count(".") == 2

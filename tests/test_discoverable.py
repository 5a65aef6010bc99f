"""A new user's first look: ``dir()`` lists every public name, the version lives once,
long work shows progress, first-time compilation says so, results plot themselves."""
from __future__ import annotations

import io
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


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def _draw(stream, n=5, **kw) -> str:
    from slipcas.progress import Progress

    with Progress(n, label="study slip", stream=stream, min_interval=0.0, **kw) as bar:
        for _ in range(n):
            bar.update(1)
    assert bar.done == n and bar.rate() > 0
    return stream.getvalue()


def test_progress_is_tqdm_on_a_terminal_only_unless_forced():
    """Terminal: tqdm redraws in place (carriage returns); a log (not a terminal) gets
    nothing, or with ``force`` one plain line per redraw; ``enabled=False`` wins."""
    from tqdm import tqdm

    from slipcas.progress import Progress

    assert isinstance(Progress(1, stream=io.StringIO())._bar, tqdm)
    tty = _draw(_Tty())
    assert "\r" in tty and "study slip: 100%" in tty and "5/5" in tty and tty.endswith("\n")
    assert _draw(io.StringIO()) == ""
    assert _draw(io.StringIO(), force=True, enabled=False) == ""
    log = _draw(io.StringIO(), force=True)
    lines = log.splitlines()
    assert "\r" not in log and len(lines) >= 2
    assert all(line.startswith("study slip:") for line in lines) and "5/5" in lines[-1]

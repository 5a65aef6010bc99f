"""How the suite runs itself: its processes keep bytecode (the conftest lets Python write
``__pycache__`` even where ``PYTHONDONTWRITEBYTECODE`` is set, so the xdist workers, Dask
processes and ``python -m slipcas`` runs load the package compiled once), and the cases it
leaves to the slow set name real tests."""
from __future__ import annotations

import os
import subprocess
import sys


def test_processes_the_suite_starts_may_write_bytecode():
    assert "PYTHONDONTWRITEBYTECODE" not in os.environ
    assert sys.dont_write_bytecode is False
    out = subprocess.run([sys.executable, "-c", "import sys; print(sys.dont_write_bytecode)"],
                         capture_output=True, text=True, timeout=60, check=True).stdout
    assert out.strip() == "False"


def test_every_slow_case_names_a_test_of_the_suite():
    """The cases ``conftest.SLOW_CASES`` sends to the slow set name existing test functions
    (a renamed test would otherwise come back into, or silently stay out of, the default set)."""
    import ast
    import fnmatch
    from pathlib import Path

    import conftest

    tests = Path(__file__).resolve().parent
    for case, covered_by in conftest.SLOW_CASES.items():
        path, name = case.split("::")
        assert path.startswith("tests/") and covered_by, case
        defined = {n.name for n in ast.walk(ast.parse((tests / path[len("tests/"):]).read_text()))
                   if isinstance(n, ast.FunctionDef)}
        assert any(fnmatch.fnmatchcase(d, name.split("[")[0]) for d in defined), case

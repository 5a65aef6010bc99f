"""The suite's own processes keep bytecode: the conftest lets Python write ``__pycache__``
even where ``PYTHONDONTWRITEBYTECODE`` is set, so the processes the suite starts (xdist
workers, Dask processes, ``python -m slipcas`` runs) load the package compiled once."""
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

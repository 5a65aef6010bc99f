"""Run an example script of examples/ in the test process (its ``main``), so that it shares
the session's imports and built CasADi Functions instead of paying a fresh interpreter."""
from __future__ import annotations

import runpy
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def run_example(name: str, *args: str, capsys) -> tuple[int, str]:
    """``examples/NAME.py``'s ``main(*args)``: (return code, printed stdout)."""
    import matplotlib.pyplot as plt

    main = runpy.run_path(str(EXAMPLES / f"{name}.py"), run_name=f"example_{name}")["main"]
    try:
        code = main(*args)
    finally:
        plt.close("all")
    return code, capsys.readouterr().out

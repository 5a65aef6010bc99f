"""The source stays lint-clean: no unused or undefined names, sorted imports, and no function
over the complexity limit (``[tool.ruff.lint]`` in pyproject.toml: McCabe 12), nor a function
body over 80 lines (docstring not counted)."""
from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ("slipcas", "control", "identification")


def test_ruff_is_clean():
    pytest.importorskip("ruff")
    r = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", *SOURCE, "tests", "benchmarks",
                        "examples", "docs"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_no_function_body_over_80_lines():
    long = []
    for folder in SOURCE:
        for path in sorted((ROOT / folder).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    body = node.body
                    if body and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None),
                                                                             ast.Constant):
                        body = body[1:]
                    if body and node.end_lineno - body[0].lineno + 1 > 80:
                        long.append(f"{path.relative_to(ROOT)}:{node.name}")
    assert long == []

"""Plain-C export of the controller, the maps and the hop model (the top layer of the core
folder: the only part of ``slipcas/`` that imports :mod:`slipcas.control` and
:mod:`slipcas.identification`).

* :mod:`~slipcas.codegen.spec` -- what an export is (ports, manifest);
* :mod:`~slipcas.codegen.status` -- the status tables of the C, read from the status enums;
* :mod:`~slipcas.codegen.defaults` -- the model's fallback control and example inputs;
* :mod:`~slipcas.codegen.exports` -- the Functions built from models and controllers, and
  :func:`generate`, which writes the C files;
* :mod:`~slipcas.codegen.templates` -- the C text (wrapper, examples, Makefile, README);
* :mod:`~slipcas.codegen.native` -- compiling and calling an export from Python (tests,
  benchmarks).
"""
from __future__ import annotations

from slipcas.codegen.defaults import check_fallback_control, default_fallback_control, example_defaults
from slipcas.codegen.exports import build_exports, example_inputs, generate
from slipcas.codegen.spec import (
    AAS_FUNCTIONS,
    DEFAULT_FUNCTIONS,
    EVAL_FAILED,
    FUNCTIONS,
    MANIFEST,
    Export,
    GeneratedCode,
    Port,
    read_manifest,
)
from slipcas.codegen.status import STATUS_TABLES, status_meaning, status_tables

__all__ = ["generate", "build_exports", "example_defaults", "example_inputs", "check_fallback_control",
           "default_fallback_control", "FUNCTIONS", "DEFAULT_FUNCTIONS", "AAS_FUNCTIONS", "MANIFEST",
           "STATUS_TABLES", "status_tables", "status_meaning", "EVAL_FAILED", "Export", "GeneratedCode", "Port", "read_manifest"]

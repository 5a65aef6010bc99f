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

from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

#: public name -> the module that defines it (imported on first use)
_EXPORTS = {
    "check_fallback_control": "slipcas.codegen.defaults",
    "default_fallback_control": "slipcas.codegen.defaults",
    "example_defaults": "slipcas.codegen.defaults",
    "build_exports": "slipcas.codegen.exports",
    "example_inputs": "slipcas.codegen.exports",
    "generate": "slipcas.codegen.exports",
    "AAS_FUNCTIONS": "slipcas.codegen.spec",
    "DEFAULT_FUNCTIONS": "slipcas.codegen.spec",
    "EVAL_FAILED": "slipcas.codegen.spec",
    "FUNCTIONS": "slipcas.codegen.spec",
    "MANIFEST": "slipcas.codegen.spec",
    "Export": "slipcas.codegen.spec",
    "GeneratedCode": "slipcas.codegen.spec",
    "Port": "slipcas.codegen.spec",
    "read_manifest": "slipcas.codegen.spec",
    "STATUS_TABLES": "slipcas.codegen.status",
    "status_meaning": "slipcas.codegen.status",
    "status_tables": "slipcas.codegen.status",
}
__getattr__, __dir__, _ALL = lazy_exports(__name__, _EXPORTS)

if TYPE_CHECKING:  # the same names, for type checkers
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

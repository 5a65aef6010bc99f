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

__getattr__, __dir__, _ALL = lazy_exports(__name__)

if TYPE_CHECKING:  # the public names (``X as X``: re-exported), read by lazy_exports and type checkers
    from slipcas.codegen.defaults import check_fallback_control as check_fallback_control
    from slipcas.codegen.defaults import default_fallback_control as default_fallback_control
    from slipcas.codegen.defaults import example_defaults as example_defaults
    from slipcas.codegen.exports import build_exports as build_exports
    from slipcas.codegen.exports import example_inputs as example_inputs
    from slipcas.codegen.exports import generate as generate
    from slipcas.codegen.spec import AAS_FUNCTIONS as AAS_FUNCTIONS
    from slipcas.codegen.spec import DEFAULT_FUNCTIONS as DEFAULT_FUNCTIONS
    from slipcas.codegen.spec import EVAL_FAILED as EVAL_FAILED
    from slipcas.codegen.spec import FUNCTIONS as FUNCTIONS
    from slipcas.codegen.spec import MANIFEST as MANIFEST
    from slipcas.codegen.spec import Export as Export
    from slipcas.codegen.spec import GeneratedCode as GeneratedCode
    from slipcas.codegen.spec import Port as Port
    from slipcas.codegen.spec import read_manifest as read_manifest
    from slipcas.codegen.status import STATUS_TABLES as STATUS_TABLES
    from slipcas.codegen.status import status_meaning as status_meaning
    from slipcas.codegen.status import status_tables as status_tables

__all__ = ["generate", "build_exports", "example_defaults", "example_inputs", "check_fallback_control",
           "default_fallback_control", "FUNCTIONS", "DEFAULT_FUNCTIONS", "AAS_FUNCTIONS", "MANIFEST",
           "STATUS_TABLES", "status_tables", "status_meaning", "EVAL_FAILED", "Export", "GeneratedCode", "Port", "read_manifest"]

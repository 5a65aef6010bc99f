"""What an export is, independent of what it exports: the function list, :class:`Port`,
:class:`Export`, :class:`GeneratedCode`, the manifest and C formatting. It imports no other
module of :mod:`slipcas.codegen` (they all import it); the status tables of the generated C
are :mod:`slipcas.codegen.status`'s, the Functions are built by
:mod:`slipcas.codegen.exports`.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import casadi as ca

__all__ = ["FUNCTIONS", "DEFAULT_FUNCTIONS", "AAS_FUNCTIONS", "EXACT_FUNCTIONS", "MANIFEST", "CODEGEN_OPTIONS", "Port",
           "Export", "GeneratedCode", "EVAL_FAILED", "read_manifest", "fmt_c"]

#: every exportable function, in the order they appear in the files
FUNCTIONS = ("approx_map", "approx_jac_p", "deadbeat", "deadbeat_warm", "adaptive_update", "exact_map",
             "exact_jac_p", "hop_stride", "hop_jac_theta",
             # the robot loop (slipcas.codegen.robot_exports): measured apex, exact controller, estimators
             "apex_estimate", "exact_deadbeat", "exact_update", "exact_step", "rls_update", "ekf_update")
#: the robot loop's functions (their exact-map solves take minutes to compile: asked for by name)
ROBOT_FUNCTIONS = FUNCTIONS[FUNCTIONS.index("apex_estimate"):]
#: exported by default: all but ``deadbeat_warm`` and the robot loop's, which are asked for by name
DEFAULT_FUNCTIONS = tuple(f for f in FUNCTIONS if f != "deadbeat_warm" and f not in ROBOT_FUNCTIONS)
#: the 'exact' controller on board: exact deadbeat, exact-map update, the whole step, the apex estimate
EXACT_FUNCTIONS = ("exact_map", "apex_estimate", "exact_deadbeat", "exact_update", "exact_step")
#: the apex-time controller pieces (closed-form AAS, small and fast to compile)
AAS_FUNCTIONS = ("approx_map", "approx_jac_p", "deadbeat", "adaptive_update")
#: the list of files an export wrote, in its folder
MANIFEST = "slipcas_manifest.txt"
#: options of CasADi's code generator used for every file
CODEGEN_OPTIONS: dict[str, Any] = {"with_header": True, "casadi_int": "int", "with_mem": False}


@dataclass
class Port:
    """One input or output of an exported function.

    Attributes
    ----------
    name : str
        C argument name.
    shape : (int, int)
        Rows, columns (dense, column-major in C).
    doc : str
        Meaning and units.
    """

    name: str
    shape: tuple[int, int]
    doc: str

    @property
    def size(self) -> int:
        return self.shape[0] * self.shape[1]


@dataclass
class Export:
    """A function to export and its documentation.

    Attributes
    ----------
    key : str
        Short name (a key of :data:`FUNCTIONS`).
    function : casadi.Function
        Named ``slipcas_<model>_<key>``; dense outputs, the last one ``status``.
    summary : str
        One paragraph for the header comment.
    inputs, outputs : list of Port
        Documentation of each port (``outputs`` excludes ``status``).
    status_table : str
        Key of :func:`slipcas.codegen.status.status_tables` that the ``status`` output uses.
    """

    key: str
    function: ca.Function
    summary: str
    inputs: list[Port]
    outputs: list[Port]
    status_table: str
    notes: list[str] = field(default_factory=list)


#: value of ``eval`` functions when the CasADi call itself reports an error
EVAL_FAILED = -1


@dataclass
class GeneratedCode:
    """What :func:`generate` wrote.

    Attributes
    ----------
    out_dir : pathlib.Path
        The folder.
    files : list of pathlib.Path
        Every file written.
    exports : list of Export
        The functions, in file order.
    work : dict
        ``key -> (sz_arg, sz_res, sz_iw, sz_w)`` of each function (CasADi's work sizes).
    model_name : str
    example : dict or None
        The inputs compiled into ``example_main.c`` / ``bench_main.c``
        (:func:`example_inputs`).
    precision : str
        ``"double"`` or ``"single"`` (``casadi_real`` is ``double`` or ``float``).
    """

    out_dir: Path
    files: list[Path]
    exports: list[Export]
    work: dict[str, tuple[int, int, int, int]]
    model_name: str
    example: dict | None = None
    #: ``"double"`` or ``"single"`` (the C type of ``casadi_real``: double or float)
    precision: str = "double"

    @property
    def prefix(self) -> str:
        """C prefix of the model's symbols, ``slipcas_<model>``."""
        return f"slipcas_{self.model_name}"

    def sources(self) -> list[Path]:
        """The two C sources of the model (wrapper, CasADi part)."""
        return [self.out_dir / f"{self.prefix}.c", self.out_dir / f"{self.prefix}_casadi.c"]


def read_manifest(out_dir: str | os.PathLike) -> set[str]:
    """File names listed in ``out_dir``'s :data:`MANIFEST` (empty if none). Names with a
    path separator or starting with a dot are ignored: an export writes plain names only."""
    path = Path(out_dir) / MANIFEST
    if not path.is_file():
        return set()
    names = set()
    for line in path.read_text(errors="replace").splitlines():
        name = line.strip()
        if name and not name.startswith(("#", ".")) and "/" not in name and "\\" not in name:
            names.add(name)
    return names


def fmt_c(values: Sequence[float]) -> str:
    """C initializer text of doubles (round-trip precision)."""
    return ", ".join(repr(float(v)) if math.isfinite(v) else "NAN" for v in values)

"""What an export is, independent of what it exports: the function list, :class:`Port`,
:class:`Export`, :class:`GeneratedCode`, the status tables of the generated C, the manifest
and C formatting. :mod:`slipcas.codegen.templates` and :mod:`slipcas.codegen.native` need
only this module; :mod:`slipcas.codegen.exports` builds the Functions from the models and
controllers (the only place of the core folder that imports the upper layers).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import casadi as ca

__all__ = ["FUNCTIONS", "DEFAULT_FUNCTIONS", "AAS_FUNCTIONS", "EXACT_FUNCTIONS", "MANIFEST", "CODEGEN_OPTIONS", "Port",
           "Export", "GeneratedCode", "STATUS_TABLES", "EVAL_FAILED", "read_manifest", "fmt_c"]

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
        Key of :data:`STATUS_TABLES` that the ``status`` output uses.
    """

    key: str
    function: ca.Function
    summary: str
    inputs: list[Port]
    outputs: list[Port]
    status_table: str
    notes: list[str] = field(default_factory=list)


def _status_tables() -> dict[str, list[tuple[str, int, str]]]:
    from slipcas.codegen.robot_exports import APEX_STATUS_DOC, ApexStatus
    from slipcas.control.adaptive.estimators import EstimatorStatus
    from slipcas.control.adaptive.update_law import UpdateStatus
    from slipcas.control.deadbeat.solver import DeadbeatStatus
    from slipcas.errors import ERROR_BY_STATUS, Status

    est_doc = {"UPDATED": "Kalman / RLS update applied",
               "INVALID_COVARIANCE": "P (or Q, or the forgetting factor) not finite / not symmetric positive "
                                     "definite: estimate and covariance unchanged",
               "SKIP_INNOVATION": "innovation covariance S not positive definite: estimate unchanged, P "
                                  "grows by the time update"}
    maps = [("OK", 0, "stride completed")] + [
        (s.name, int(s), ERROR_BY_STATUS[int(s)].reason) for s in Status if s != Status.OK
    ]
    db_doc = {
        "OK": "goal reached to tolerance within the limits",
        "INVALID_INPUT": "non-finite input, k <= 0, d < 0, z <= 0 or z_goal <= 0",
        "NOT_FINITE": "the Newton solve produced NaN/Inf",
        "MAP_FAILED": "the AAS map's own status is non-zero at the solution",
        "RESIDUAL": "Newton diverged or stopped above tolerance",
        "LIMITS": "the solution violates the deadbeat limits",
    }
    upd_doc = {
        "UPDATED": "plain update (3.8) applied",
        "DAMPED": "ill-conditioned Jacobian: damped least-squares step applied",
        "DISABLED": "prediction only, estimate unchanged",
        "SKIP_MEASUREMENT": "X_next not finite: estimate unchanged",
        "SKIP_PREDICTION": "X or u not finite, or the prediction failed: estimate unchanged",
        "SKIP_JACOBIAN": "Jacobian not finite or zero: estimate unchanged",
        "INVALID_BOUNDS": "bounds not finite or not 0 < k_min < k_max, 0 <= d_min < d_max: estimate "
                          "unchanged",
        "INVALID_ESTIMATE": "p_hat not finite or outside the bounds: estimate unchanged",
    }
    return {
        "MAP": maps,
        "DEADBEAT": [(s.name, int(s), db_doc.get(s.name, "")) for s in DeadbeatStatus],
        "UPDATE": [(s.name, int(s), upd_doc.get(s.name, "")) for s in UpdateStatus],
        "HOP": [("OK", 0, "stride completes"),
                ("INVALID", 1, "h <= rho0, overdamped stance, no rebound to liftoff, or bad argument")],
        "APEX": [(a.name, int(a), APEX_STATUS_DOC[a.name]) for a in ApexStatus],
        "ESTIMATOR": [(e.name, int(e), est_doc.get(e.name, upd_doc.get(e.name, ""))) for e in EstimatorStatus],
    }


class _LazyTables(dict):
    def __missing__(self, key):
        self.update(_status_tables())
        return dict.__getitem__(self, key)


#: status code tables: name -> [(code name, value, meaning)]
STATUS_TABLES: dict[str, list[tuple[str, int, str]]] = _LazyTables()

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

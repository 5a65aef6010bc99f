"""The status tables of the generated C: for each ``status`` output, its codes and what
each means, read from the enum that defines the codes.

Each status enum says what its members mean beside their definition, as a ``meaning``
property of the member (``DeadbeatStatus.LIMITS.meaning``); :func:`status_meaning` reads
it. :func:`status_tables` assembles every table once (cached);
:func:`not_finite_status` is the code each table uses when a status 0 comes with a
non-finite output (:mod:`slipcas.codegen.finite_guard`).
"""
from __future__ import annotations

import enum
import functools

from slipcas.codegen.robot_exports import ApexStatus
from slipcas.control.adaptive.estimators import EstimatorStatus
from slipcas.control.adaptive.update_law import UpdateStatus
from slipcas.control.deadbeat.solver import DeadbeatStatus
from slipcas.errors import Status

__all__ = ["status_meaning", "status_tables", "not_finite_status", "STATUS_TABLES"]

#: one row of a status table: (code name, value, meaning)
StatusRow = tuple[str, int, str]

def status_meaning(status: enum.IntEnum) -> str:
    """What ``status`` means: the ``meaning`` its enum defines beside its members."""
    return status.meaning


def _rows(codes: type[enum.IntEnum]) -> list[StatusRow]:
    return [(s.name, int(s), status_meaning(s)) for s in codes]


@functools.cache
def status_tables() -> dict[str, list[StatusRow]]:
    """Every status table of the generated C: table key (:attr:`Export.status_table
    <slipcas.codegen.spec.Export>`) -> ``[(code name, value, meaning), ...]``."""
    return {
        "MAP": _rows(Status),
        "DEADBEAT": _rows(DeadbeatStatus),
        "UPDATE": _rows(UpdateStatus),
        "HOP": [("OK", 0, "stride completes"),
                ("INVALID", 1, "h <= rho0, overdamped stance, no rebound to liftoff, or bad argument")],
        "APEX": _rows(ApexStatus),
        "ESTIMATOR": _rows(EstimatorStatus),
    }


#: the tables of :func:`status_tables` as a module constant
STATUS_TABLES: dict[str, list[StatusRow]] = status_tables()


@functools.cache
def not_finite_status() -> dict[str, int]:
    """The status that replaces 0 when an output is not finite, per status table."""
    return {"MAP": int(Status.SOLVER_FAILED), "DEADBEAT": int(DeadbeatStatus.NOT_FINITE),
            "UPDATE": int(UpdateStatus.SKIP_PREDICTION), "ESTIMATOR": int(EstimatorStatus.SKIP_PREDICTION),
            "HOP": 1, "APEX": int(ApexStatus.NOT_FINITE)}

"""The status tables of the generated C: for each ``status`` output, its codes and what
each means, read from the enum that defines the codes.

Each status enum says what its members mean beside their definition, as a ``meaning``
property of the member (``DeadbeatStatus.LIMITS.meaning``); :func:`status_meaning` reads
it. For an enum that does not define ``meaning`` the text comes from the fallback given
with it here. :func:`status_tables` assembles every table once (cached);
:func:`not_finite_status` is the code each table uses when a status 0 comes with a
non-finite output (:mod:`slipcas.codegen.finite_guard`).
"""
from __future__ import annotations

import enum
import functools
from typing import Mapping

from slipcas.codegen.robot_exports import APEX_STATUS_DOC, ApexStatus
from slipcas.control.adaptive.estimators import EstimatorStatus
from slipcas.control.adaptive.update_law import UpdateStatus
from slipcas.control.deadbeat.solver import DeadbeatStatus
from slipcas.errors import ERROR_BY_STATUS, Status

__all__ = ["status_meaning", "status_tables", "not_finite_status", "StatusRow", "STATUS_TABLES"]

#: one row of a status table: (code name, value, meaning)
StatusRow = tuple[str, int, str]

#: meanings of the enums that do not define ``meaning`` beside their members
_DEADBEAT_FALLBACK = {
    "OK": "goal reached to tolerance within the limits",
    "INVALID_INPUT": "non-finite input, k <= 0, d < 0, z <= 0 or z_goal <= 0",
    "NOT_FINITE": "the Newton solve produced NaN/Inf",
    "MAP_FAILED": "the AAS map's own status is non-zero at the solution",
    "RESIDUAL": "Newton diverged or stopped above tolerance",
    "LIMITS": "the solution violates the deadbeat limits",
}
_UPDATE_FALLBACK = {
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
_ESTIMATOR_FALLBACK = {
    **_UPDATE_FALLBACK,
    "UPDATED": "Kalman / RLS update applied",
    "INVALID_COVARIANCE": "P (or Q, or the forgetting factor) not finite / not symmetric positive "
                          "definite: estimate and covariance unchanged",
    "SKIP_INNOVATION": "innovation covariance S not positive definite: estimate unchanged, P "
                       "grows by the time update",
}
_MAP_FALLBACK = {"OK": "stride completed",
                 **{s.name: ERROR_BY_STATUS[int(s)].reason for s in Status if s != Status.OK}}


def status_meaning(status: enum.IntEnum, fallback: Mapping[str, str] | None = None) -> str:
    """What ``status`` means: its ``meaning`` property when its enum defines one, else
    ``fallback[status.name]`` (empty when neither has it)."""
    meaning = getattr(status, "meaning", None)
    if isinstance(meaning, str):
        return meaning
    return (fallback or {}).get(status.name, "")


def _rows(codes: type[enum.IntEnum], fallback: Mapping[str, str] | None = None) -> list[StatusRow]:
    return [(s.name, int(s), status_meaning(s, fallback)) for s in codes]


@functools.cache
def status_tables() -> dict[str, list[StatusRow]]:
    """Every status table of the generated C: table key (:attr:`Export.status_table
    <slipcas.codegen.spec.Export>`) -> ``[(code name, value, meaning), ...]``."""
    return {
        "MAP": _rows(Status, _MAP_FALLBACK),
        "DEADBEAT": _rows(DeadbeatStatus, _DEADBEAT_FALLBACK),
        "UPDATE": _rows(UpdateStatus, _UPDATE_FALLBACK),
        "HOP": [("OK", 0, "stride completes"),
                ("INVALID", 1, "h <= rho0, overdamped stance, no rebound to liftoff, or bad argument")],
        "APEX": _rows(ApexStatus, APEX_STATUS_DOC),
        "ESTIMATOR": _rows(EstimatorStatus, _ESTIMATOR_FALLBACK),
    }


#: the tables of :func:`status_tables` as a module constant
STATUS_TABLES: dict[str, list[StatusRow]] = status_tables()


@functools.cache
def not_finite_status() -> dict[str, int]:
    """The status that replaces 0 when an output is not finite, per status table."""
    return {"MAP": int(Status.SOLVER_FAILED), "DEADBEAT": int(DeadbeatStatus.NOT_FINITE),
            "UPDATE": int(UpdateStatus.SKIP_PREDICTION), "ESTIMATOR": int(EstimatorStatus.SKIP_PREDICTION),
            "HOP": 1, "APEX": int(ApexStatus.NOT_FINITE)}

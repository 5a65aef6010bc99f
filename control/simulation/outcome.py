"""What one stride of a closed loop ends in: the one vocabulary of :func:`simulate` and the
study engine (:mod:`slipcas.control.studies.engine`), so that both say the same words for
the same event.

One stride is

1. ``u = control(X, X*)`` -- :func:`deadbeat_control`: the deadbeat's control, or the
   control of the closest reachable apex when the goal is not reachable
   (:data:`INFEASIBLE`); a controller that raises or returns a non-finite control ends
   the run (:func:`controller_failure`, :data:`NON_FINITE_CONTROL`);
2. ``X_next = plant(X, u)`` -- a plant that raises :class:`~slipcas.StepError`, rejects
   the control or returns an apex that is not finite or not above ground ends the run
   (:func:`fall_from_error`, :func:`fall_from_status`, :func:`check_apex`);
3. the estimate's update; and the run ends :data:`CONVERGED` at steady state
   (:func:`slipcas.control.studies.engine.is_steady`) or at the :data:`STRIDE_CAP`.
"""
from __future__ import annotations

import math

import numpy as np

from slipcas.arguments import ArrayLike
from slipcas.control.deadbeat.solver import InfeasibleGoal
from slipcas.errors import ERROR_BY_STATUS, SensorError, Status, StepError

__all__ = ["OK", "INFEASIBLE", "FAILED", "CONVERGED", "STRIDE_CAP", "NON_FINITE_CONTROL", "PLANT_REJECTED",
           "NOT_FINITE", "NOT_ABOVE_GROUND", "SENSOR_FAILED", "UNKNOWN_STRIDE_TIME", "controller_failure",
           "fall_from_error", "fall_from_status", "check_apex", "check_control", "check_plant", "tracking_error",
           "estimate_error", "deadbeat_control", "deadbeat_step"]

#: a run (or a stride's control) that went as planned
OK = "ok"
#: the goal was out of reach: the control of the closest reachable apex was used
INFEASIBLE = "infeasible"
#: the controller found no control at all
FAILED = "failed"
#: the run reached steady state
CONVERGED = "converged"
#: the run reached the stride cap before steady state
STRIDE_CAP = "stride cap"
#: the controller returned NaN/inf or a control of the wrong size
NON_FINITE_CONTROL = "controller failed: non-finite control"
#: the plant refused the control (a ``ValueError``, or the map's INVALID_ARGUMENT status)
PLANT_REJECTED = "fall: plant rejected the control"
#: the plant's sensor could not measure the apex (:class:`~slipcas.errors.SensorError`)
SENSOR_FAILED = "sensor failed: apex not measured"
#: the plant returned an apex that is not finite
NOT_FINITE = "plant output not finite"
#: the plant returned an apex at or below the ground
NOT_ABOVE_GROUND = "fall: apex height not positive"
#: the time counted for a stride whose duration the plant does not report (s): the record's
#: time axis then counts strides
UNKNOWN_STRIDE_TIME = 1.0


def controller_failure(exc: BaseException) -> str:
    """The status of a run whose controller raised ``exc``."""
    return f"controller failed: {type(exc).__name__}"


def fall_from_error(exc: Exception) -> str:
    """The status of a run whose plant raised ``exc`` (a StepError, a SensorError or a
    ValueError)."""
    if isinstance(exc, SensorError):
        return SENSOR_FAILED
    if isinstance(exc, StepError):
        return f"fall: {exc.reason}"
    return PLANT_REJECTED


def fall_from_status(status: int) -> str:
    """The status of a run whose plant map returned the non-zero :class:`~slipcas.Status`
    ``status`` (the study engine's compiled plant)."""
    if status == Status.INVALID_ARGUMENT:
        return PLANT_REJECTED
    cls = ERROR_BY_STATUS.get(int(status))
    return f"fall: {cls.reason}" if cls is not None else "fall: stride failed"


def apex_usable(X_next: np.ndarray) -> np.ndarray:
    """Per column of a (2, n) ``X_next``: whether the apex can start another stride (finite,
    height above 0); :func:`check_apex` says why not."""
    return np.all(np.isfinite(X_next), axis=0) & (X_next[0] > 0)


def check_apex(X_next: np.ndarray) -> np.ndarray:
    """Per column of ``X_next`` (2,) or (2, n): ``""`` when the apex can start another
    stride (:func:`apex_usable`), else :data:`NOT_FINITE` or :data:`NOT_ABOVE_GROUND`."""
    X = np.asarray(X_next, dtype=float)
    cols = X.reshape(2, -1) if X.size % 2 == 0 and X.size else np.full((2, 1), np.nan)
    finite = np.all(np.isfinite(cols), axis=0)
    out = np.where(apex_usable(cols), "", np.where(~finite, NOT_FINITE, NOT_ABOVE_GROUND))
    return out if X.ndim == 2 else out.reshape(-1)[:1]


def check_control(u: np.ndarray) -> np.ndarray:
    """Per column of a control ``u`` (3,) or (3, n): ``""`` when it can be applied (three
    finite numbers), else :data:`NON_FINITE_CONTROL`."""
    U = np.asarray(u, dtype=float)
    if U.ndim == 2:
        return np.where(np.all(np.isfinite(U), axis=0), "", NON_FINITE_CONTROL)
    return np.array(["" if U.size == 3 and np.all(np.isfinite(U)) else NON_FINITE_CONTROL])


def check_plant(X_next: np.ndarray, status=None) -> np.ndarray:
    """Per column of a plant's ``X_next`` (2,) or (2, n) and its map ``status`` (None: a plant
    that raises instead): ``""`` when the run goes on, else why it ends
    (:func:`fall_from_status` for a non-zero status, then :func:`check_apex`)."""
    X = np.asarray(X_next, dtype=float)
    if X.ndim == 2:  # the columns' apex check only where an apex is not usable (rare)
        out = np.full(X.shape[1], "", dtype=object)
        bad = ~apex_usable(X)
        if bad.any():
            out[bad] = check_apex(X[:, bad])
    else:
        out = check_apex(X).astype(object)
    if status is not None:
        st = np.asarray(status).reshape(-1)
        for i in np.nonzero(st != 0)[0]:
            out[i] = fall_from_status(int(st[i]))
    return out


def tracking_error(X: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """``100 |X - goal| / |goal|`` (%) per row of (..., 2) apexes: the argument of (3.15)."""
    return 100 * np.linalg.norm(X - goal, axis=-1) / np.linalg.norm(goal, axis=-1)


def estimate_error(p_hat: np.ndarray, p_true: np.ndarray) -> np.ndarray:
    """``100 |p_hat - p_true| / p_true`` (%) per entry of (..., 2) estimates ``[k, d]``: the
    arguments of (3.13), (3.14)."""
    return 100 * np.abs(p_hat - p_true) / np.abs(p_true)


def deadbeat_control(deadbeat, X: ArrayLike, X_goal: ArrayLike, p: ArrayLike):
    """The controller's control for one stride: ``deadbeat(X, X_goal, p)``, or the control
    of the closest reachable apex when the goal is infeasible.

    Returns
    -------
    u : numpy.ndarray (3,)
    status : str
        :data:`OK` or :data:`INFEASIBLE`.
    message : str

    Raises
    ------
    slipcas.control.InfeasibleGoal
        When there is no reachable apex to fall back on.
    """
    return deadbeat_step(deadbeat, X, X_goal, p)[:3]


def deadbeat_step(deadbeat, X: ArrayLike, X_goal: ArrayLike, p: ArrayLike, previous=None,
                  jacobian=None):
    """:func:`deadbeat_control` warm-started from ``previous`` (the unknowns of the previous
    stride) and ``jacobian`` (its Broyden matrix, see :meth:`slipcas.control.Deadbeat.solve`),
    also returning this stride's solve: the next stride's ``previous`` and ``jacobian``.

    Returns
    -------
    u, status, message
        As :func:`deadbeat_control`.
    result : DeadbeatResult or None
        The solve (``result.command``: the unknowns, the next stride's ``previous``); None
        when the closest reachable apex was used (the next stride then starts from the
        energy seed).
    """
    try:
        res = deadbeat.solve(X, X_goal, p, previous, jacobian)
    except InfeasibleGoal as exc:
        if exc.closest_u is None:
            raise
        return np.array(exc.closest_u, dtype=float), INFEASIBLE, str(exc), None
    return np.asarray(res.u, dtype=float).copy(), OK, "", res


def stride_time(dt: float) -> float:
    """``dt`` if the plant reported it, else :data:`UNKNOWN_STRIDE_TIME`."""
    return dt if math.isfinite(dt) else UNKNOWN_STRIDE_TIME

"""What a deadbeat solve reports when it fails: the :class:`DeadbeatStatus` codes of the
code-generatable graph (:mod:`~slipcas.control.deadbeat.graph`) and the
:class:`InfeasibleGoal` error of the numeric front end (:class:`~slipcas.control.Deadbeat`)."""
from __future__ import annotations

import math

import numpy as np

from slipcas.errors import SlipcasError, StatusCode, describe

__all__ = ["DeadbeatStatus", "InfeasibleGoal"]


class DeadbeatStatus(StatusCode):
    """``status`` output of :meth:`Deadbeat.function` (first failing check wins)."""

    OK = 0
    INVALID_INPUT = 1  # non-finite input, k <= 0, d < 0, z <= 0 or z_goal <= 0
    NOT_FINITE = 2  # the solve produced NaN/Inf
    MAP_FAILED = 3  # the map's own status is non-zero at the solution
    RESIDUAL = 4  # Newton diverged or stopped above tolerance
    LIMITS = 5  # the solution violates the DeadbeatLimits


#: what each :class:`DeadbeatStatus` means
DEADBEAT_STATUS_MEANING = {
    "OK": "goal reached to tolerance within the limits",
    "INVALID_INPUT": "non-finite input, k <= 0, d < 0, z <= 0 or z_goal <= 0",
    "NOT_FINITE": "the Newton solve produced NaN/Inf",
    "MAP_FAILED": "the AAS map's own status is non-zero at the solution",
    "RESIDUAL": "Newton diverged or stopped above tolerance",
    "LIMITS": "the solution violates the deadbeat limits",
}
describe(DeadbeatStatus, DEADBEAT_STATUS_MEANING)


class InfeasibleGoal(SlipcasError, ValueError):
    """The goal apex is not reachable in one stride within the limits.

    A ``ValueError`` because the ``X_goal`` argument is outside the reachable set
    (callers that handle bad arguments handle this too; catch ``InfeasibleGoal`` to
    handle only this case).

    Attributes
    ----------
    X_goal : numpy.ndarray
        The requested apex ``[z, ydot]`` (m, m/s).
    closest_X : numpy.ndarray or None
        The closest apex the limits allow (the NLP's optimum), or None if no stride
        could be completed at all.
    closest_u : numpy.ndarray or None
        Its control.
    error : float
        Relative apex error ``|closest_X - X_goal| / |X_goal|`` (inf without a stride).
    reason : str
        Why (the Newton status and the NLP outcome).
    """

    def __init__(self, reason: str, X_goal, closest_X=None, closest_u=None, error: float = math.inf):
        self.reason = reason
        self.X_goal = np.asarray(X_goal, dtype=float)
        cx = None if closest_X is None else np.asarray(closest_X, dtype=float)
        self.closest_X = cx
        self.closest_u = None if closest_u is None else np.asarray(closest_u, dtype=float)
        self.error = float(error)
        where = "" if cx is None else (
            f"; closest reachable apex z={cx[0]:.6g} m, ydot={cx[1]:.6g} m/s "
            f"(relative error {self.error:.3g})"
        )
        super().__init__(
            f"goal z={self.X_goal[0]:.6g} m, ydot={self.X_goal[1]:.6g} m/s is not reachable: {reason}{where}"
        )

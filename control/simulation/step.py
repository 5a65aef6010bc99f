"""One stride of the closed loop, controller -> plant -> estimator, and how it ends: the
one copy used by :func:`~slipcas.control.simulation.loop.simulate` and
:func:`slipcas.analysis.basin.basin` (the study engine, :mod:`slipcas.control.studies.engine`,
runs the same stride on columns and classifies it with the same
:func:`~slipcas.control.simulation.outcome.check_control` and
:func:`~slipcas.control.simulation.outcome.check_plant`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from slipcas.control.simulation import outcome
from slipcas.control.simulation.protocols import LoopController, LoopPlant, report_fields
from slipcas.errors import SensorError, StepError

__all__ = ["Stride", "closed_loop_step", "CONTROLLER_ERRORS", "PLANT_ERRORS"]

#: what a controller may raise to end a run (:func:`~slipcas.control.simulation.outcome.controller_failure`)
CONTROLLER_ERRORS = (StepError, ValueError, RuntimeError, ArithmeticError)
#: what a plant may raise to end a run (:func:`~slipcas.control.simulation.outcome.fall_from_error`)
PLANT_ERRORS = (StepError, SensorError, ValueError)
_NAN2 = np.full(2, np.nan)


@dataclass
class Stride:
    """What one stride gave (SI units).

    Attributes
    ----------
    status : str
        ``""``: completed, the run goes on; else why the run ended (the vocabulary of
        :mod:`~slipcas.control.simulation.outcome`).
    message : str
        Details of a failure.
    p_true : numpy.ndarray (2,)
        The plant's true ``[k, d]`` of this stride (NaN if it does not say).
    u : numpy.ndarray (3,) or None
        The control (None when the controller failed).
    control_status : str
        How the control was found (``"ok"``, ``"infeasible"``).
    X_next : numpy.ndarray (2,) or None
        The apex reached (None when the plant raised).
    info : object
        ``observe``'s report (None when not called).
    events : dict
        The plant's event times of the stride (s).
    failed_u : numpy.ndarray (3,) or None
        The control of a stride the plant failed.
    """

    status: str
    message: str = ""
    p_true: np.ndarray = field(default_factory=lambda: _NAN2.copy())
    u: np.ndarray | None = None
    control_status: str = outcome.OK
    X_next: np.ndarray | None = None
    info: Any = None
    events: Mapping[str, float] | None = None
    failed_u: np.ndarray | None = None

    @property
    def completed(self) -> bool:
        return not self.status

    def apex(self) -> np.ndarray:
        """``X_next`` of a completed stride (``RuntimeError`` when the stride failed)."""
        if self.X_next is None:
            raise RuntimeError(f"the stride did not complete ({self.status})")
        return self.X_next

    def report(self) -> tuple[np.ndarray, np.ndarray, str, float]:
        """``(X_pred, error, update status, cond)`` of the estimator's report."""
        return report_fields(self.info, self.apex())


def closed_loop_step(controller: LoopController, plant: LoopPlant, X: np.ndarray, goal: np.ndarray,
                     adapting: bool) -> Stride:
    """Run one stride from the apex ``X`` (m, m/s) towards ``goal``: the control, the plant,
    then ``observe`` (learning when ``adapting``).

    Never raises for a controller or plant failure: the returned :class:`Stride` says why
    the run ends. A controller that records also sees the apex of a fall (not learning from it).
    """
    p_true = plant.true_parameters()
    try:
        u = controller.control(X, goal)
    except CONTROLLER_ERRORS as exc:
        return Stride(outcome.controller_failure(exc), str(exc), p_true)
    bad = str(outcome.check_control(u)[0])
    if bad:
        return Stride(bad, repr(u), p_true)
    ctl_status = controller.control_status()
    try:
        X_next = plant(X, u)
    except PLANT_ERRORS as exc:
        return Stride(outcome.fall_from_error(exc), str(exc), p_true, u, ctl_status, failed_u=u)
    fall = str(outcome.check_plant(X_next if X_next.size == 2 else _NAN2)[0])
    if fall:
        if controller.records:  # let the controller see (and reject) it, for the record
            controller.observe(X, u, X_next if X_next.size == 2 else _NAN2, adapting)
        return Stride(fall, f"X_next = {X_next!r}", p_true, u, ctl_status, X_next, failed_u=u)
    info = controller.observe(X, u, X_next, adapting, plant.apex_covariance())
    return Stride("", "", p_true, u, ctl_status, X_next, info, plant.events())

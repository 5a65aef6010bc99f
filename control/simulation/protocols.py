"""What the closed loop calls on a controller and on a plant, declared.

:func:`~slipcas.control.simulation.loop.simulate` (and the basin of
:mod:`slipcas.analysis.basin`) run, stride by stride (SI units: m, m/s, rad, N m, N/m, N s/m):

.. code-block:: text

    p_true = plant.p                                   # optional: the plant's true [k, d]
    u      = controller.control(X, X_goal)             # (3,)
    status = controller.last_control["status"]         # optional: "ok" | "infeasible"
    X_next = plant(X, u)                               # (2,)
    info   = controller.observe(X, u, X_next, update=adapting, X_cov=plant.last_estimate.cov)
    events = plant.last                                # optional: t_td, t_b, t_lo, t_stride (s)
    p_hat  = controller.p                              # (2,), and controller.p_cov (2, 2), optional

The required members are the protocols :class:`Controller` and :class:`Plant`; the optional
ones are the protocols :class:`RecordingController`, :class:`ReportingPlant` and
:class:`MeasuringPlant`. :func:`as_controller` and :func:`as_plant` look at an object once,
when the run starts: a missing required member is an :class:`~slipcas.ArgumentError` naming
it, before the first stride; a missing optional one gets its documented default
(:class:`LoopController`, :class:`LoopPlant`), and the loop calls only those two.
"""
from __future__ import annotations

import inspect
from typing import Any, Callable, Mapping, Protocol, runtime_checkable

import numpy as np

from slipcas.arguments import ArrayLike
from slipcas.errors import ArgumentError

__all__ = ["ControlLaw", "Controller", "RecordingController", "Plant", "ReportingPlant", "MeasuringPlant", "UpdateReport",
           "LoopController", "LoopPlant", "FixedEstimate", "as_controller", "as_plant", "DEFAULT_CONTROL_NAMES"]

#: the control names of a controller without a ``model`` (``model.control_names``)
DEFAULT_CONTROL_NAMES = ("u0", "u1", "u2")
_NAN2 = np.full(2, np.nan)


@runtime_checkable
class Plant(Protocol):
    """A plant: one stride from an apex. Any callable ``(X, u) -> X_next`` is one (a robot's
    driver, another simulator, :class:`~slipcas.control.simulation.plants.ModelPlant`).

    A fall is signalled by raising :class:`slipcas.StepError`, :class:`slipcas.SensorError`
    (the apex could not be measured) or ``ValueError`` (the control was refused), or by
    returning an apex that is not finite or not above ground.
    """

    def __call__(self, X: np.ndarray, u: np.ndarray) -> np.ndarray:
        """The next apex ``[z, ydot]`` (m, m/s) after the stride from the apex ``X`` (2,)
        with the control ``u`` (3,)."""


@runtime_checkable
class ReportingPlant(Plant, Protocol):
    """A plant that also reports its truth: recorded in the result (defaults: NaN)."""

    #: true ``[k, d]`` (N/m, N s/m) of the *next* stride, read before each call
    p: np.ndarray
    #: of the latest stride, read after each call: ``t_td`` (apex to touchdown), ``t_b``,
    #: ``t_lo`` (from touchdown), ``t_stride`` (apex to apex), all s; missing keys are NaN
    last: Mapping[str, float]


@runtime_checkable
class MeasuringPlant(Plant, Protocol):
    """A plant whose apex is measured: the measurement's covariance goes to the
    controller's ``observe(X_cov=)`` (default: none)."""

    #: the latest apex measurement (an :class:`~slipcas.estimation.ApexEstimate`: ``cov``
    #: (2, 2), m^2, m^2/s^2), or None
    last_estimate: Any


@runtime_checkable
class ControlLaw(Protocol):
    """What a run that never adapts (``adapt_from >= strides``) needs of a controller: a
    :class:`Controller` without ``observe``."""

    #: the estimate ``[k_hat, d_hat]`` (N/m, N s/m) used for the next stride
    p: np.ndarray

    def control(self, X: np.ndarray, X_goal: np.ndarray) -> np.ndarray:
        """The control ``u`` (3,) that takes the apex ``X`` to ``X_goal`` (m, m/s); raising
        (``StepError``, ``ValueError``, ``RuntimeError``, ``ArithmeticError``) ends the run."""


@runtime_checkable
class Controller(ControlLaw, Protocol):
    """A controller: a control per stride and an estimate it may learn (the
    :class:`~slipcas.control.AdaptiveController` is one).

    ``p`` and ``control`` are those of :class:`ControlLaw`. ``observe`` is called after each
    stride from ``adapt_from`` on; a controller in a run that never adapts
    (``adapt_from >= strides``) may leave it out (it is then a :class:`ControlLaw`).
    """

    def observe(self, X: np.ndarray, u: np.ndarray, X_next: np.ndarray) -> Any:
        """Learn from the completed stride ``X --u--> X_next``; returns None or an
        :class:`UpdateReport`."""


@runtime_checkable
class RecordingController(Controller, Protocol):
    """A controller that also predicts while not adapting and reports on its control.

    ``observe`` takes ``update`` (False: predict and report only; then it is called after
    every stride, and also sees the apex of a fall) and ``X_cov`` (the plant's measurement
    covariance, (2, 2), m^2, m^2/s^2, or None). ``last_control["status"]`` says how the
    latest control was found (default ``"ok"``); ``p_cov`` is the estimate's covariance
    (2, 2) (default NaN); ``model.control_names`` names the controls (default ``u0, u1, u2``).
    """

    last_control: Mapping[str, Any]
    p_cov: np.ndarray

    def observe(self, X: np.ndarray, u: np.ndarray, X_next: np.ndarray, update: bool = True,
                X_cov: np.ndarray | None = None) -> Any:
        """As :meth:`Controller.observe`; ``update=False`` reports without learning."""


@runtime_checkable
class UpdateReport(Protocol):
    """What ``observe`` may return, recorded per stride (as
    :class:`~slipcas.control.adaptive.UpdateInfo`); anything else records NaN and ``"n/a"``."""

    #: the predictor's apex (m, m/s)
    X_pred: np.ndarray
    #: measured minus predicted apex (3.4)
    error: np.ndarray
    #: the update's status text
    status: str
    #: condition number of the relative Jacobian
    cond: float


def _method(obj, name: str, what: str, signature: str, needed_by: str) -> Any:
    fn = getattr(obj, name, None)
    if not callable(fn):
        raise ArgumentError(f"{what} {obj!r} has no method {name}{signature}, which {needed_by}; see "
                            f"slipcas.control.simulation.{'Controller' if what == 'controller' else 'Plant'}")
    return fn


def _keywords(fn) -> set[str]:
    """The parameter names of ``fn`` (none when it has no signature: the minimal call only)."""
    try:
        return set(inspect.signature(fn).parameters)
    except (TypeError, ValueError):
        return set()


class LoopController:
    """A controller with every member of :class:`RecordingController`, the missing ones at
    their defaults: the only face of a controller the loop sees.

    Parameters
    ----------
    controller : Controller
        (or a :class:`ControlLaw`, without ``observe``, when not ``observes``)
    observes : bool
        Whether the run calls ``observe`` (it adapts on some stride).

    Raises
    ------
    slipcas.ArgumentError
        ``control`` or ``p`` is missing, or ``observe`` when ``observes``.
    """

    def __init__(self, controller: Controller | ControlLaw, observes: bool = True):
        #: the controller (Any: its optional members are read only where it has them)
        self.wrapped: Any = controller
        self._control = _method(controller, "control", "controller", "(X, X_goal) -> u", "every stride calls")
        if not hasattr(controller, "p"):
            raise ArgumentError(f"controller {controller!r} has no attribute p (the estimate [k_hat, d_hat], "
                                "N/m, N s/m), which the record reads; see slipcas.control.simulation.Controller")
        fn = getattr(controller, "observe", None)
        if observes or callable(fn):
            fn = _method(controller, "observe", "controller", "(X, u, X_next)",
                         "a run that adapts calls after each stride")
        self._observe: Callable[..., Any] | None = fn
        kw = _keywords(fn) if fn is not None else set()
        #: ``observe`` takes ``update=``: called after every stride (also a fall) to record predictions
        self.records = "update" in kw
        self._takes_cov = "X_cov" in kw
        self._reports_status = isinstance(getattr(controller, "last_control", None), Mapping)
        self._has_cov = hasattr(controller, "p_cov")
        model = getattr(controller, "model", None)
        self.control_names = tuple(getattr(model, "control_names", DEFAULT_CONTROL_NAMES))

    def control(self, X: np.ndarray, X_goal: np.ndarray) -> np.ndarray:
        """``controller.control(X, X_goal)`` as a flat float array."""
        return np.asarray(self._control(X, X_goal), dtype=float).reshape(-1)

    def control_status(self) -> str:
        """``controller.last_control["status"]`` (default ``"ok"``)."""
        return self.wrapped.last_control.get("status", "ok") if self._reports_status else "ok"

    def estimate(self) -> np.ndarray:
        """A copy of ``controller.p`` (2,) (N/m, N s/m)."""
        return np.asarray(self.wrapped.p, dtype=float).copy()

    def covariance(self) -> np.ndarray:
        """``controller.p_cov`` (2, 2); NaN when the controller has none or it is not (2, 2)."""
        c = self.wrapped.p_cov if self._has_cov else None
        c = np.full((2, 2), np.nan) if c is None else np.asarray(c, dtype=float)
        return c if c.shape == (2, 2) else np.full((2, 2), np.nan)

    def observe(self, X, u, X_next, adapting: bool, X_cov: np.ndarray | None = None) -> Any:
        """Call ``observe`` as the controller takes it: with ``update=adapting`` (and
        ``X_cov`` when given and taken) if it records, else only when ``adapting``; returns
        its report (None when not called)."""
        fn = self._observe
        if fn is None:  # no observe: a run that never adapts
            return None
        if self.records:
            kw = {"X_cov": X_cov} if self._takes_cov and X_cov is not None else {}
            return fn(X, u, X_next, update=adapting, **kw)
        return fn(X, u, X_next) if adapting else None


class LoopPlant:
    """A plant with every member of :class:`ReportingPlant` and :class:`MeasuringPlant`, the
    missing ones at their defaults: the only face of a plant the loop sees.

    Raises
    ------
    slipcas.ArgumentError
        The plant is not callable.
    """

    def __init__(self, plant: Plant):
        if not callable(plant):
            raise ArgumentError(f"plant {plant!r} has no method __call__(X, u) -> X_next, which every stride "
                                "calls; see slipcas.control.simulation.Plant")
        #: the plant (Any: its optional members are read only where it has them)
        self.wrapped: Any = plant
        self._reports_p = hasattr(plant, "p")
        self._reports_events = hasattr(plant, "last")
        self._measures = isinstance(plant, MeasuringPlant)

    def __call__(self, X: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``plant(X, u)`` as a flat float array."""
        return np.asarray(self.wrapped(X, u), dtype=float).reshape(-1)

    def true_parameters(self) -> np.ndarray:
        """``plant.p`` (2,) of the next stride; NaN when the plant does not report it."""
        p = np.asarray(self.wrapped.p, dtype=float).reshape(-1)[:2] if self._reports_p else _NAN2
        return p if p.size == 2 else _NAN2.copy()

    def events(self) -> Mapping[str, float]:
        """``plant.last`` of the latest stride (empty when the plant does not report it)."""
        return (self.wrapped.last or {}) if self._reports_events else {}

    def apex_covariance(self) -> np.ndarray | None:
        """The covariance of the latest measured apex (``plant.last_estimate.cov``), or None."""
        est = self.wrapped.last_estimate if self._measures else None
        return None if est is None else est.cov


class FixedEstimate:
    """A :class:`Controller` that never learns: ``deadbeat(X, X_goal, p)`` with the fixed
    estimate ``p`` (N/m, N s/m), e.g. a :class:`~slipcas.control.Deadbeat` (no ``observe``:
    for runs that do not adapt)."""

    def __init__(self, deadbeat, p: ArrayLike):
        self.deadbeat = deadbeat
        self.p = np.asarray(p, dtype=float)
        self.model = getattr(deadbeat, "model", None)

    def control(self, X: np.ndarray, X_goal: np.ndarray) -> np.ndarray:
        """``deadbeat(X, X_goal, p)``."""
        return self.deadbeat(X, X_goal, self.p)


def as_controller(controller: Controller | ControlLaw | LoopController, observes: bool = True) -> LoopController:
    """``controller`` as the loop calls it (:class:`LoopController`; itself if it is one)."""
    return controller if isinstance(controller, LoopController) else LoopController(controller, observes)


def as_plant(plant: Plant | LoopPlant) -> LoopPlant:
    """``plant`` as the loop calls it (:class:`LoopPlant`; itself if it is one)."""
    return plant if isinstance(plant, LoopPlant) else LoopPlant(plant)


def report_fields(info: Any, X_next: ArrayLike) -> tuple[np.ndarray, np.ndarray, str, float]:
    """``(X_pred, error, status, cond)`` of an ``observe`` report; without an
    :class:`UpdateReport`: NaN, NaN, ``"n/a"``, NaN."""
    if isinstance(info, UpdateReport):
        return info.X_pred, info.error, info.status, info.cond
    return _NAN2.copy(), np.asarray(X_next, dtype=float) - _NAN2, "n/a", float("nan")

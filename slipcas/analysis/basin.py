"""Basins of attraction of a controller: the initial apex states (and parameter errors)
from which the closed loop reaches its goal.

Each cell of the initial-apex grid runs the closed loop for ``strides`` strides on a plant
map with the true parameters: a :class:`~slipcas.control.Deadbeat` controller is called
with its estimate ``p_hat``; an :class:`~slipcas.control.AdaptiveController` starts from
the estimate ``p_hat`` in every cell and adapts it. A cell *converges* when the apex is
within ``tol`` (relative) of the goal at the end and stays there; a failed stride or an
unreachable goal is not converged.
"""
from __future__ import annotations

import math
import pickle
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from slipcas.analysis.io import Result
from slipcas.analysis.plots import plot_basin, plot_parameter_basin
from slipcas.arguments import check_parameters
from slipcas.cluster import run_tasks
from slipcas.control.adaptive.controller import AdaptiveController
from slipcas.control.deadbeat.solver import Deadbeat
from slipcas.control.simulation.plants import MapPlant
from slipcas.control.simulation.protocols import FixedEstimate, LoopController, as_controller, as_plant
from slipcas.control.simulation.step import closed_loop_step
from slipcas.errors import ArgumentError, SlipcasError
from slipcas.figures import PlotTarget, plot_to
from slipcas.models.base import as_vector
from slipcas.progress import Progress

if TYPE_CHECKING:  # (matplotlib is imported only to draw)
    from matplotlib.axes import Axes

@dataclass
class BasinResult(Result):
    """A basin of attraction on an initial-apex grid (SI units).

    Attributes
    ----------
    z_grid, ydot_grid : numpy.ndarray
        Initial apex heights (m) and forward speeds (m/s).
    X_goal : numpy.ndarray (2,)
        The goal ``[z, ydot]`` (m, m/s).
    p_true : numpy.ndarray (2,)
        The plant's ``[k, d]`` (N/m, N s/m).
    p_hat_ratio : numpy.ndarray (2,)
        The controller's initial estimate over the truth (``k_hat/k``, ``d_hat/d``).
    converged : numpy.ndarray (Nz, Ny), bool
    strides_to_converge : numpy.ndarray (Nz, Ny), int
        First stride after which the apex stays within ``tol`` (-1: never).
    final_error : numpy.ndarray (Nz, Ny)
        ``|X_end - X_goal| / |X_goal|`` (inf when a stride failed).
    strides : int
    tol : float
    controller : str
        Its description.
    """

    kind = "basin"

    z_grid: np.ndarray
    ydot_grid: np.ndarray
    X_goal: np.ndarray
    p_true: np.ndarray
    p_hat_ratio: np.ndarray
    converged: np.ndarray
    strides_to_converge: np.ndarray
    final_error: np.ndarray
    strides: int
    tol: float
    controller: str = ""

    def __post_init__(self):
        _coerce(self, ("z_grid", "ydot_grid", "X_goal", "p_true", "p_hat_ratio", "final_error"))

    def summary(self) -> str:
        """One line: share of the grid that converges."""
        return (f"basin of {self.controller}: {int(self.converged.sum())}/{self.converged.size} initial apexes "
                f"converge to z={self.X_goal[0]:.4g} m, ydot={self.X_goal[1]:.4g} m/s within {self.strides} strides")

    def plot(self, target: PlotTarget = None, *, ax: Axes | None = None) -> Any:
        """The basin as an image over the initial apex grid.

        ``target``: None (a new figure, returned), a file path (.png/.pdf/.svg, written; the
        path returned) or matplotlib axes (drawn into, returned); see :func:`slipcas.figures.plot_to`.
        ``ax=`` is the older name of an axes target."""

        return plot_to(ax if target is None else target, lambda a: plot_basin(self, ax=a[0]))


def _coerce(result, floats) -> None:
    """The array fields of a basin result as numpy arrays (as reloaded from JSON / npz)."""
    for name in floats:
        setattr(result, name, np.asarray(getattr(result, name), dtype=float))
    result.converged = np.asarray(result.converged, dtype=bool)
    result.strides_to_converge = np.asarray(result.strides_to_converge, dtype=int)
    result.strides = int(result.strides)
    result.tol = float(result.tol)


def _grid(name, values, unit):
    try:
        g = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ArgumentError(f"{name} must be numbers ({unit}), got {values!r}") from None
    if g.size < 1 or not np.all(np.isfinite(g)) or not np.all(g > 0):
        raise ArgumentError(f"{name} must be positive finite values ({unit})")
    return g


def _loop_controller(controller, adaptive: bool, ph) -> LoopController:
    """The cell's controller as the closed loop calls it: the adaptive one starting from
    ``ph`` (learning every stride), or the deadbeat one with the fixed estimate ``ph``."""
    if adaptive:
        controller.p = ph
        return as_controller(controller)
    return as_controller(FixedEstimate(controller, ph), observes=False)


def _run(controller, adaptive, X, Xg, ph, pt, plant, strides, tol, scale) -> tuple[int, float]:
    """One closed-loop run (:func:`~slipcas.control.simulation.step.closed_loop_step`): the
    first stride after which the apex stays within ``tol`` of the goal (-1: never) and the
    final relative error (inf when a stride failed)."""
    inside, e = -1, math.inf
    try:
        ctl, pl = _loop_controller(controller, adaptive, ph), as_plant(MapPlant(plant, pt))
        for n in range(1, strides + 1):
            step = closed_loop_step(ctl, pl, X, Xg, adapting=adaptive)
            if not step.completed:
                return -1, math.inf
            X = step.X_next
            e = float(np.linalg.norm(X - Xg)) / scale
            inside = (n if inside < 0 else inside) if e <= tol else -1
    except (SlipcasError, ValueError):
        return -1, math.inf
    return inside, e


_FROM_FACTORY: dict[bytes, object] = {}


def _controller_and_factory(controller, executor):
    """``(controller, factory)``: a controller given as itself (factory None; not with an
    executor: it holds compiled Functions that are not sent) or as a picklable
    zero-argument factory (built here once, and once per worker process)."""
    if isinstance(controller, (Deadbeat, AdaptiveController)):
        if executor is not None:
            raise ArgumentError("with executor=, give controller as a picklable factory, e.g. "
                                "functools.partial(Deadbeat, model, map='exact'): each worker builds its own")
        return controller, None
    if callable(controller):
        ctrl = controller()
        _controller_kind(ctrl)
        return ctrl, controller
    _controller_kind(controller)  # ArgumentError naming what is expected
    return controller, None  # pragma: no cover


def _built(factory):
    key = pickle.dumps(factory)
    if key not in _FROM_FACTORY:
        _FROM_FACTORY[key] = factory()
    return _FROM_FACTORY[key]


def _cells(task) -> list[tuple[int, float]]:
    """One row of cells on a worker: ``_run`` from each start apex with each estimate."""
    factory, adaptive, starts, estimates, Xg, pt, plant, strides, tol, scale = task
    ctrl = _built(factory)
    saved = ctrl.p if adaptive else None
    try:
        return [_run(ctrl, adaptive, np.array(X, dtype=float), Xg, np.array(ph, dtype=float), pt, plant, strides,
                     tol, scale) for X, ph in zip(starts, estimates)]
    finally:
        if adaptive:
            ctrl.p = saved


def _rows(factory, adaptive, rows, Xg, pt, plant, strides, tol, scale, executor, bar, first, err, conv):
    """Run ``rows`` (per row: start apexes and estimates) on ``executor``; fill the arrays."""
    tasks = [(factory, adaptive, starts, ests, Xg, pt, plant, strides, tol, scale) for starts, ests in rows]
    for i, out in enumerate(run_tasks(_cells, tasks, executor, bar, what="basin cells", size=lambda t: len(t[2]))):
        for j, (f, e) in enumerate(out):
            first[i, j], err[i, j] = f, e
    conv[...] = first > 0


def _controller_kind(controller) -> bool:
    """True for an adaptive controller, False for a deadbeat one, else ArgumentError."""
    if isinstance(controller, AdaptiveController):
        return True
    if isinstance(controller, Deadbeat):
        return False
    raise ArgumentError(f"controller must be a Deadbeat or an AdaptiveController, got {controller!r}")


def _label(controller, adaptive: bool) -> str:
    return (f"adaptive ({controller.predictor} predictor, {controller.deadbeat_map} deadbeat)" if adaptive
            else f"deadbeat ({controller.map_kind} map)")


def _check_run(strides, tol) -> None:
    if isinstance(strides, bool) or not isinstance(strides, (int, np.integer)) or strides < 1:
        raise ArgumentError(f"strides must be a positive integer, got {strides!r}")
    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and tol > 0):
        raise ArgumentError(f"tol must be a positive number, got {tol!r}")


def basin(controller, X_goal, p_true, z_grid, ydot_grid, p_hat=None, plant=None, strides: int = 10,
          tol: float = 1e-6, progress: bool = True, executor=None) -> BasinResult:
    """The basin of attraction of ``controller`` for the goal ``X_goal``.

    Parameters
    ----------
    controller : Deadbeat or AdaptiveController, or a factory of one
        A deadbeat controller (called with ``p_hat``) or an adaptive one (its estimate
        reset to ``p_hat`` in every cell, then adapted); with ``executor``, a picklable
        zero-argument factory of it (``functools.partial(Deadbeat, model, map="exact")``),
        which each worker process calls once.
    X_goal : array (2,)
        Goal apex ``[z, ydot]`` (m, m/s).
    p_true : array (2,)
        The plant's ``[k, d]`` (N/m, N s/m).
    z_grid, ydot_grid : array
        Initial apex heights (m) and speeds (m/s).
    p_hat : array (2,), optional
        The controller's (initial) estimate; default ``p_true``.
    plant : ReturnMap, optional
        The plant stride; default ``model.map("exact")``.
    strides : int
        Strides per cell.
    tol : float
        Relative apex error counted as converged.
    progress : bool
        A progress bar over the cells.
    executor : concurrent.futures.Executor, distributed.Client or str, optional
        Run the rows of cells there (process pool, Dask; :mod:`slipcas.cluster`); the
        plant is sent as its recipe. Same cells, same result.

    Raises
    ------
    ArgumentError
        Bad goal, parameters, grids, strides or tol; a controller instance with ``executor``.
    """
    controller, factory = _controller_and_factory(controller, executor)
    adaptive = _controller_kind(controller)
    model = controller.model
    Xg = as_vector("X_goal", X_goal, 2, ("z", "ydot"))
    pt = as_vector("p_true", p_true, 2, ("k", "d"))
    ph = pt.copy() if p_hat is None else as_vector("p_hat", p_hat, 2, ("k", "d"))
    check_parameters(pt[0], pt[1], name="p_true")
    check_parameters(ph[0], ph[1], name="p_hat")
    zg = _grid("z_grid", z_grid, "m")
    yg = _grid("ydot_grid", ydot_grid, "m/s")
    _check_run(strides, tol)
    plant = plant if plant is not None else model.map("exact")
    scale = float(np.linalg.norm(Xg))
    conv = np.zeros((zg.size, yg.size), bool)
    first = np.full((zg.size, yg.size), -1, int)
    err = np.full((zg.size, yg.size), np.inf)
    bar = Progress(conv.size, label="basin cells", enabled=progress)
    saved_p = controller.p if adaptive else None
    try:
        if executor is not None:
            rows = [([[z, y] for y in yg], [ph] * yg.size) for z in zg]
            _rows(factory, adaptive, rows, Xg, pt, plant, strides, tol, scale, executor, bar, first, err, conv)
        else:
            for i, z in enumerate(zg):
                for j, y in enumerate(yg):
                    first[i, j], err[i, j] = _run(controller, adaptive, np.array([z, y]), Xg, ph, pt, plant,
                                                  strides, tol, scale)
                    conv[i, j] = first[i, j] > 0
                    bar.update()
    finally:
        bar.close()
        if adaptive:
            controller.p = saved_p
    label = _label(controller, adaptive)
    ratio = np.where(pt > 0, ph / np.where(pt > 0, pt, 1.0), 1.0)
    return BasinResult(z_grid=zg, ydot_grid=yg, X_goal=Xg, p_true=pt, p_hat_ratio=ratio, converged=conv,
                       strides_to_converge=first, final_error=err, strides=strides, tol=tol, controller=label)


@dataclass
class ParameterBasinResult(Result):
    """The parameter errors from which a controller reaches its goal, from one initial apex
    (SI units; the ratios are dimensionless).

    Attributes
    ----------
    k_ratio_grid, d_ratio_grid : numpy.ndarray
        The controller's initial ``k_hat/k`` and ``d_hat/d``.
    X0, X_goal : numpy.ndarray (2,)
        Initial and goal apex ``[z, ydot]`` (m, m/s).
    p_true : numpy.ndarray (2,)
        The plant's ``[k, d]`` (N/m, N s/m).
    converged, strides_to_converge, final_error, strides, tol, controller
        As for :class:`BasinResult`, over (k ratio, d ratio).
    """

    kind = "parameter_basin"

    k_ratio_grid: np.ndarray
    d_ratio_grid: np.ndarray
    X0: np.ndarray
    X_goal: np.ndarray
    p_true: np.ndarray
    converged: np.ndarray
    strides_to_converge: np.ndarray
    final_error: np.ndarray
    strides: int
    tol: float
    controller: str = ""

    def __post_init__(self):
        _coerce(self, ("k_ratio_grid", "d_ratio_grid", "X0", "X_goal", "p_true", "final_error"))

    def summary(self) -> str:
        """One line: share of the parameter-error grid that converges."""
        return (f"parameter basin of {self.controller}: {int(self.converged.sum())}/{self.converged.size} initial "
                f"estimates converge from z={self.X0[0]:.4g} m, ydot={self.X0[1]:.4g} m/s within {self.strides} strides")

    def plot(self, target: PlotTarget = None, *, ax: Axes | None = None) -> Any:
        """The basin as an image over the estimate errors.

        ``target``: None (a new figure, returned), a file path (.png/.pdf/.svg, written; the
        path returned) or matplotlib axes (drawn into, returned); see :func:`slipcas.figures.plot_to`.
        ``ax=`` is the older name of an axes target."""

        return plot_to(ax if target is None else target, lambda a: plot_parameter_basin(self, ax=a[0]))


def parameter_basin(controller, X0, X_goal, p_true, k_ratios, d_ratios, plant=None, strides: int = 10,
                    tol: float = 1e-6, progress: bool = True, executor=None) -> ParameterBasinResult:
    """The initial parameter errors from which ``controller`` reaches ``X_goal`` from the
    apex ``X0`` (m, m/s): the controller starts from ``p_hat = [k_ratio k, d_ratio d]``
    (adaptive: then adapts; deadbeat: keeps it) on a plant with ``p_true`` (N/m, N s/m).

    Raises
    ------
    ArgumentError
        Bad apexes, parameters, ratios (must be positive; ``d_ratio`` is ignored when
        ``d = 0``), strides or tol; a controller instance with ``executor``.

    ``controller`` and ``executor`` are as for :func:`basin` (rows of ``k_ratio`` per task).
    """
    controller, factory = _controller_and_factory(controller, executor)
    adaptive = _controller_kind(controller)
    model = controller.model
    X0 = as_vector("X0", X0, 2, ("z", "ydot"))
    Xg = as_vector("X_goal", X_goal, 2, ("z", "ydot"))
    pt = as_vector("p_true", p_true, 2, ("k", "d"))
    check_parameters(pt[0], pt[1], name="p_true")
    kr = _grid("k_ratios", k_ratios, "dimensionless")
    dr = _grid("d_ratios", d_ratios, "dimensionless")
    _check_run(strides, tol)
    plant = plant if plant is not None else model.map("exact")
    scale = float(np.linalg.norm(Xg))
    shape = (kr.size, dr.size)
    conv, first, err = np.zeros(shape, bool), np.full(shape, -1, int), np.full(shape, np.inf)
    bar = Progress(conv.size, label="parameter basin cells", enabled=progress)
    saved_p = controller.p if adaptive else None
    try:
        if executor is not None:
            rows = [([X0] * dr.size, [pt * np.array([a, b]) for b in dr]) for a in kr]
            _rows(factory, adaptive, rows, Xg, pt, plant, strides, tol, scale, executor, bar, first, err, conv)
        else:
            for i, a in enumerate(kr):
                for j, b in enumerate(dr):
                    ph = pt * np.array([a, b])
                    first[i, j], err[i, j] = _run(controller, adaptive, X0.copy(), Xg, ph, pt, plant, strides, tol,
                                                  scale)
                    conv[i, j] = first[i, j] > 0
                    bar.update()
    finally:
        bar.close()
        if adaptive:
            controller.p = saved_p
    return ParameterBasinResult(k_ratio_grid=kr, d_ratio_grid=dr, X0=X0, X_goal=Xg, p_true=pt, converged=conv,
                                strides_to_converge=first, final_error=err, strides=strides, tol=tol,
                                controller=_label(controller, adaptive))

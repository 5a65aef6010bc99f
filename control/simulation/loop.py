"""Stride-by-stride simulation of a controller against a plant.

``simulate(controller, plant, X0, goals, strides, adapt_from=0)`` runs

    u_n = controller.control(X_n, X*_n);  X_{n+1} = plant(X_n, u_n);
    controller.observe(X_n, u_n, X_{n+1})   (updating only from stride adapt_from on)

(one :func:`~slipcas.control.simulation.step.closed_loop_step` per stride) and returns a
:class:`SimulationResult`. The controller and the plant are what the protocols
:class:`~slipcas.control.simulation.protocols.Controller` and
:class:`~slipcas.control.simulation.protocols.Plant` declare: the plant is any callable
``(X, u) -> X_next`` (a robot, another simulator,
:func:`slipcas.control.simulation.plants.plant_from_model`). A fall (the plant raises
:class:`slipcas.StepError`, returns a non-finite apex or ``z <= 0``) or a controller failure
ends the run with the reason in ``result.status``; it never raises.
"""
from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass
from typing import IO, Any, Callable

import numpy as np

from slipcas.arguments import ArrayLike
from slipcas.control.simulation import outcome
from slipcas.control.simulation.goals import Goals, GoalSchedule, as_goal_schedule
from slipcas.control.simulation.plants import ModelPlant, plant_from_model
from slipcas.control.simulation.protocols import (
    ControlLaw,
    Controller,
    LoopController,
    Plant,
    as_controller,
    as_plant,
)
from slipcas.control.simulation.result_plot import plot_result
from slipcas.control.simulation.step import Stride, closed_loop_step
from slipcas.figures import PlotTarget, short_repr
from slipcas.models.base import HopperModel

__all__ = ["SimulationResult", "simulate", "plant_from_model", "ModelPlant"]

OK = outcome.OK


@dataclass
class SimulationResult:
    """Per-stride record of a run (SI units). ``N`` = completed strides.

    Attributes
    ----------
    X : (N+1, 2)
        Apex states ``[z, ydot]`` (m, m/s); ``X[n]`` starts stride ``n``.
    goal : (N, 2)
        Goal of stride ``n`` (the apex wanted at ``X[n+1]``).
    u : (N, 3)
        Controls (``control_names``).
    p_hat : (N+1, 2)
        Estimate ``[k_hat, d_hat]`` used for stride ``n``; the last row is the final one.
    p_true : (N, 2)
        The plant's true parameters of stride ``n`` (NaN if the plant does not say).
    X_pred : (N, 2)
        Predictor apex ``g(X_n, u_n, p_hat_n)`` (NaN without a predictor).
    error : (N, 2)
        Prediction error ``X[n+1] - X_pred[n]`` (3.4).
    adapted : (N,) bool
        Whether stride ``n`` was in the adaptive part (``n >= adapt_from``).
    update_status, control_status : list of str
        Per stride: the :class:`~slipcas.control.adaptive.UpdateInfo` status and the
        deadbeat outcome (``"ok"``, ``"infeasible"``: closest reachable apex used).
    cond : (N,)
        Condition number of the relative Jacobian used in the update.
    t_td, t_b, t_lo, t_stride : (N,)
        Event times of each stride (s; NaN if the plant does not report them).
    t : (N+1,)
        Time of each apex from the start (s); stride count if times are unknown.
    status : str
        ``"ok"``, or why the run ended early (``"fall: ..."``, ``"plant output not
        finite"``, ``"controller failed: ..."``).
    message : str
        Details of a failure.
    control_names : tuple of str
    label : str
        Free text naming the run (a configuration name).
    """

    X: np.ndarray
    goal: np.ndarray
    u: np.ndarray
    p_hat: np.ndarray
    p_true: np.ndarray
    X_pred: np.ndarray
    error: np.ndarray
    adapted: np.ndarray
    update_status: list
    control_status: list
    cond: np.ndarray
    t_td: np.ndarray
    t_b: np.ndarray
    t_lo: np.ndarray
    t_stride: np.ndarray
    t: np.ndarray
    status: str = OK
    message: str = ""
    adapt_from: int = 0
    control_names: tuple = ("u0", "u1", "u2")
    label: str = ""
    failed_u: np.ndarray | None = None
    #: covariance of ``p_hat`` (N+1, 2, 2) ((N/m)^2, (N s/m)^2) from an estimator that has one
    #: (``estimator="rls"`` / ``"ekf"``), NaN otherwise
    p_cov: np.ndarray | None = None

    # ------------------------------------------------------------------ summaries
    @property
    def n_strides(self) -> int:
        """Completed strides ``N``."""
        return len(self.goal)

    @property
    def ok(self) -> bool:
        return self.status == OK

    def tracking_error(self) -> np.ndarray:
        """Per stride ``100 |X[n+1] - goal[n]| / |goal[n]|`` (%), the argument of (3.15)."""
        return outcome.tracking_error(self.X[1:], self.goal)

    def estimate_error(self) -> np.ndarray:
        """Per stride ``100 |p_hat[n+1] - p_true[n]| / p_true[n]`` (%), columns ``k, d``:
        the arguments of (3.13), (3.14)."""
        return outcome.estimate_error(self.p_hat[1:], self.p_true)

    def sse(self) -> dict[str, float]:
        """Steady-state errors (3.13)-(3.15) in percent, taken at the last completed stride.

        Returns
        -------
        dict
            ``sse_a`` (tracking), ``sse_k``, ``sse_d`` (estimation); NaN without strides
            or without the plant's true parameters.
        """
        if self.n_strides == 0:
            return {"sse_a": math.nan, "sse_k": math.nan, "sse_d": math.nan}
        a = self.tracking_error()[-1]
        k, d = self.estimate_error()[-1]
        return {"sse_a": float(a), "sse_k": float(k), "sse_d": float(d)}

    def recovery_stride(self, after: int, tol: float = 0.01, metric: str = "sse_a") -> int | None:
        """Strides after ``after`` until the error stays below ``tol`` (%) to the end.

        Parameters
        ----------
        after : int
            Stride index of the disturbance (e.g. the leg breakage).
        tol : float
            Threshold in percent.
        metric : {"sse_a", "sse_k", "sse_d"}

        Returns
        -------
        int or None
            ``r`` such that every stride ``n >= after + r`` has error below ``tol``
            (``r = 0``: never above it); None if the run ends above it.
        """
        err = {"sse_a": self.tracking_error(), "sse_k": self.estimate_error()[:, 0],
               "sse_d": self.estimate_error()[:, 1]}[metric]
        above = np.nonzero(~(err[after:] < tol))[0]
        if len(above) == 0:
            return 0
        r = int(above[-1]) + 1
        return r if after + r < len(err) else None

    # ------------------------------------------------------------------ figure
    def __repr__(self) -> str:
        return short_repr(self, ["label", "status", "n_strides", "adapt_from"])

    def plot(self, path: PlotTarget = None, figsize: tuple[float, float] = (6.4, 7.2), dpi: int = 130) -> Any:
        """Apex height and forward speed against the goals, and the estimate ``k_hat``,
        ``d_hat`` against the plant's true values (when the plant reports them), per stride.

        Parameters
        ----------
        path : str, path-like or matplotlib Axes, optional
            File to write (``.png``, ``.pdf`` or ``.svg``; checked before drawing), written
            all-or-nothing; or axes to draw the four panels into (their place is split);
            without it the figure is returned, e.g. for ``plt.show()``. The same target
            every result's ``plot`` takes (:func:`slipcas.figures.plot_to`).
        figsize : (float, float)
            Figure size, inches.
        dpi : int
            Resolution of a written raster file.

        Returns
        -------
        matplotlib.figure.Figure, str or list of Axes
            The figure (no ``path``), the path written, or the axes drawn into.

        Raises
        ------
        slipcas.ArgumentError
            A ValueError naming ``path`` if its extension is not a figure format or its folder does not exist.
        """
        return plot_result(self, path, figsize=figsize, dpi=dpi)

    # ------------------------------------------------------------------ export
    def rows(self) -> list[dict[str, Any]]:
        """One dict per stride (see :meth:`to_csv` for the columns)."""
        out = []
        ta, te = self.tracking_error(), self.estimate_error()
        names = self.control_names
        for n in range(self.n_strides):
            row = {"label": self.label, "stride": n, "t": self.t[n],
                   "z": self.X[n, 0], "ydot": self.X[n, 1],
                   "z_goal": self.goal[n, 0], "ydot_goal": self.goal[n, 1]}
            row.update({names[i]: self.u[n, i] for i in range(3)})
            row.update({"k_hat": self.p_hat[n, 0], "d_hat": self.p_hat[n, 1],
                        "k_true": self.p_true[n, 0], "d_true": self.p_true[n, 1],
                        "z_pred": self.X_pred[n, 0], "ydot_pred": self.X_pred[n, 1],
                        "e_z": self.error[n, 0], "e_ydot": self.error[n, 1],
                        "z_next": self.X[n + 1, 0], "ydot_next": self.X[n + 1, 1],
                        "k_hat_next": self.p_hat[n + 1, 0], "d_hat_next": self.p_hat[n + 1, 1],
                        "t_td": self.t_td[n], "t_b": self.t_b[n], "t_lo": self.t_lo[n],
                        "t_stride": self.t_stride[n], "adapted": int(self.adapted[n]),
                        "update": self.update_status[n], "deadbeat": self.control_status[n],
                        "cond": self.cond[n], "err_a_pct": ta[n], "err_k_pct": te[n, 0],
                        "err_d_pct": te[n, 1], "run_status": self.status})
            out.append(row)
        return out

    def to_csv(self, path: str | os.PathLike[str] | IO[str] | None = None, header: bool = True) -> str:
        """Write the per-stride table as CSV; return the text.

        Columns: ``label, stride, t`` (s, apex time), ``z, ydot`` (apex, m, m/s),
        ``z_goal, ydot_goal``, the three controls, ``k_hat, d_hat`` (estimate used),
        ``k_true, d_true``, ``z_pred, ydot_pred`` (predictor), ``e_z, e_ydot`` (3.4),
        ``z_next, ydot_next`` (apex reached), ``k_hat_next, d_hat_next`` (after the
        update), ``t_td, t_b, t_lo, t_stride`` (s), ``adapted`` (1/0), ``update``,
        ``deadbeat`` (statuses), ``cond``, ``err_a_pct, err_k_pct, err_d_pct`` (the
        per-stride arguments of (3.13)-(3.15), %), ``run_status``.

        Parameters
        ----------
        path : str or path-like, optional
            File to write; or a file object (appended to).
        header : bool
            Write the header line.
        """
        rows = self.rows()
        buf = io.StringIO()
        fields = list(rows[0]) if rows else ["label", "stride", "run_status"]
        w = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
        if header:
            w.writeheader()
        for r in rows:
            w.writerow({k: (repr(float(v)) if isinstance(v, (float, np.floating)) else v) for k, v in r.items()})
        text = buf.getvalue()
        if path is not None:
            if hasattr(path, "write"):
                path.write(text)
            else:
                with open(path, "w", newline="") as fh:
                    fh.write(text)
        return text

    @classmethod
    def from_csv(cls, path: str | os.PathLike[str]) -> "SimulationResult":
        """Read back a result written by :meth:`to_csv` (one run per file).

        Every per-stride array is restored (floats round-trip exactly: they are
        written with ``repr``). Not stored in the CSV: ``message`` and ``failed_u``;
        ``adapt_from`` is taken as the first adapted stride.

        Raises
        ------
        ValueError
            Naming the file if it holds no stride or a column is missing.
        """
        with open(path, newline="") as fh:
            rows = list(csv.DictReader(fh))
        if not rows:
            raise ValueError(f"{path}: no stride rows")
        cols = list(rows[0])
        try:
            i0, i1 = cols.index("ydot_goal") + 1, cols.index("k_hat")
        except ValueError as exc:
            raise ValueError(f"{path}: not a SimulationResult CSV ({exc})") from None
        names = tuple(cols[i0:i1])
        if len(names) != 3:
            raise ValueError(f"{path}: expected 3 control columns, found {names}")

        def col(*keys):
            try:
                return np.array([[float(r[k]) for k in keys] for r in rows])
            except KeyError as exc:
                raise ValueError(f"{path}: missing column {exc}") from None

        X = np.vstack([col("z", "ydot"), col("z_next", "ydot_next")[-1:]])
        p_hat = np.vstack([col("k_hat", "d_hat"), col("k_hat_next", "d_hat_next")[-1:]])
        t_stride = col("t_stride")[:, 0]
        t = col("t")[:, 0]
        t = np.append(t, t[-1] + outcome.stride_time(t_stride[-1]))
        adapted = col("adapted")[:, 0].astype(bool)
        return cls(
            X=X, goal=col("z_goal", "ydot_goal"), u=col(*names), p_hat=p_hat,
            p_true=col("k_true", "d_true"), X_pred=col("z_pred", "ydot_pred"),
            error=col("e_z", "e_ydot"), adapted=adapted,
            update_status=[r["update"] for r in rows], control_status=[r["deadbeat"] for r in rows],
            cond=col("cond")[:, 0], t_td=col("t_td")[:, 0], t_b=col("t_b")[:, 0],
            t_lo=col("t_lo")[:, 0], t_stride=t_stride, t=t, status=rows[0]["run_status"],
            adapt_from=int(np.argmax(adapted)) if adapted.any() else len(rows),
            control_names=names, label=rows[0]["label"],
        )

    def trajectory(self, model: HopperModel, samples: int = 60) -> dict[str, np.ndarray]:
        """The continuous hip trajectory of every completed stride, for plots.

        Each stride is re-simulated by ``model.trajectory`` (exact map) from the recorded
        apex, control and true parameters and placed at its apex time; ``y`` runs on.

        Returns
        -------
        dict
            Arrays ``t`` (s), ``y``, ``z`` (m), ``ydot``, ``zdot`` (m/s), ``stance`` (bool).
        """
        parts: dict[str, list[np.ndarray]] = {k: [] for k in ("t", "y", "z", "ydot", "zdot", "stance")}
        y0 = 0.0
        for n in range(self.n_strides):
            p = self.p_true[n] if np.all(np.isfinite(self.p_true[n])) else self.p_hat[n]
            tr = model.trajectory(self.X[n], self.u[n], p, samples=samples)
            t0 = self.t[n] if np.isfinite(self.t[n]) else 0.0
            s = slice(0 if n == 0 else 1, None)  # the apex joining two strides once
            parts["t"].append(t0 + tr["t"][s])
            parts["y"].append(y0 + tr["y"][s])
            for key in ("z", "ydot", "zdot"):
                parts[key].append(tr[key][s])
            parts["stance"].append(tr["phase"][s] == "stance")
            y0 += tr["y"][-1]
        if not parts["t"]:
            return {k: np.zeros(0) for k in parts}
        return {k: np.concatenate(v) for k, v in parts.items()}


class _Record:
    """The per-stride lists of a run, and the :class:`SimulationResult` they make."""

    _ROWS = ("goal", "u", "p_true", "X_pred", "error", "adapted", "update_status", "control_status", "cond",
             "t_td", "t_b", "t_lo", "t_stride")
    _EVENTS = ("t_td", "t_b", "t_lo", "t_stride")

    def __init__(self, controller: LoopController, X0: np.ndarray, adapt_from: int, label: str):
        self.controller, self.adapt_from, self.label = controller, int(adapt_from), label
        self.rows: dict[str, list] = {k: [] for k in self._ROWS}
        self.X = [X0.copy()]
        self.p_hat = [controller.estimate()]
        self.p_cov = [controller.covariance()]
        self.times = [0.0]
        self.status, self.message = OK, ""
        self.failed_u: np.ndarray | None = None

    def add(self, step: Stride, goal, adapting: bool) -> None:
        """Record the completed stride ``step`` towards ``goal``."""
        X_pred, error, update_status, cond = step.report()
        rec = self.rows
        rec["goal"].append(np.asarray(goal, dtype=float))
        rec["u"].append(step.u)
        rec["p_true"].append(step.p_true)
        rec["X_pred"].append(X_pred)
        rec["error"].append(error)
        rec["adapted"].append(adapting)
        rec["update_status"].append(update_status)
        rec["control_status"].append(step.control_status)
        rec["cond"].append(cond)
        for key in self._EVENTS:
            rec[key].append(float((step.events or {}).get(key, math.nan)))
        self.times.append(self.times[-1] + outcome.stride_time(rec["t_stride"][-1]))
        self.X.append(step.apex().copy())
        self.p_hat.append(self.controller.estimate())
        self.p_cov.append(self.controller.covariance())

    def end(self, step: Stride) -> None:
        """The run ends with the failed stride ``step``."""
        self.status, self.message, self.failed_u = step.status, step.message, step.failed_u

    def result(self) -> SimulationResult:
        rec = self.rows
        arr = {k: np.array(v, dtype=float) for k, v in rec.items()
               if k not in ("update_status", "control_status", "adapted")}
        n = len(rec["goal"])

        def shaped(key, cols):
            return arr[key].reshape(n, cols) if n else np.zeros((0, cols))

        return SimulationResult(
            X=np.array(self.X), goal=shaped("goal", 2), u=shaped("u", 3), p_hat=np.array(self.p_hat),
            p_true=shaped("p_true", 2), X_pred=shaped("X_pred", 2), error=shaped("error", 2),
            adapted=np.array(rec["adapted"], dtype=bool), update_status=list(rec["update_status"]),
            control_status=list(rec["control_status"]), cond=arr["cond"],
            t_td=arr["t_td"], t_b=arr["t_b"], t_lo=arr["t_lo"], t_stride=arr["t_stride"],
            t=np.array(self.times), status=self.status, message=self.message, adapt_from=self.adapt_from,
            control_names=self.controller.control_names, label=self.label, failed_u=self.failed_u,
            p_cov=np.array(self.p_cov),
        )


def _check_start(X0, strides) -> tuple[np.ndarray, int]:
    strides = int(strides)
    if strides < 0:
        raise ValueError(f"strides must be non-negative, got {strides}")
    X = np.asarray(X0, dtype=float).reshape(-1)
    if X.size != 2 or not np.all(np.isfinite(X)) or X[0] <= 0:
        raise ValueError(f"X0 must be a finite apex [z > 0, ydot] (m, m/s), got {X0!r}")
    return X, strides


def simulate(
    controller: Controller | ControlLaw,
    plant: Plant,
    X0: ArrayLike,
    goals: Goals,
    strides: int,
    adapt_from: int = 0,
    label: str = "",
    stop: Callable[[SimulationResult], bool] | None = None,
) -> SimulationResult:
    """Run ``controller`` against ``plant`` for ``strides`` strides.

    Parameters
    ----------
    controller : Controller
        Has ``control(X, X_goal) -> u``, ``observe(X, u, X_next)`` and ``p`` (the protocol
        :class:`~slipcas.control.simulation.protocols.Controller`, e.g. an
        :class:`~slipcas.control.AdaptiveController`). ``observe`` is called after every
        stride from ``adapt_from`` on; before it with ``update=False`` if it takes that
        keyword (to record predictions; :class:`~slipcas.control.simulation.protocols.RecordingController`),
        otherwise not at all (a run that never adapts needs no ``observe``: a
        :class:`~slipcas.control.simulation.protocols.ControlLaw` is enough).
    plant : Plant
        ``(X, u) -> X_next`` (m, m/s) (the protocol
        :class:`~slipcas.control.simulation.protocols.Plant`). If it has attributes ``p``
        (true ``[k, d]`` of the next stride) and ``last`` (dict with ``t_td, t_b, t_lo,
        t_stride`` in s) when the run starts, they are recorded
        (:class:`~slipcas.control.simulation.protocols.ReportingPlant`). It signals a fall by raising
        :class:`slipcas.StepError` (or ``ValueError``) or returning a non-finite apex.
    X0 : array (2,)
        Initial apex ``[z, ydot]`` (m, m/s).
    goals
        A constant goal ``[z*, ydot*]``, a sequence of per-stride goals (the last one
        repeats), or a callable ``(n, t) -> [z*, ydot*]`` of the stride index and apex
        time (s); see :mod:`slipcas.control.simulation.goals` (``step_goal``, ``sinusoid_goal``).
    strides : int
        Number of strides to run.
    adapt_from : int
        First stride whose outcome updates the estimate (earlier ones: non-adaptive).
    label : str
        Stored in the result.
    stop : callable, optional
        ``stop(partial_result) -> bool`` checked after each stride (e.g. steady state).

    Returns
    -------
    SimulationResult

    Raises
    ------
    slipcas.ArgumentError
        Before the first stride: the controller lacks ``control`` or ``p`` (or ``observe``
        in a run that adapts), or the plant is not callable; bad ``X0``, ``goals`` or ``strides``.
    """
    schedule: GoalSchedule = as_goal_schedule(goals)
    X, strides = _check_start(X0, strides)
    ctl = as_controller(controller, observes=adapt_from < strides)
    pl = as_plant(plant)
    record = _Record(ctl, X, adapt_from, label)
    for n in range(strides):
        goal = schedule(n, record.times[-1])
        adapting = n >= adapt_from
        step = closed_loop_step(ctl, pl, X, goal, adapting)
        if not step.completed:
            record.end(step)
            break
        record.add(step, goal, adapting)
        X = step.apex()
        if stop is not None and stop(record.result()):
            break
    return record.result()

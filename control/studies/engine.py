"""Lock-step batched evaluation of many adaptive-control runs (the study's engine).

One *run* is a goal ``X* = [z*, ydot*]``, true parameters ``p = [k, d]`` and an initial
estimate ``p_hat0 = [k_dev k, d_dev d]``; it starts at the goal apex ``X0 = X*`` and
repeats, exactly as :func:`slipcas.control.simulate` with
:meth:`AdaptiveController.from_config` and ``plant_from_model(model, p, steps=16)``:

1. ``u = deadbeat(X, X*, p_hat)`` (:meth:`Deadbeat.warm_function`, Newton only, started
   from the previous stride's unknowns when there are some and from the energy seed when
   that fails, as the controller's warm start; a run whose Newton fails gets the
   controller's own Ipopt fallback / closest-apex logic in Python);
2. ``X_next = plant(X, u, p)``: the exact map with 16 RK8 steps per stance segment, while
   the ESM predictor and the exact deadbeat use the default 8, so the plant is not the
   predictor's discretisation;
3. ``p_hat = adaptive_update(X, u, X_next, p_hat, bounds)`` (:mod:`control.update_law`);

until steady state (:func:`is_steady`) or the stride cap. Each of the three Functions is
mapped over ``width`` columns (``Function.map``) and, for big studies, compiled to C
(:class:`slipcas.backends.compiled.NativeFunction`); ``width`` slots run in lock-step, a slot
whose run has finished takes the next run of the chunk, so no slot idles until the
chunk's queue is empty. The three pieces are compiled separately (not fused into one
Function per configuration) so the plant and the AAS deadbeat are compiled once and
shared by the configurations.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from slipcas.backends.evaluation import batch
from slipcas.control.adaptive.controller import CONFIGURATIONS, warm_factor
from slipcas.control.adaptive.update_law import UpdateStatus, default_bounds, update_function
from slipcas.control.deadbeat.solver import Deadbeat, warm_guess
from slipcas.control.simulation import outcome
from slipcas.models.registry import model_class

__all__ = ["ChunkTask", "run_chunk", "is_steady", "PLANT_STEPS", "STEADY_TOL", "ESTIMATE_TOL"]

#: RK8 steps per stance segment of the plant (the ESM predictor uses the default 8)
PLANT_STEPS = 16
#: steady state: apex change below this (m, m/s; the thesis' 1e-4) ...
STEADY_TOL = 1e-4
#: ... and relative estimate change below this (adaptive runs; see :func:`is_steady`)
ESTIMATE_TOL = 1e-7
CONVERGED = outcome.CONVERGED
STRIDE_CAP = outcome.STRIDE_CAP


def is_steady(X_prev, X_next, p_prev, p_next, tol: float = STEADY_TOL,
              estimate_tol: float = ESTIMATE_TOL) -> np.ndarray:
    """Steady state of the closed loop after one stride (vectorised over columns).

    Parameters
    ----------
    X_prev, X_next : array (2,) or (2, n)
        Apex before and after the stride (m, m/s).
    p_prev, p_next : array (2,) or (2, n)
        Estimate before and after the update (N/m, N s/m).
    tol : float
        Bound on ``|X_next - X_prev|`` (the thesis' 1e-4 "in the norm of the apex state").
    estimate_tol : float
        Bound on ``max |p_next - p_prev| / |p_prev|``: the closed loop's state includes
        the estimate, which still moves after the apex has settled (with the ESM
        predictor the apex settles first); without it ``SSE_k``, ``SSE_d`` would measure
        where the apex criterion happened to stop rather than the steady state.
    """
    dX = np.asarray(X_next, dtype=float) - np.asarray(X_prev, dtype=float)
    p_prev = np.asarray(p_prev, dtype=float)
    rel = np.abs(np.asarray(p_next, dtype=float) - p_prev) / np.abs(p_prev)
    # the 2-norm of the apex change and the larger relative estimate change, row by row
    return (np.sqrt(dX[0] * dX[0] + dX[1] * dX[1]) < tol) & (np.maximum(rel[0], rel[1]) < estimate_tol)


@dataclass
class ChunkTask:
    """One chunk of a study: picklable, so any ``concurrent.futures.Executor`` (processes,
    a Dask cluster) can run it.

    Attributes
    ----------
    model : {"slip", "tdslip"}
    config : {"nonadaptive", "aas", "esm", "exact"}
    chunk : int
        Chunk number (results are saved per chunk).
    index : numpy.ndarray of int
        Run numbers in the study's grid.
    params : numpy.ndarray (n, 6)
        Per run ``z*`` (m), ``ydot*`` (m/s), ``k`` (N/m), ``d`` (N s/m), ``k_dev``, ``d_dev``.
    max_strides : int
        Stride cap.
    width : int
        Lock-step slots.
    compiled : bool
        Evaluate through compiled C (else the CasADi VM).
    tol, estimate_tol : float
        Steady-state tolerances (:func:`is_steady`).
    gain : float
        ``K_e``.
    constants : tuple of (str, float)
        The model's constants (``m``, ``rho0``, ``g``) when not its defaults, else ``()``.
    warm_start : bool
        Warm-start the deadbeat's Newton from the previous stride (as
        ``AdaptiveController(warm_start=True)``); False starts every solve from the seed.
    """

    model: str
    config: str
    chunk: int
    index: np.ndarray
    params: np.ndarray
    max_strides: int = 60
    width: int = 64
    compiled: bool = True
    tol: float = STEADY_TOL
    estimate_tol: float = ESTIMATE_TOL
    gain: float = 0.5
    constants: tuple = ()
    warm_start: bool = True


_CACHE: dict[tuple, Any] = {}


def make_model(name: str, constants: tuple = ()):
    """The study's model: the registered model ``name`` with ``constants`` (``m``,
    ``rho0``, ``g`` as ``(name, value)`` pairs; default: its default constants)."""
    key = ("model", name, tuple(constants))
    if key not in _CACHE:
        _CACHE[key] = model_class(name)(**dict(constants))
    return _CACHE[key]


def pieces(model_name: str, config: str, width: int, compiled: bool, gain: float = 0.5,
           constants: tuple = ()) -> dict:
    """Per process cache of the three mapped Functions of a configuration and the Python
    deadbeat used for Newton failures (the controller's fallback)."""
    key = ("pieces", model_name, config, width, compiled, gain, tuple(constants))
    if key in _CACHE:
        return _CACHE[key]
    model = make_model(model_name, constants)
    predictor, db_map, adapt = CONFIGURATIONS[config]
    opts = dict(model.default_approx_options) if db_map == "approx" else {}
    db = Deadbeat(model, map=db_map, map_options=opts)
    plant_map = model.exact_map(steps=PLANT_STEPS, energy=False)  # X_next and status only
    X, u, p = ca.MX.sym("X", 2), ca.MX.sym("u", 3), ca.MX.sym("p", 2)
    out = plant_map(X=X, u=u, p=p)
    plant = ca.Function(f"{model_name}_plant{PLANT_STEPS}", [X, u, p], [out["X_next"], out["status"]],
                        ["X", "u", "p"], ["X_next", "status"])
    upd = update_function(model, predictor, gain=gain, adapt=adapt)
    res = {
        "model": model,
        "deadbeat": batch(db.warm_function(carry_jacobian=True), width, compiled),
        "plant": batch(plant, width, compiled),
        "update": batch(upd, width, compiled),
        "fallback": db,
    }
    _CACHE[key] = res
    return res


def _fallback_control(db, X, goal, p, previous=None, jacobian=None):
    """The controller's :meth:`~AdaptiveController.control` for one run (Newton on the VM,
    warm-started from ``previous`` (NaN: none), Ipopt fallback, closest reachable apex:
    :func:`~slipcas.control.simulation.outcome.deadbeat_step`).
    Returns ``(u, infeasible, failure, command, B)`` (``command``: NaN when there is none;
    ``B``: the exact deadbeat's Broyden matrix to carry, NaN when there is none)."""
    try:
        u, status, _, res = outcome.deadbeat_step(db, X, goal, p, previous, jacobian)
    except (ValueError, RuntimeError, ArithmeticError) as exc:  # InfeasibleGoal is a ValueError
        return None, False, outcome.controller_failure(exc), None, None
    command = np.full(db.n, np.nan) if res is None else res.command
    B = np.full((db.n, db.n), np.nan) if res is None or res.broyden_matrix is None else res.broyden_matrix
    return u, status == outcome.INFEASIBLE, None, command, B


class _Runs:
    """A chunk's runs: their inputs (columns: one per run) and the per-run results."""

    def __init__(self, task: ChunkTask):
        n_runs = len(task.index)
        params = np.asarray(task.params, dtype=float)
        self.n = n_runs
        self.goal = params[:, 0:2].T
        self.p_true = params[:, 2:4].T
        p_hat0 = self.p_true * params[:, 4:6].T
        # the controller's default box of each run's initial estimate (default_bounds, all runs at once)
        self.bounds = np.stack([default_bounds(p_hat0[:, r]).ravel(order="F") for r in range(n_runs)], axis=1) \
            if n_runs else np.zeros((4, 0))
        self.p_start = np.clip(p_hat0, self.bounds[0:2], self.bounds[2:4])
        # per run results (the final apex and estimate; the SSEs from them at the end)
        self.res = {k: np.full(n_runs, np.nan) for k in ("sse_a", "sse_k", "sse_d", "z", "ydot", "k_hat", "d_hat")}
        self.res.update({k: np.zeros(n_runs, dtype=int) for k in ("strides", "infeasible", "damped", "skipped",
                                                                  "warm")})
        self.status: list[str] = [""] * n_runs
        self.queue = 0

    def next(self) -> int:
        """The next run to start (-1: none left)."""
        if self.queue >= self.n:
            return -1
        self.queue += 1
        return self.queue - 1

    def columns(self, index) -> dict[str, np.ndarray | list]:
        """The per-run columns, with the SSEs (%) at the last completed stride (none: NaN)."""
        res = self.res
        done = res["strides"] > 0
        Xf = np.vstack([res["z"], res["ydot"]])[:, done]
        pf = np.vstack([res["k_hat"], res["d_hat"]])[:, done]
        res["sse_a"][done] = outcome.tracking_error(Xf.T, self.goal[:, done].T)
        res["sse_k"][done], res["sse_d"][done] = outcome.estimate_error(pf, self.p_true[:, done])
        out: dict[str, Any] = {"index": np.asarray(index), "status": self.status}
        out.update(res)
        return out


class _Lockstep:
    """``width`` slots running runs of a chunk in lock-step: per slot the run it holds
    (-1: none) and that run's apex, goal, truth, estimate, box and the deadbeat's unknowns
    and Broyden matrix of the previous strides; a slot whose run ends takes the next one."""

    def __init__(self, task: ChunkTask, P: dict, runs: _Runs):
        W = task.width
        self.task, self.P, self.runs, self.W = task, P, runs, W
        self.slot_run = np.full(W, -1)
        self.X = np.ones((2, W))
        self.G = np.ones((2, W))
        self.Pt = np.ones((2, W))
        self.Ph = np.ones((2, W))
        self.B = np.tile(np.array([[1.0], [0.0], [2.0], [1.0]]), (1, W))  # column-major 2x2 per column
        self.n_str = np.zeros(W, dtype=int)
        n_v = self.n_v = P["fallback"].n
        self.V = np.full((n_v, W), np.nan)  # the deadbeat's unknowns of each slot's previous stride ...
        self.V0 = np.full((n_v, W), np.nan)  # ... and of the one before (the warm start's extrapolation)
        self.Bv = np.full((n_v, n_v * W), np.nan)  # the exact deadbeat's Broyden matrix of each slot's previous stride
        self.factor = warm_factor(task.gain, CONFIGURATIONS[task.config][2])
        for s in range(W):
            self.load(s)

    def busy(self) -> bool:
        return bool(np.any(self.slot_run >= 0))

    def load(self, s: int) -> None:
        """Slot ``s`` takes the next run (none left: it idles)."""
        r = self.slot_run[s] = self.runs.next()
        if r < 0:
            return
        runs = self.runs
        self.X[:, s] = runs.goal[:, r]
        self.G[:, s] = runs.goal[:, r]
        self.Pt[:, s] = runs.p_true[:, r]
        self.Ph[:, s] = runs.p_start[:, r]
        self.B[:, s] = runs.bounds[:, r]
        self.V[:, s] = np.nan
        self.V0[:, s] = np.nan
        self.Bv[:, s * self.n_v:(s + 1) * self.n_v] = np.nan
        self.n_str[s] = 0

    def finish(self, s: int, why: str) -> None:
        """The run of slot ``s`` ends with the status ``why``; the slot takes the next run."""
        r = self.slot_run[s]
        res = self.runs.res
        self.runs.status[r] = why
        res["strides"][r] = self.n_str[s]
        res["z"][r], res["ydot"][r] = self.X[0, s], self.X[1, s]
        res["k_hat"][r], res["d_hat"][r] = self.Ph[0, s], self.Ph[1, s]
        self.load(s)

    def _end(self, live: np.ndarray, why: np.ndarray) -> np.ndarray:
        """End the live slots whose outcome ``why`` is not ``""``; the slots still live."""
        for s in np.nonzero(live & (why != ""))[0]:
            self.finish(int(s), str(why[s]))
        return live & (why == "")

    def stride(self) -> None:
        """One stride of every busy slot: control, plant, update, then steady state or the cap."""
        act = self.slot_run >= 0
        u, v_new, warm, B_new, why = self._control(act)
        live = self._end(act, why)  # (slots refilled by finish() keep their fresh state; not live below)
        live = self._end(live, outcome.check_control(u))
        uu = np.where(np.isfinite(u), u, 0.0)
        X_next, pl_status = self.P["plant"](self.X, uu, self.Pt)
        live = self._end(live, outcome.check_plant(X_next, pl_status))
        W = self.W
        p_new, _e, _J, upd_status = self.P["update"](self.X, uu, X_next, self.Ph, self.B.reshape(2, 2 * W, order="F"))[:4]
        idx = np.nonzero(live)[0]
        if len(idx):
            self._advance(idx, X_next, p_new, upd_status.ravel(), warm, v_new, B_new)

    def _control(self, act: np.ndarray):
        """The deadbeat's controls of every slot (Newton, warm-started), the Python fallback
        where Newton failed: ``(u, unknowns, warm, Broyden matrices, why)`` (``why``: a
        controller failure per slot, else ``""``)."""
        task, n_v = self.task, self.n_v
        guess = warm_guess(self.V, self.V0, self.factor) if task.warm_start else np.full_like(self.V, np.nan)
        B_in = self.Bv if task.warm_start else np.full_like(self.Bv, np.nan)
        u, v_new, db_status, warm, B_new = self.P["deadbeat"](self.X, self.G, self.Ph, guess, B_in)
        warm = warm.ravel()
        why = np.full(self.W, "", dtype=object)
        for s in np.nonzero(act & (db_status.ravel() != 0))[0]:
            cols = slice(s * n_v, (s + 1) * n_v)
            u_s, infeasible, failure, v_s, B_f = _fallback_control(
                self.P["fallback"], self.X[:, s], self.G[:, s], self.Ph[:, s],
                guess[:, s] if task.warm_start else None, B_in[:, cols] if task.warm_start else None)
            if failure is not None:
                why[s] = failure
                continue
            u[:, s], v_new[:, s], B_new[:, cols], warm[s] = u_s, v_s, B_f, 0
            self.runs.res["infeasible"][self.slot_run[s]] += int(infeasible)
        return u, v_new, warm, B_new, why

    def _advance(self, idx, X_next, p_new, upd_status, warm, v_new, B_new) -> None:
        """The slots ``idx`` completed the stride: count it, take its apex, estimate and
        unknowns, and end the runs at steady state or the stride cap."""
        task, res, n_v, W = self.task, self.runs.res, self.n_v, self.W
        runs = self.slot_run[idx]
        res["damped"][runs] += (upd_status[idx] == UpdateStatus.DAMPED)
        res["skipped"][runs] += (upd_status[idx] >= UpdateStatus.SKIP_MEASUREMENT)
        res["warm"][runs] += (warm[idx] == 1)
        steady = is_steady(self.X[:, idx], X_next[:, idx], self.Ph[:, idx], p_new[:, idx], task.tol,
                           task.estimate_tol)
        self.X[:, idx] = X_next[:, idx]
        self.Ph[:, idx] = p_new[:, idx]
        self.V0[:, idx] = np.where(np.isfinite(v_new[:, idx]), self.V[:, idx], np.nan)
        self.V[:, idx] = v_new[:, idx]
        # slot s: columns s n .. s n + n - 1
        self.Bv.reshape(n_v, W, n_v)[:, idx, :] = np.asarray(B_new).reshape(n_v, W, n_v)[:, idx, :]
        self.n_str[idx] += 1
        capped = self.n_str[idx] >= task.max_strides
        for j in np.nonzero(steady | capped)[0]:
            self.finish(idx[j], CONVERGED if steady[j] else STRIDE_CAP)


def run_chunk(task: ChunkTask) -> dict[str, np.ndarray | list]:
    """Run every run of ``task`` to steady state or the cap; return per-run columns.

    Returns
    -------
    dict
        ``index``, ``sse_a``, ``sse_k``, ``sse_d`` (%), ``strides``, ``status`` (list of
        str), ``z``, ``ydot`` (final apex), ``k_hat``, ``d_hat`` (final estimate),
        ``infeasible`` (strides that used the closest reachable apex), ``damped``
        (damped updates), ``skipped`` (skipped updates), ``warm`` (strides whose
        warm-started deadbeat was kept); SSEs are taken at the last completed stride (NaN
        without one).
    """
    P = pieces(task.model, task.config, task.width, task.compiled, task.gain, task.constants)
    runs = _Runs(task)
    slots = _Lockstep(task, P, runs)
    while slots.busy():
        slots.stride()
    return runs.columns(task.index)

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

from slipcas.control.simulation import outcome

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
    from slipcas.models.registry import model_class

    key = ("model", name, tuple(constants))
    if key not in _CACHE:
        _CACHE[key] = model_class(name)(**dict(constants))
    return _CACHE[key]


class _Call:
    """A Function mapped over ``width`` columns, compiled or VM, returning numpy arrays."""

    def __init__(self, f: ca.Function, width: int, compiled: bool):
        self.f = f.map(width)
        self.native = None
        if compiled:
            from slipcas.backends.compiled import NativeFunction

            self.native = NativeFunction(self.f)
        self.shapes = [self.f.size_out(i) for i in range(self.f.n_out())]

    def __call__(self, *args):
        if self.native is not None:
            outs = self.native(*args)
            return [np.asarray(o, dtype=float).reshape(s, order="F") for o, s in zip(outs, self.shapes)]
        return [np.asarray(o.full()) for o in self.f(*args)]


def pieces(model_name: str, config: str, width: int, compiled: bool, gain: float = 0.5,
           constants: tuple = ()) -> dict:
    """Per process cache of the three mapped Functions of a configuration and the Python
    deadbeat used for Newton failures (the controller's fallback)."""
    key = ("pieces", model_name, config, width, compiled, gain, tuple(constants))
    if key in _CACHE:
        return _CACHE[key]
    from slipcas.control.adaptive.controller import CONFIGURATIONS
    from slipcas.control.adaptive.update_law import update_function
    from slipcas.control.deadbeat.solver import Deadbeat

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
        "deadbeat": _Call(db.warm_function(carry_jacobian=True), width, compiled),
        "plant": _Call(plant, width, compiled),
        "update": _Call(upd, width, compiled),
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
    from slipcas.control.adaptive.controller import CONFIGURATIONS, warm_factor
    from slipcas.control.adaptive.update_law import UpdateStatus, default_bounds
    from slipcas.control.deadbeat.solver import warm_guess

    P = pieces(task.model, task.config, task.width, task.compiled, task.gain, task.constants)
    n_runs = len(task.index)
    W = task.width
    params = np.asarray(task.params, dtype=float)
    goal_all = params[:, 0:2].T
    ptrue_all = params[:, 2:4].T
    phat0_all = ptrue_all * params[:, 4:6].T
    # the controller's default box of each run's initial estimate (default_bounds, all runs at once)
    bounds_all = np.stack([default_bounds(phat0_all[:, r]).ravel(order="F") for r in range(n_runs)], axis=1) \
        if n_runs else np.zeros((4, 0))
    phat_start = np.clip(phat0_all, bounds_all[0:2], bounds_all[2:4])
    # per run results (the final apex and estimate; the SSEs from them at the end)
    res = {k: np.full(n_runs, np.nan) for k in ("sse_a", "sse_k", "sse_d", "z", "ydot", "k_hat", "d_hat")}
    res.update({k: np.zeros(n_runs, dtype=int) for k in ("strides", "infeasible", "damped", "skipped", "warm")})
    status: list[str] = [""] * n_runs
    # slot state
    slot_run = np.full(W, -1)
    X = np.ones((2, W))
    G = np.ones((2, W))
    Pt = np.ones((2, W))
    Ph = np.ones((2, W))
    B = np.tile(np.array([[1.0], [0.0], [2.0], [1.0]]), (1, W))  # column-major 2x2 per column
    n_str = np.zeros(W, dtype=int)
    n_v = P["fallback"].n
    V = np.full((n_v, W), np.nan)  # the deadbeat's unknowns of each slot's previous stride ...
    V0 = np.full((n_v, W), np.nan)  # ... and of the one before (the warm start's extrapolation)
    Bv = np.full((n_v, n_v * W), np.nan)  # the exact deadbeat's Broyden matrix of each slot's previous stride
    factor = warm_factor(task.gain, CONFIGURATIONS[task.config][2])
    queue = 0

    def load(s: int) -> None:
        nonlocal queue
        if queue >= n_runs:
            slot_run[s] = -1
            return
        r = queue
        queue += 1
        slot_run[s] = r
        X[:, s] = goal_all[:, r]
        G[:, s] = goal_all[:, r]
        Pt[:, s] = ptrue_all[:, r]
        Ph[:, s] = phat_start[:, r]
        B[:, s] = bounds_all[:, r]
        V[:, s] = np.nan
        V0[:, s] = np.nan
        Bv[:, s * n_v:(s + 1) * n_v] = np.nan
        n_str[s] = 0

    def finish(s: int, why: str) -> None:
        r = slot_run[s]
        status[r] = why
        res["strides"][r] = n_str[s]
        res["z"][r], res["ydot"][r] = X[0, s], X[1, s]
        res["k_hat"][r], res["d_hat"][r] = Ph[0, s], Ph[1, s]
        load(s)

    for s in range(W):
        load(s)
    while np.any(slot_run >= 0):
        act = slot_run >= 0
        guess = warm_guess(V, V0, factor) if task.warm_start else np.full_like(V, np.nan)
        B_in = Bv if task.warm_start else np.full_like(Bv, np.nan)
        u, v_new, db_status, warm, B_new = P["deadbeat"](X, G, Ph, guess, B_in)
        db_status = db_status.ravel()
        warm = warm.ravel()
        ended = np.zeros(W, dtype=bool)
        for s in np.nonzero(act & (db_status != 0))[0]:
            prev = guess[:, s] if task.warm_start else None
            cols = slice(s * n_v, (s + 1) * n_v)
            B_s = B_in[:, cols] if task.warm_start else None
            u_s, infeasible, failure, v_s, B_f = _fallback_control(P["fallback"], X[:, s], G[:, s], Ph[:, s], prev,
                                                                   B_s)
            if failure is not None:
                ended[s] = True
                finish(s, failure)
                continue
            u[:, s] = u_s
            v_new[:, s] = v_s
            B_new[:, cols] = B_f
            warm[s] = 0
            res["infeasible"][slot_run[s]] += int(infeasible)
        # (slots refilled by finish() above keep their fresh state; they are skipped below)
        live = act & ~ended
        bad_u = ~np.all(np.isfinite(u), axis=0)
        for s in np.nonzero(live & bad_u)[0]:
            ended[s] = True
            finish(s, outcome.NON_FINITE_CONTROL)
        live = act & ~ended
        uu = np.where(np.isfinite(u), u, 0.0)
        X_next, pl_status = P["plant"](X, uu, Pt)
        pl_status = pl_status.ravel()
        fell = live & ((pl_status != 0) | ~outcome.apex_usable(X_next))
        for s in np.nonzero(fell)[0]:
            st = int(pl_status[s])
            finish(s, outcome.fall_from_status(st) if st != 0 else str(outcome.check_apex(X_next[:, s])[0]))
        live = live & ~fell
        p_new, _e, _J, upd_status = P["update"](X, uu, X_next, Ph, B.reshape(2, 2 * W, order="F"))[:4]
        upd_status = upd_status.ravel()
        idx = np.nonzero(live)[0]
        if len(idx) == 0:
            continue
        runs = slot_run[idx]
        res["damped"][runs] += (upd_status[idx] == UpdateStatus.DAMPED)
        res["skipped"][runs] += (upd_status[idx] >= UpdateStatus.SKIP_MEASUREMENT)
        res["warm"][runs] += (warm[idx] == 1)
        steady = is_steady(X[:, idx], X_next[:, idx], Ph[:, idx], p_new[:, idx], task.tol, task.estimate_tol)
        X[:, idx] = X_next[:, idx]
        Ph[:, idx] = p_new[:, idx]
        V0[:, idx] = np.where(np.isfinite(v_new[:, idx]), V[:, idx], np.nan)
        V[:, idx] = v_new[:, idx]
        Bv.reshape(n_v, W, n_v)[:, idx, :] = np.asarray(B_new).reshape(n_v, W, n_v)[:, idx, :]  # slot s: columns s n .. s n + n - 1
        n_str[idx] += 1
        capped = n_str[idx] >= task.max_strides
        for j in np.nonzero(steady | capped)[0]:
            finish(idx[j], CONVERGED if steady[j] else STRIDE_CAP)
    # SSEs at the last completed stride (none: NaN), from each run's final apex and estimate
    done = res["strides"] > 0
    Xf, pf = np.vstack([res["z"], res["ydot"]])[:, done], np.vstack([res["k_hat"], res["d_hat"]])[:, done]
    res["sse_a"][done] = 100 * np.linalg.norm(Xf - goal_all[:, done], axis=0) / np.linalg.norm(goal_all[:, done], axis=0)
    res["sse_k"][done], res["sse_d"][done] = 100 * np.abs(pf - ptrue_all[:, done]) / np.abs(ptrue_all[:, done])
    out: dict[str, Any] = {"index": np.asarray(task.index), "status": status}
    out.update(res)
    return out

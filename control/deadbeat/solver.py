"""Deadbeat control by inverting a return map (thesis eq. 3.1, 3.9, 3.18).

``Deadbeat(model, map="approx" | "exact")`` finds the control ``u`` with
``map(X, u, p) = X_goal`` for one stride:

* **Slip** — unknowns ``theta_td`` and one signed leg command ``s`` (m), see
  :mod:`slipcas.control.deadbeat.energy`: ``s >= 0`` shortens the touchdown length
  (inject energy), ``s < 0`` latches the leg shorter than the force-liftoff length of
  the same map (remove energy). One of ``rho_td``, ``rho_lo`` is always ``rho0``; the
  branch is the sign of ``s`` at the solution, and the map is continuous in ``s``
  through 0, so there is no switching to chatter.
* **TdSlip** — unknowns ``theta_td``, ``tau0``, ``t_f`` with the third equation
  ``t_f = t_lo`` (the torque ramp ends at liftoff), all solved together.

The square system is a CasADi ``fast_newton`` rootfinder, seeded by the energy balance
((3.10)-(3.12), (3.19)-(3.22)) at the symmetric-stride angle; it can be code-generated
(:meth:`Deadbeat.function`). On the exact map the solve first takes Broyden steps from
the AAS deadbeat's solution (no Jacobian of the exact map; Newton from the best step when
they do not converge) and starts from the energy seed only when that fails; a warm start
(:meth:`Deadbeat.warm_function`) takes them from the previous stride's unknowns. When
Newton fails or the solution breaks the :class:`DeadbeatLimits`, a small Ipopt NLP
minimises the apex error subject to the limits, then Newton polishes its solution; if
the goal is still not reached to tolerance, :class:`InfeasibleGoal` is raised with the closest reachable apex.

This module is the numeric front end; the solve itself is :mod:`~slipcas.control.deadbeat.graph`
(``Deadbeat.graph``), the fallback :mod:`~slipcas.control.deadbeat.fallback`.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from slipcas.arguments import ArrayLike, check_parameters
from slipcas.backends.evaluation import evaluator
from slipcas.control.deadbeat.equations import SEED_ANGLE_MIN, DeadbeatEquations
from slipcas.control.deadbeat.fallback import NLP_COST_SCALE, IpoptFallback, newton_iterations
from slipcas.control.deadbeat.graph import (
    BROYDEN_SCALE_MIN,
    BROYDEN_STEPS,
    LIMIT_SLACK,
    NEWTON_ABSTOL,
    NEWTON_MAX_ITER,
    NEWTON_STEP_TOL,
    POLISH_ABSTOL,
    T_TOLERANCE,
    TOLERANCE,
    TRACE_SLOT,
    DeadbeatGraph,
    broyden_weights,
    deadbeat_graph,
)
from slipcas.control.deadbeat.limits import DeadbeatLimits
from slipcas.control.deadbeat.status import DeadbeatStatus, InfeasibleGoal
from slipcas.models.base import HopperModel, as_vector
from slipcas.precision import tolerances
from slipcas.vocabulary import check_compiled, check_kind, renamed_argument

__all__ = ["Deadbeat", "DeadbeatLimits", "DeadbeatResult", "DeadbeatStatus", "InfeasibleGoal", "warm_guess",
           "BROYDEN_SCALE_MIN", "BROYDEN_STEPS", "LIMIT_SLACK", "NEWTON_ABSTOL", "NEWTON_MAX_ITER",
           "NEWTON_STEP_TOL", "NLP_COST_SCALE", "POLISH_ABSTOL", "SEED_ANGLE_MIN", "T_TOLERANCE", "TOLERANCE",
           "broyden_weights"]


@dataclass
class DeadbeatResult:
    """Outcome of :meth:`Deadbeat.solve` (SI units).

    The iteration counts are those of the inverted map in every solve of the call (a
    failed warm start, on the exact map the solve from the AAS deadbeat's solution, the
    seeded solve, the fallback's Newton polish; not the AAS deadbeat's own Newton that
    gives the exact map's start, nor Ipopt's iterations), and None when the compiled path
    ran (it does not report them).

    Attributes
    ----------
    u : numpy.ndarray (3,)
        The control (see ``model.control_names``).
    X_reached : numpy.ndarray (2,)
        The chosen map's next apex under ``u``.
    residual : float
        ``|X_reached - X_goal| / |X_goal|``.
    method : str
        ``"newton"`` (the code-generatable solve) or ``"nlp"`` (Ipopt fallback, then
        Newton polish).
    branch : str
        ``"inject"`` or ``"remove"``: SLIP, the sign of the leg command (``rho_td <
        rho0`` or ``rho_lo < L_f``); TD-SLIP, the sign of ``tau0``.
    iterations : int or None
        Linear solves: ``newton_iterations + broyden_iterations``.
    command : numpy.ndarray
        The unknowns solved for: SLIP ``[theta_td, s]``, TD-SLIP ``[theta_td, tau0, t_f]``
        (pass it as ``previous`` of the next stride's :meth:`Deadbeat.solve` to warm-start).
    warm : bool
        The solve started from ``previous`` (the warm start) and was kept; False when it
        started from the energy seed (or, exact map, the AAS deadbeat's solution).
    newton_iterations : int or None
        Newton (``fast_newton``) steps.
    jacobians : int or None
        Jacobian evaluations of the inverted map (the costly part of a Newton step: one
        per step and one more per Newton solve; Broyden steps need none).
    broyden_matrix : numpy.ndarray (n, n) or None
        Exact map, solved by Broyden steps (the warm start, or the cold solve from the AAS
        deadbeat's solution): the Broyden matrix at the end of its steps (an estimate of
        the residual's Jacobian at ``command``). Pass it as ``jacobian`` of the next
        stride's :meth:`Deadbeat.solve` with ``previous=command``: its steps then start
        from it instead of the AAS map's Jacobian. None otherwise (Newton's solves).
    broyden_iterations : int or None
        Broyden steps (exact map; 0 on the AAS map).
    """

    u: np.ndarray
    X_reached: np.ndarray
    residual: float
    method: str
    branch: str
    iterations: int | None
    command: np.ndarray
    warm: bool = False
    newton_iterations: int | None = None
    jacobians: int | None = None
    broyden_matrix: np.ndarray | None = None
    broyden_iterations: int | None = None


@dataclass(frozen=True)
class _Counts:
    """Iteration counts of one call (None on the compiled path)."""

    newton: int | None = 0
    broyden: int | None = 0
    jacobians: int | None = 0

    def __add__(self, other: "_Counts") -> "_Counts":
        def add(a, b):
            return None if a is None or b is None else a + b

        return _Counts(add(self.newton, other.newton), add(self.broyden, other.broyden),
                       add(self.jacobians, other.jacobians))


_UNKNOWN = _Counts(None, None, None)


class Deadbeat:
    """One-stride deadbeat controller of ``model`` by inverting one of its maps.

    Parameters
    ----------
    model : HopperModel
        A :class:`~slipcas.Slip` or :class:`~slipcas.TdSlip`.
    map : {"approx", "exact"}
        Invert ``model.approx_map(**map_options)`` or ``model.exact_map(**map_options)``.
    limits : DeadbeatLimits, optional
        Actuator limits (defaults per model, see :class:`DeadbeatLimits`).
    compiled : True, False or "auto"
        Evaluate the Newton solve through C code (:func:`slipcas.backends.evaluator`,
        compiled once and cached on disk) instead of the CasADi VM. Default False;
        ``"auto"``: C for the AAS map, and for the exact map when it is already in the
        disk cache (:func:`slipcas.backends.compiled.auto_choice`).
    fallback : bool
        Run the Ipopt fallback when Newton fails (default True); without it a failed
        Newton raises :class:`InfeasibleGoal` at once (used for fast table builds).
    map_options : dict, optional
        Options of the map (AAS options, or ``steps`` for the exact map; see
        :meth:`HopperModel.map_options`).
    **options
        Deprecated spelling of ``map_options`` (one release, with a ``DeprecationWarning``).

    Examples
    --------
    >>> from slipcas import Slip
    >>> from slipcas.control import Deadbeat
    >>> db = Deadbeat(Slip(), map="approx")
    >>> u = db([1.5, 2.0], [1.55, 2.1], [1200.0, 8.0])   # doctest: +SKIP
    """

    def __init__(self, model: HopperModel, map: str = "approx", limits: DeadbeatLimits | None = None,
                 compiled: bool | str = False, fallback: bool = True, map_options: dict | None = None,
                 **options: Any):
        check_kind(map, "map")
        check_compiled(compiled)
        if options:
            renamed_argument("Deadbeat", "**options", "map_options")
            map_options = {**(map_options or {}), **options}
        map_options = dict(map_options or {})
        if not isinstance(model, HopperModel):
            raise ValueError(f"model must be a HopperModel (e.g. Slip or TdSlip), got {model!r}")
        if limits is not None and not isinstance(limits, DeadbeatLimits):
            raise ValueError(f"limits must be a DeadbeatLimits, got {limits!r}")
        self.model = model
        self.map_kind = map
        self.map_options = dict(map_options)
        self.limits = (limits or DeadbeatLimits()).resolved(model)
        #: the tolerances of the arithmetic the solve is built for (map option ``precision``)
        self.tolerances = tolerances(self.map_options.get("precision", "double"))
        self.tol = self.tolerances.deadbeat_tolerance[map]
        #: the deadbeat equations (residual, limit margins, seed) of the chosen map
        self.equations = DeadbeatEquations(model, map, self.map_options, self.limits, self.tolerances)
        self.map_fn = self.equations.map_fn
        self.compiled = compiled
        self.fallback = bool(fallback)
        self.n = self.equations.n
        self._native = None
        #: the named CasADi Functions of the solve (built once per model, map, options, limits)
        self.graph: DeadbeatGraph = deadbeat_graph(self.equations)
        self._nlp = IpoptFallback(self.equations, self.graph)

    def __reduce__(self):
        """Pickled as its arguments: the unpickled copy builds (or finds in its model's cache)
        the same graph."""
        return (_rebuild, (self.model, dict(map=self.map_kind, limits=self.limits, compiled=self.compiled,
                                            fallback=self.fallback, map_options=self.map_options)))

    # ------------------------------------------------------------------ Functions
    def latch_edge(self) -> ca.Function:
        """Models with a latch (``model.has_latch``, e.g. SLIP) only: ``(X, theta, p) -> L_f``
        (m), the force-liftoff leg length of the chosen map with the latch unused; a latch
        ``rho_lo >= L_f`` changes nothing."""
        if self.graph.latch_edge is None:
            raise ValueError("latch_edge is defined for the SLIP model only (models with a latch)")
        return self.graph.latch_edge

    def function(self) -> ca.Function:
        """The code-generatable deadbeat solve ``(X, X_goal, p) -> (u, status)``.

        ``status`` is a :class:`DeadbeatStatus` (0 when the goal is reached to
        tolerance within the limits); on failure ``u`` is whatever Newton stopped at
        and must not be used. No Ipopt fallback inside (it is not code-generatable).
        """
        return self.graph.function

    def warm_function(self, carry_jacobian: bool = False) -> ca.Function:
        """The code-generatable warm-started solve ``(X, X_goal, p, v_prev) -> (u, v, status,
        warm)``; with ``carry_jacobian`` ``(X, X_goal, p, v_prev, B_prev) -> (u, v, status,
        warm, B)``, where ``B`` is the exact map's Broyden matrix at the end of the warm
        start's steps (NaN when the warm start was not kept, and always for the AAS map)
        and the next call's ``B_prev`` (see :attr:`DeadbeatResult.broyden_matrix`).

        ``v_prev`` holds the previous stride's unknowns (``v`` of the previous call; SLIP
        ``[theta_td, s]``, TD-SLIP ``[theta_td, tau0, t_f]``): Newton starts there, and from
        the seeded solve (as :meth:`function`; on the exact map, first from the AAS
        deadbeat's solution) when ``v_prev`` has a non-finite entry or
        the warm-started solve fails any check. ``warm`` is 1 when the warm-started
        solve was kept. ``u`` and ``status`` are as for :meth:`function`; pass ``v`` as
        the next call's ``v_prev`` (NaN on the first stride).
        """
        if not isinstance(carry_jacobian, bool):
            raise ValueError(f"carry_jacobian must be True or False, got {carry_jacobian!r}")
        return self.graph.warm_function_carry if carry_jacobian else self.graph.warm_function

    def batch(self, n: int, parallel: str = "serial") -> ca.Function:
        """The cold solve (``graph.solve``) mapped over ``n`` columns (for tables): inputs
        ``X``, ``X_goal``, ``p`` as (2, n) matrices; outputs (by name, see
        :data:`~slipcas.control.deadbeat.graph.SOLVE_OUTPUTS`) ``v0``, ``v``, ``u``,
        ``X_next``, ``err``, ``t_err``, ``min_margin``, ``map_status``, ``status`` rows."""
        return self.graph.solve.map(n, parallel)

    # ------------------------------------------------------------------ numeric
    def _check(self, X, X_goal, p):
        X = as_vector("X", X, 2, ("z", "ydot"))
        X_goal = as_vector("X_goal", X_goal, 2, ("z", "ydot"))
        p = as_vector("p", p, 2, ("k", "d"))
        if X[0] <= 0:
            raise ValueError(f"X[z] (apex height, m) must be positive, got {X[0]}")
        if X_goal[0] <= 0:
            raise ValueError(f"X_goal[z] (goal apex height, m) must be positive, got {X_goal[0]}")
        check_parameters(p[0], p[1])
        return X, X_goal, p

    def _compiled_solve(self):
        """The evaluator of ``graph.warm_carry`` when ``compiled`` asks for compiled C
        (:func:`slipcas.backends.evaluator`; built on first use; one library serves warm
        and cold solves: the warm Function runs the seeded solve for a NaN previous), else
        None: the CasADi VM runs ``graph.traced``, which also records the iteration counts."""
        if self._native is None and self.compiled is not False:
            ev = evaluator(self.graph.warm_carry, self.compiled, cheap=self.map_kind == "approx")
            if ev.compiled:
                self._native = ev
            else:
                self.compiled = False
        return self._native

    def _evaluate(self, X, X_goal, p, previous, jacobian) -> tuple[dict, _Counts]:
        """The graph's whole solve (warm start when ``previous`` is given, else cold): its
        outputs by name as float arrays, and the iteration counts."""
        n = self.n
        prev = np.full(n, np.nan) if previous is None else previous
        B = np.full((n, n), np.nan) if previous is None or jacobian is None else jacobian
        native = self._compiled_solve()
        if native is not None:
            vals = native(X, X_goal, p, prev, B)
            out: dict[str, np.ndarray] = {k: np.atleast_1d(np.asarray(v, dtype=float)).ravel()
                                          for k, v in vals.as_dict().items()}
            out["B"] = out["B"].reshape(n, n, order="F")
            return out, _UNKNOWN
        out = self.graph.unpack(self.graph.traced(X, X_goal, p, prev, B).full())
        B_out = out.pop("B")
        out = {k: val.ravel() for k, val in out.items()}
        out["B"] = B_out
        return out, self._trace_counts(out.pop("trace"), X, X_goal, p)

    def _trace_counts(self, trace: np.ndarray, X, X_goal, p) -> _Counts:
        """The counts of the attempts recorded in ``trace`` (see ``DeadbeatGraph.traced``):
        the Broyden steps as recorded, Newton's steps by its rootfinder from the recorded
        start (the same Function from the same start: the same steps)."""
        counts = _Counts()
        par = np.concatenate([X, X_goal, p])
        rf = self.graph.newton
        k = len(TRACE_SLOT)
        for slot in trace.reshape(-1, k + self.n):
            ran, steps, start = slot[0], slot[1], slot[k:]
            newton = None if ran else 0
            if ran:
                rf(start, par)
                newton = newton_iterations(rf)
            jac = 0 if not ran else (None if newton is None else newton + 1)
            counts = counts + _Counts(newton, int(steps), jac)
        return counts

    def solve(self, X: ArrayLike, X_goal: ArrayLike, p: ArrayLike, previous: ArrayLike | None = None,
              jacobian: np.ndarray | None = None) -> DeadbeatResult:
        """The deadbeat control and how it was found.

        Parameters
        ----------
        X : array (2,)
            Current apex ``[z, ydot]`` (m, m/s).
        X_goal : array (2,)
            Goal apex ``[z*, ydot*]`` (m, m/s).
        p : array (2,)
            ``[k, d]`` (N/m, N s/m).
        previous : array (n,), optional
            The unknowns of the previous stride (:attr:`DeadbeatResult.command`): Newton
            starts there (the warm start) and, only if that solve fails any check, from
            the energy seed as without it. None or any non-finite entry: the seed.
        jacobian : array (n, n), optional
            Exact map: the previous stride's :attr:`DeadbeatResult.broyden_matrix`, where
            the warm start's Broyden steps start (None or non-finite: the AAS map's
            Jacobian at ``previous``). Ignored without ``previous`` and by the AAS map.

        Raises
        ------
        ValueError
            Bad inputs (naming the argument).
        InfeasibleGoal
            The goal cannot be reached to tolerance within the limits.
        """
        X, X_goal, p = self._check(X, X_goal, p)
        out, counts = self._evaluate(X, X_goal, p, self._previous(previous), self._jacobian_estimate(jacobian))
        if int(out["status"][0]) == 0:
            return self._result(out, "newton", counts, warm=bool(out["warm"][0]))
        newton_reason = DeadbeatStatus(int(out["status"][0])).name
        if not self.fallback:
            raise InfeasibleGoal(f"Newton failed ({newton_reason}), fallback disabled", X_goal)
        return self.fallback_solve(X, X_goal, p, out["v0"], newton_reason, _spent=counts)

    def fallback_solve(self, X: ArrayLike, X_goal: ArrayLike, p: ArrayLike, start: ArrayLike, reason: str = "",
                       _spent: "_Counts | None" = None) -> DeadbeatResult:
        """The Ipopt fallback (:class:`~slipcas.control.deadbeat.fallback.IpoptFallback`)
        from ``start`` (the unknowns the failed solve started from, ``v0`` of
        :meth:`batch`), then Newton from its optimum: a result with ``method="nlp"``.

        Parameters
        ----------
        X, X_goal, p : array (2,)
            As for :meth:`solve` (checked the same way).
        start : array (n,)
            Start of the NLP (non-finite entries are replaced by 0, then clipped to the
            limits).
        reason : str
            Why the code-generatable solve failed (a :class:`DeadbeatStatus` name), for
            the message of :class:`InfeasibleGoal`.

        Raises
        ------
        InfeasibleGoal
            Not reachable within the limits (with the NLP's closest apex when it has one).
        """
        X, X_goal, p = self._check(X, X_goal, p)
        start = np.asarray(start, dtype=float).reshape(-1)
        if start.size != self.n:
            raise ValueError(f"start must be {self.n} numbers (the unknowns {list(self.model.deadbeat_unknowns)}), "
                             f"got {start.size}")
        out = self._nlp.solve(X, X_goal, p, start, reason)
        jac = out["jacobians"]
        counts = _Counts(out["newton_iterations"], 0, jac) + (_spent or _Counts())
        return self._result(out, "nlp", counts)

    def _jacobian_estimate(self, jacobian) -> np.ndarray | None:
        """``jacobian`` as an (n, n) float matrix, or None (start from the AAS Jacobian)."""
        if jacobian is None:
            return None
        n = self.n
        try:
            B = np.asarray(jacobian, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"jacobian must be a {n} x {n} matrix (a DeadbeatResult.broyden_matrix), "
                             f"got {jacobian!r}") from None
        if B.shape != (n, n):
            raise ValueError(f"jacobian must be a {n} x {n} matrix (a DeadbeatResult.broyden_matrix), "
                             f"got shape {B.shape}")
        return B if np.all(np.isfinite(B)) else None

    def _previous(self, previous) -> np.ndarray | None:
        """``previous`` as a float vector of the unknowns, or None (no warm start)."""
        if previous is None:
            return None
        try:
            v = np.asarray(previous, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ValueError(f"previous must be {self.n} numbers (the unknowns "
                             f"{list(self.model.deadbeat_unknowns)}), got {previous!r}") from None
        if v.size != self.n:
            raise ValueError(f"previous must be {self.n} numbers (the unknowns "
                             f"{list(self.model.deadbeat_unknowns)}), got {v.size}")
        return v if np.all(np.isfinite(v)) else None

    def __call__(self, X: ArrayLike, X_goal: ArrayLike, p: ArrayLike, previous: ArrayLike | None = None) -> np.ndarray:
        """The deadbeat control ``u`` (3,) for one stride from ``X`` to ``X_goal``
        (see :meth:`solve`)."""
        return self.solve(X, X_goal, p, previous).u

    def _result(self, out: dict, method: str, counts: _Counts, warm: bool = False) -> DeadbeatResult:
        v = out["v"].copy()
        B = out.get("B")
        B = None if B is None or not np.all(np.isfinite(B)) else np.array(B, dtype=float)
        total = None if counts.newton is None or counts.broyden is None else counts.newton + counts.broyden
        return DeadbeatResult(u=out["u"].copy(), X_reached=out["X_next"].copy(), residual=float(out["err"][0]),
                              method=method, branch="inject" if v[1] >= 0 else "remove", iterations=total,
                              command=v, warm=warm, newton_iterations=counts.newton, jacobians=counts.jacobians,
                              broyden_matrix=B, broyden_iterations=counts.broyden)


def _rebuild(model, kwargs: dict) -> Deadbeat:
    return Deadbeat(model, **kwargs)


def warm_guess(last, before=None, factor: float = 0.0) -> np.ndarray:
    """The warm start of the next deadbeat solve from the unknowns of the last two strides
    (vectorised over columns: ``(n,)`` or ``(n, W)``).

    ``last + factor (last - before)``: with the adaptive update (3.8) of gain ``K_e`` the
    estimate, and with it the solution, approaches its limit geometrically by about
    ``1 - K_e`` per stride, so ``factor = 1 - K_e`` extrapolates that sequence (about a
    fifth fewer Newton iterations than starting at ``last``); ``factor = 0`` (a fixed
    estimate) starts at ``last``. Where ``before`` is not finite (one stride so far):
    ``last``; where ``last`` is not finite: NaN (no warm start: the seed).
    """
    last = np.asarray(last, dtype=float)
    if before is None or factor == 0.0:
        return last.copy()
    before = np.asarray(before, dtype=float)
    step = last - before
    ok = np.all(np.isfinite(step), axis=0)
    return np.where(ok, last + factor * np.where(ok, step, 0.0), last)

"""A public return map object: the apex-to-apex map of a model with its fast derivatives.

``model.map(kind="exact" | "approx", **options)`` returns a :class:`ReturnMap`, one object
per (model, kind, options, evaluation choice), cached on the model; the choice is the
package's ``compiled=True | False | "auto"`` (``model.map`` still spells it
``backend="c" | "vm"``).
It gathers what was assembled by hand in several places:

- :attr:`ReturnMap.function` -- the map's ``casadi.Function`` (``model.exact_map()`` or
  ``model.approx_map()``, unchanged);
- :meth:`ReturnMap.step` -- one numeric stride, raising the :class:`~slipcas.StepError`
  of a stride that cannot complete, as :meth:`~slipcas.models.base.HopperModel.step` does;
  :meth:`ReturnMap.try_step` -- the same stride as ``(X_next, status)``, never raising;
- :meth:`ReturnMap.jacobian` -- a Function ``(X, u, p) -> (X_next, J_X, J_u, J_p, valid,
  status)`` with only the requested blocks, built on the *inlined* map (the derivative
  reuses the nominal values instead of evaluating the map's event times a second time,
  :mod:`slipcas.backends.inline`), compiled to C when ``compiled``;
- :meth:`ReturnMap.batch` -- the map over ``n`` columns (``casadi.Function.map``),
  compiled, optionally threaded.

Numeric calls go through :func:`slipcas.backends.evaluator` (compiled C from the one disk
cache of :mod:`slipcas.backends.compiled`, or the CasADi VM).

Every object here is thread-safe: the derived Functions are built once under a lock and
compiled evaluation keeps per-thread work arrays.
"""
from __future__ import annotations

import threading
from typing import Any, Callable, Sequence

import casadi as ca
import numpy as np

from slipcas.arguments import ArrayLike
from slipcas.backends.compiled import compile_function
from slipcas.backends.evaluation import Evaluator, evaluator
from slipcas.backends.evaluation import batch as column_batch
from slipcas.backends.inline import inline_call
from slipcas.errors import ArgumentError, Status, error_for_status
from slipcas.vocabulary import Compiled, check_compiled, warn_deprecated

#: the exact map's Jacobians of up to this many columns (all: 7) come from its forward
#: tangents (:meth:`~slipcas.models.base.HopperModel.exact_tangent`): exact for the
#: discretised map, where CasADi's AD takes the event rootfinders' derivative (the events'
#: time rates, :mod:`slipcas.maps.exact`) and agrees to the RK8 step's error only; about half
#: the cost of AD for J_p (2 columns), about as cheap for all 7
TANGENT_DIRECTIONS = 7
#: the blocks :meth:`ReturnMap.jacobian` can return, by input name
BLOCKS = ("X", "u", "p")
#: columns of each block (the inputs' sizes)
BLOCK_SIZES = {"X": 2, "u": 3, "p": 2}
#: the former spelling of ``compiled``: ``backend="c"`` is ``compiled=True``, ``"vm"`` is ``False``
BACKENDS = ("vm", "c")
KINDS = ("exact", "approx")


def check_wrt(wrt: Any) -> tuple[str, ...]:
    """``wrt`` as a tuple of distinct input names from :data:`BLOCKS` (in that order), or
    :class:`~slipcas.ArgumentError`."""
    if isinstance(wrt, str):
        wrt = (wrt,)
    try:
        names = tuple(wrt)
    except TypeError:
        raise ArgumentError(f"wrt must be a sequence of 'X', 'u', 'p', got {wrt!r}") from None
    if not names:
        raise ArgumentError("wrt must name at least one of 'X', 'u', 'p', got an empty sequence")
    bad = [w for w in names if w not in BLOCKS]
    if bad:
        raise ArgumentError(f"wrt must name inputs among 'X', 'u', 'p', got {bad!r}")
    if len(set(names)) != len(names):
        raise ArgumentError(f"wrt names an input twice: {names!r}")
    return tuple(b for b in BLOCKS if b in names)


_REBUILT: dict[tuple, "ReturnMap"] = {}


def as_compiled(value: Any) -> Compiled:
    """``compiled`` from ``True``, ``False``, ``"auto"`` or the former spelling ``"c"`` /
    ``"vm"`` (what :meth:`~slipcas.models.base.HopperModel.map` passes as ``backend``)."""
    if isinstance(value, str) and value in BACKENDS:
        return value == "c"
    return check_compiled(value)


def _rebuild(model, kind: str, compiled: Any, options: dict) -> "ReturnMap":
    """The unpickled map: one per process and recipe (a task sent many times reuses it)."""
    import pickle

    compiled = as_compiled(compiled)
    key = (pickle.dumps(model), kind, compiled, tuple(sorted(options.items())))
    if key not in _REBUILT:
        _REBUILT[key] = model.map(kind, compiled=compiled, **options)
    return _REBUILT[key]


class ReturnMap:
    """The apex-to-apex return map of one model, one kind, one set of options and one
    evaluation choice. Build it with :meth:`slipcas.models.base.HopperModel.map`, not directly.

    Parameters
    ----------
    model : HopperModel
        The model (constants ``m`` (kg), ``rho0`` (m), ``g`` (m/s^2) built in).
    kind : {"exact", "approx"}
        The exact map (ESM) or the approximate analytic map (AAS).
    compiled : True, False or "auto"
        Evaluate as C compiled by the system compiler (cached on disk,
        :mod:`slipcas.backends.compiled`), with CasADi's virtual machine, or as
        :func:`slipcas.backends.evaluator` decides (``"auto"``: the AAS map compiled, the
        exact map compiled if it is in the cache; decided once per derived Function). The
        former spelling ``"c"`` / ``"vm"`` is accepted.
    options : dict
        The map's options, complete (:meth:`~slipcas.models.base.HopperModel.map_options`).

    Attributes
    ----------
    model, kind, compiled, options
        As given (``compiled`` as True, False or "auto").
    """

    # (model: a HopperModel; Any here, as the models' layer sits above the maps')
    def __init__(self, model: Any, kind: str, compiled: bool | str, options: dict[str, Any]):
        self.model = model
        self.kind = kind
        self.compiled = as_compiled(compiled)
        self.options = dict(options)
        self._lock = threading.RLock()
        self._built: dict[tuple, Any] = {}
        self._fast: dict[Any, tuple] = {}  # wrt as given -> jacobian_eval's entry (see _jacobian_entry)

    @property
    def backend(self) -> str:
        """The former spelling of :attr:`compiled`: ``"c"`` (True), ``"vm"`` (False) or ``"auto"``."""
        return "auto" if self.compiled == "auto" else ("c" if self.compiled else "vm")

    def __reduce__(self):
        """Pickled as its recipe (model, kind, compiled, options): a worker process rebuilds
        it through its own ``model.map`` cache (compiled pieces from its disk cache)."""
        return (_rebuild, (self.model, self.kind, self.compiled, self.options))

    def __repr__(self) -> str:
        opts = ", ".join(f"{k}={v!r}" for k, v in sorted(self.options.items()))
        return f"ReturnMap({self.model!r}, kind={self.kind!r}, compiled={self.compiled!r}{', ' if opts else ''}{opts})"

    # ------------------------------------------------------------------ construction
    def _once(self, key: tuple, builder: Callable[[], Any]) -> Any:
        with self._lock:
            if key not in self._built:
                self._built[key] = builder()
            return self._built[key]

    def _name(self, what: str) -> str:
        tag = "_".join(f"{k}{int(v) if isinstance(v, bool) else v}" for k, v in sorted(self.options.items())
                       if not isinstance(v, str))
        tag += "".join(f"_{v}" for k, v in sorted(self.options.items()) if isinstance(v, str))
        return f"{self.model.name}_{self.kind}_{what}{'_' + tag if tag else ''}".replace(".", "p").replace("-", "m")

    @property
    def function(self) -> ca.Function:
        """The map's ``casadi.Function``: inputs ``X`` (2), ``u`` (3), ``p`` (2); outputs
        ``X_next`` (2), the event times, the stance states, ``valid`` (1/0) and ``status``
        (:class:`~slipcas.Status`). The same object as ``model.exact_map()`` /
        ``model.approx_map()`` with these options."""
        m = self.model
        return m.exact_map(**self.options) if self.kind == "exact" else m.approx_map(**self.options)

    def _symbols(self):
        S = ca.SX if self.kind == "approx" else ca.MX
        return S.sym("X", 2), S.sym("u", 3), S.sym("p", 2)

    @property
    def _lean_function(self) -> ca.Function:
        """The map without what ``X_next``, ``valid`` and ``status`` do not need: the exact
        map without its energy integrals (same values to the last bit, cheaper;
        ``energy=False`` of :meth:`~slipcas.models.base.HopperModel.exact_map`)."""
        m = self.model
        return m.exact_map(**self.options, energy=False) if self.kind == "exact" else self.function

    def _outputs(self, X, u, p) -> dict:
        f = self._lean_function
        return dict(zip(f.name_out(), inline_call(f, [X, u, p])))

    def _evaluator(self, key: tuple, f: ca.Function) -> Evaluator:
        """``f``'s :func:`~slipcas.backends.evaluator` for :attr:`compiled`, decided once
        (the AAS map counts as cheap to compile)."""
        return self._once(("evaluator",) + key, lambda: evaluator(f, self.compiled, cheap=self.kind == "approx"))

    def _stride_function(self) -> ca.Function:
        """``(X, u, p) -> (X_next, valid, status)``: the outputs a numeric stride needs."""
        def build():
            X, u, p = self._symbols()
            out = self._outputs(X, u, p)
            return ca.Function(self._name("stride"), [X, u, p], [out["X_next"], out["valid"], out["status"]],
                               ["X", "u", "p"], ["X_next", "valid", "status"])

        return self._once(("stride",), build)

    # ------------------------------------------------------------------ numeric
    def try_step(self, X: ArrayLike, u: ArrayLike, p: ArrayLike) -> tuple[np.ndarray, int]:
        """``(X_next, status)`` of one stride without raising on a failed stride (the
        arguments are still checked). ``status`` is a :class:`~slipcas.Status` code, 0 when
        the stride completed; ``X_next`` (m, m/s) is then finite."""
        X, u, p = self.model.check_arguments(X, u, p)
        Xn, _, status = self._evaluator(("stride",), self._stride_function())(X, u, p)
        status = int(status)
        if status == Status.OK and not np.all(np.isfinite(Xn)):
            status = int(Status.SOLVER_FAILED)
        return Xn, status

    def evaluate(self, X: ArrayLike, u: ArrayLike, p: ArrayLike) -> tuple[np.ndarray, int]:
        """Deprecated name of :meth:`try_step` (``HopperModel.evaluate`` is the one that
        returns a :class:`~slipcas.StrideResult`)."""
        warn_deprecated("ReturnMap.evaluate is deprecated, use ReturnMap.try_step (the same (X_next, status))")
        return self.try_step(X, u, p)

    def step(self, X: ArrayLike, u: ArrayLike, p: ArrayLike) -> np.ndarray:
        """The next apex ``[z, ydot]`` (m, m/s) after one stride from apex ``X``
        (``[z, ydot]``, m, m/s) under controls ``u`` and parameters ``p = [k, d]``
        (N/m, N s/m).

        Raises
        ------
        ArgumentError
            A ``ValueError`` naming a bad argument.
        StepError
            The subclass of the map's status for a stride that cannot complete.
        """
        Xn, status = self.try_step(X, u, p)
        if status != Status.OK:
            X, u, p = self.model.check_arguments(X, u, p)
            values = {"z": X[0], "ydot": X[1]}
            values.update({n: v for n, v in zip(self.model.control_names, u)})
            values.update({"k": p[0], "d": p[1]})
            raise error_for_status(status, values)
        return Xn

    # ------------------------------------------------------------------ derivatives
    def _jacobian_vm(self, wrt: tuple[str, ...], directions: int | None = None) -> ca.Function:
        def build():
            X, u, p = self._symbols()
            k = sum(BLOCK_SIZES[w] for w in wrt)
            if self.kind == "exact" and k <= TANGENT_DIRECTIONS:
                return self._jacobian_tangent(wrt, max(k, directions or 0), X, u, p)
            out = self._outputs(X, u, p)  # inlined: the derivative reuses the nominal values
            Xn = out["X_next"]
            syms = {"X": X, "u": u, "p": p}
            blocks = [ca.densify(ca.jacobian(Xn, syms[w])) for w in wrt]
            return ca.Function(
                self._name("jac_" + "".join(wrt)), [X, u, p], [Xn, *blocks, out["valid"], out["status"]],
                ["X", "u", "p"], ["X_next", *[f"J_{w}" for w in wrt], "valid", "status"],
            )

        return self._once(("jac", wrt) + (() if directions is None else (directions,)), build)

    def _jacobian_tangent(self, wrt: tuple[str, ...], k: int, X, u, p) -> ca.Function:
        """:meth:`_jacobian_vm` from the exact map's forward tangents
        (:meth:`~slipcas.models.base.HopperModel.exact_tangent`, identity seeds)."""
        f = self.model.exact_tangent(k, **self.options, energy=False)
        sizes = BLOCK_SIZES
        seeds = {w: ca.DM.zeros(sizes[w], k) for w in ("X", "u", "p")}
        col = 0
        for w in wrt:
            seeds[w][:, col:col + sizes[w]] = ca.DM.eye(sizes[w])
            col += sizes[w]
        out = dict(zip(f.name_out(), inline_call(f, [X, u, p, seeds["X"], seeds["u"], seeds["p"]])))
        J = out["dX_next"]
        blocks, col = [], 0
        for w in wrt:
            blocks.append(J[:, col:col + sizes[w]])
            col += sizes[w]
        return ca.Function(
            self._name("jac_" + "".join(wrt)), [X, u, p], [out["X_next"], *blocks, out["valid"], out["status"]],
            ["X", "u", "p"], ["X_next", *[f"J_{w}" for w in wrt], "valid", "status"],
        )

    def jacobian(self, wrt: Sequence[str] = BLOCKS, directions: int | None = None) -> ca.Function:
        """The map and its Jacobians by AD: a Function ``(X, u, p) -> (X_next, J_<w>...,
        valid, status)`` with one dense block ``J_X`` (2 x 2), ``J_u`` (2 x 3), ``J_p``
        (2 x 2) per name in ``wrt`` (in the order X, u, p).

        Built on the inlined map (:func:`slipcas.backends.inline.inline_call`); when it is
        evaluated compiled (:attr:`compiled`) the returned Function is the compiled library
        (loaded with ``casadi.external``). For many fast numeric calls use :meth:`jacobian_eval`,
        which calls the compiled code without CasADi's call overhead.

        ``directions`` (exact map): evaluate the blocks through the map's forward tangent of
        at least this many directions (zero seeds beyond the blocks' columns; the same
        numbers), so that generated code holding another piece built on that tangent (the
        exact deadbeat's Jacobian, :attr:`~slipcas.models.base.HopperModel.deadbeat_unknowns`
        directions) carries one copy of the tangent's code instead of two.

        Raises
        ------
        ArgumentError
            ``wrt`` names something other than ``"X"``, ``"u"``, ``"p"``, or nothing;
            ``directions`` is not a positive int.
        """
        wrt = check_wrt(wrt)
        if directions is not None:
            directions = _positive_int("directions", directions)
        f = self._jacobian_vm(wrt, directions)
        if self._evaluator(("jac", wrt, directions), f).compiled:
            return self._once(("jac_external", wrt, directions), lambda: compile_function(f))
        return f

    def _jacobian_entry(self, wrt):
        """``(evaluator, names, shapes)`` of :meth:`jacobian_eval` for ``wrt`` (validated
        once, then found by a plain dict lookup)."""
        entry = self._fast.get(wrt)
        if entry is None:
            key = check_wrt(wrt)
            ev = self._evaluator(("jac", key, None), self._jacobian_vm(key))
            entry = (ev, [f"J_{w}" for w in key], [(2, BLOCK_SIZES[w]) for w in key])
            self._fast[wrt] = entry
        return entry

    def jacobian_eval(self, X: ArrayLike, u: ArrayLike, p: ArrayLike, wrt: Sequence[str] = BLOCKS) -> dict[str, Any]:
        """Numeric :meth:`jacobian`: a dict with ``X_next`` (2,), ``J_X`` / ``J_u`` / ``J_p``
        (numpy arrays, rows ``z, ydot``) for the names in ``wrt``, and ``status`` (int).
        Does not raise on a failed stride (check ``status``); the arguments are not checked
        beyond their sizes (the fast path: compiled, a call costs the compiled code plus a
        few microseconds)."""
        key = wrt if isinstance(wrt, tuple) else (wrt,) if isinstance(wrt, str) else tuple(wrt)
        ev, names, shapes = self._jacobian_entry(key)
        vals = ev.raw(X, u, p)  # compiled: the thread's output buffers, so each kept value is copied once
        out: dict[str, Any] = {"X_next": vals[0].copy()}
        for name, shape, v in zip(names, shapes, vals[1:]):
            out[name] = v.reshape(shape, order="F").copy()
        out["status"] = int(vals[-1][0])
        return out

    # ------------------------------------------------------------------ batches
    def batch(self, n: int, threads: int = 1) -> Callable:
        """The stride ``(X, u, p) -> (X_next, valid, status)`` over ``n`` columns: call it
        with ``X`` (2, n), ``u`` (3, n), ``p`` (2, n) arrays; it returns numpy arrays
        ``X_next`` (2, n), ``valid`` (n,) and ``status`` (n,) (int). Failed columns have
        ``status != 0`` (nothing is raised).

        Compiled: one compiled library (the map's C code once, a loop over the columns;
        ``threads > 1`` splits the columns into that many chunks run in parallel threads);
        on the VM: ``casadi.Function.map`` (``threads > 1``: CasADi's thread map). See
        :func:`slipcas.backends.evaluation.batch` (only the mapped stride is compiled).

        Raises
        ------
        ArgumentError
            ``n`` or ``threads`` is not a positive integer.
        """
        n = _positive_int("n", n)
        threads = _positive_int("threads", threads)
        stride = self._stride_function()
        return self._once(("batch", n, threads), lambda: _StrideBatch(
            column_batch(stride, n, self.compiled, threads=threads, cheap=self.kind == "approx")))

    @property
    def batch_function(self) -> ca.Function:
        """The Function :meth:`batch` maps (``(X, u, p) -> (X_next, valid, status)``)."""
        return self._stride_function()


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ArgumentError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


class _StrideBatch:
    """:meth:`ReturnMap.batch`: the stride's :class:`~slipcas.backends.evaluation.Batch`
    with the map's shapes (inputs checked as ``(rows, n)``, ``status`` as int)."""

    def __init__(self, batch):
        self.batch = batch
        self.n = batch.n

    def __call__(self, X, u, p):
        X = np.asarray(X, dtype=float)
        u = np.asarray(u, dtype=float)
        p = np.asarray(p, dtype=float)
        for name, a, rows in (("X", X, 2), ("u", u, 3), ("p", p, 2)):
            if a.shape != (rows, self.n):
                raise ArgumentError(f"batch: {name} must have shape ({rows}, {self.n}), got {a.shape}")
        Xn, valid, status = self.batch(X, u, p)
        return Xn, valid, status.astype(int)

"""A public return map object: the apex-to-apex map of a model with its fast derivatives.

``model.map(kind="exact" | "approx", backend="vm" | "c", **options)`` returns a
:class:`ReturnMap`, one object per (model, kind, options, backend), cached on the model.
It gathers what was assembled by hand in several places:

- :attr:`ReturnMap.function` -- the map's ``casadi.Function`` (``model.exact_map()`` or
  ``model.approx_map()``, unchanged);
- :meth:`ReturnMap.step` -- one numeric stride, raising the :class:`~slipcas.StepError`
  of a stride that cannot complete, as :meth:`~slipcas.models.base.HopperModel.step` does;
- :meth:`ReturnMap.jacobian` -- a Function ``(X, u, p) -> (X_next, J_X, J_u, J_p, valid,
  status)`` with only the requested blocks, built on the *inlined* map (the derivative
  reuses the nominal values instead of evaluating the map's event times a second time,
  :mod:`slipcas.backends.inline`), compiled to C when ``backend="c"``;
- :meth:`ReturnMap.batch` -- the map over ``n`` columns (``casadi.Function.map``),
  compiled, optionally threaded.

Compiled code goes through :mod:`slipcas.backends.compiled` (one disk cache of libraries, keyed
by the Function's serialisation), and fast numeric calls through
:class:`~slipcas.backends.compiled.NativeFunction`.

Every object here is thread-safe: the derived Functions are built once under a lock and
``NativeFunction`` keeps per-thread work arrays.
"""
from __future__ import annotations

import threading
from typing import Any, Callable, Sequence

import casadi as ca
import numpy as np

from slipcas.backends.inline import inline_call
from slipcas.errors import ArgumentError, Status, error_for_status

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


def _rebuild(model, kind: str, backend: str, options: dict) -> "ReturnMap":
    """The unpickled map: one per process and recipe (a task sent many times reuses it)."""
    import pickle

    key = (pickle.dumps(model), kind, backend, tuple(sorted(options.items())))
    if key not in _REBUILT:
        _REBUILT[key] = model.map(kind, backend=backend, **options)
    return _REBUILT[key]


class ReturnMap:
    """The apex-to-apex return map of one model, one kind, one set of options and one
    backend. Build it with :meth:`slipcas.models.base.HopperModel.map`, not directly.

    Parameters
    ----------
    model : HopperModel
        The model (constants ``m`` (kg), ``rho0`` (m), ``g`` (m/s^2) built in).
    kind : {"exact", "approx"}
        The exact map (ESM) or the approximate analytic map (AAS).
    backend : {"vm", "c"}
        Evaluate with CasADi's virtual machine, or as C compiled by the system compiler
        (cached on disk, :mod:`slipcas.backends.compiled`).
    options : dict
        The map's options, complete (:meth:`~slipcas.models.base.HopperModel.map_options`).

    Attributes
    ----------
    model, kind, backend, options
        As given.
    """

    def __init__(self, model, kind: str, backend: str, options: dict[str, Any]):
        self.model = model
        self.kind = kind
        self.backend = backend
        self.options = dict(options)
        self._lock = threading.RLock()
        self._built: dict[tuple, Any] = {}
        self._fast: dict[Any, tuple] = {}  # wrt as given -> jacobian_eval's callable (see _jacobian_entry)

    def __reduce__(self):
        """Pickled as its recipe (model, kind, backend, options): a worker process rebuilds
        it through its own ``model.map`` cache (compiled pieces from its disk cache)."""
        return (_rebuild, (self.model, self.kind, self.backend, self.options))

    def __repr__(self) -> str:
        opts = ", ".join(f"{k}={v!r}" for k, v in sorted(self.options.items()))
        return f"ReturnMap({self.model!r}, kind={self.kind!r}, backend={self.backend!r}{', ' if opts else ''}{opts})"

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

    def _compiled(self, f: ca.Function):
        """``f`` as a :class:`~slipcas.backends.compiled.NativeFunction` (compiled, cached)."""
        from slipcas.backends.compiled import NativeFunction

        return NativeFunction(f)

    def _stride_function(self) -> ca.Function:
        """``(X, u, p) -> (X_next, valid, status)``: the outputs a numeric stride needs."""
        def build():
            X, u, p = self._symbols()
            out = self._outputs(X, u, p)
            return ca.Function(self._name("stride"), [X, u, p], [out["X_next"], out["valid"], out["status"]],
                               ["X", "u", "p"], ["X_next", "valid", "status"])

        return self._once(("stride",), build)

    def _native_stride(self):
        return self._once(("stride_native",), lambda: self._compiled(self._stride_function()))

    # ------------------------------------------------------------------ numeric
    def evaluate(self, X, u, p) -> tuple[np.ndarray, int]:
        """``(X_next, status)`` of one stride without raising on a failed stride (the
        arguments are still checked). ``status`` is a :class:`~slipcas.Status` code, 0 when
        the stride completed; ``X_next`` is then finite."""
        X, u, p = self.model.check_arguments(X, u, p)
        if self.backend == "c":
            Xn, _, status = self._native_stride()(X, u, p)
            Xn, status = np.asarray(Xn, dtype=float), int(status[0])
        else:
            Xn, _, status = self._stride_function()(X, u, p)
            Xn, status = np.asarray(Xn.full(), dtype=float).reshape(-1), int(status)
        if status == Status.OK and not np.all(np.isfinite(Xn)):
            status = int(Status.SOLVER_FAILED)
        return Xn, status

    def step(self, X, u, p) -> np.ndarray:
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
        Xn, status = self.evaluate(X, u, p)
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

        Built on the inlined map (:func:`slipcas.backends.inline.inline_call`); with
        ``backend="c"`` the returned Function is the compiled library (loaded with
        ``casadi.external``). For many fast numeric calls use :meth:`jacobian_eval`,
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
        if self.backend == "c":
            from slipcas.backends.compiled import compile_function

            return self._once(("jac_external", wrt), lambda: compile_function(f))
        return f

    def _jacobian_entry(self, wrt):
        """``(callable, native, names, shapes)`` of :meth:`jacobian_eval` for ``wrt``
        (validated once, then found by a plain dict lookup)."""
        entry = self._fast.get(wrt)
        if entry is None:
            key = check_wrt(wrt)
            f = self._jacobian_vm(key)
            native = self.backend == "c"
            call = self._once(("jac_native", key), lambda: self._compiled(f)) if native else f
            shapes = [(2, BLOCK_SIZES[w]) for w in key]
            entry = (call, native, [f"J_{w}" for w in key], shapes)
            self._fast[wrt] = entry
        return entry

    def jacobian_eval(self, X, u, p, wrt: Sequence[str] = BLOCKS) -> dict[str, Any]:
        """Numeric :meth:`jacobian`: a dict with ``X_next`` (2,), ``J_X`` / ``J_u`` / ``J_p``
        (numpy arrays, rows ``z, ydot``) for the names in ``wrt``, and ``status`` (int).
        Does not raise on a failed stride (check ``status``); the arguments are not checked
        beyond their sizes (the fast path: with ``backend="c"`` a call costs the compiled
        code plus a few microseconds)."""
        call, native, names, shapes = self._jacobian_entry(wrt if isinstance(wrt, tuple) else (wrt,) if isinstance(wrt, str) else tuple(wrt))
        if native:  # the thread's output buffers: each kept value is copied once
            vals = call.raw(X, u, p)
            out: dict[str, Any] = {"X_next": vals[0].copy()}
            for name, shape, v in zip(names, shapes, vals[1:]):
                out[name] = v.reshape(shape, order="F").copy()
            out["status"] = int(vals[-1][0])
            return out
        vals = [r.full() for r in call(X, u, p)]
        out = {"X_next": np.ravel(vals[0])}
        for name, shape, v in zip(names, shapes, vals[1:]):
            out[name] = np.reshape(v, shape, order="F")
        out["status"] = int(np.ravel(vals[-1])[0])
        return out

    # ------------------------------------------------------------------ batches
    def batch(self, n: int, threads: int = 1) -> Callable:
        """The stride ``(X, u, p) -> (X_next, valid, status)`` over ``n`` columns: call it
        with ``X`` (2, n), ``u`` (3, n), ``p`` (2, n) arrays; it returns numpy arrays
        ``X_next`` (2, n), ``valid`` (n,) and ``status`` (n,). Failed columns have
        ``status != 0`` (nothing is raised).

        ``backend="c"``: one compiled library (the map's C code once, a loop over the
        columns; ``threads > 1`` splits the columns into that many chunks run in parallel threads);
        ``backend="vm"``: ``casadi.Function.map`` (``threads > 1``: CasADi's thread map).

        Raises
        ------
        ArgumentError
            ``n`` or ``threads`` is not a positive integer.
        """
        n = _positive_int("n", n)
        threads = _positive_int("threads", threads)
        return self._once(("batch", n, threads), lambda: _Batch(self, n, threads))

    @property
    def batch_function(self) -> ca.Function:
        """The Function :meth:`batch` maps (``(X, u, p) -> (X_next, valid, status)``)."""
        return self._stride_function()


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ArgumentError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


class _Batch:
    """A mapped stride Function and its fastest caller (see :meth:`ReturnMap.batch`).

    ``backend="c"``: the columns are split into ``threads`` chunks, each evaluated by one
    compiled ``Function.map`` over the chunk through
    :class:`~slipcas.backends.compiled.NativeFunction` (``ctypes`` releases the GIL during the
    call, so the chunks run in parallel; CasADi's OpenMP map is not used because CasADi
    builds without OpenMP fall back to serial).
    """

    def __init__(self, rmap: ReturnMap, n: int, threads: int):
        f = rmap._stride_function()
        self.n = n
        self.threads = min(threads, n)
        self.chunk = -(-n // self.threads)
        if rmap.backend == "c":
            from slipcas.backends.compiled import NativeFunction

            self.function = f.map(rmap._name(f"batch{self.chunk}"), "serial", self.chunk, [], [])
            self._call = NativeFunction(self.function)
            self._native = True
            self._pool = None
            if self.threads > 1:
                from concurrent.futures import ThreadPoolExecutor

                self._pool = ThreadPoolExecutor(self.threads, thread_name_prefix="slipcas-batch")
        else:
            self.function = f.map(n, "thread", threads) if threads > 1 else f.map(n)
            self._call = self.function
            self._native = False

    def _chunk(self, X, u, p, a):
        b = min(a + self.chunk, self.n)
        pad = self.chunk - (b - a)
        cols = [np.concatenate([M[:, a:b], np.repeat(M[:, b - 1:b], pad, axis=1)], axis=1) if pad else M[:, a:b]
                for M in (X, u, p)]
        Xn, valid, status = self._call(*cols)
        Xn = np.asarray(Xn, dtype=float).reshape(2, self.chunk, order="F")
        m = b - a
        return Xn[:, :m], np.ravel(valid)[:m], np.ravel(status)[:m]

    def __call__(self, X, u, p):
        X = np.asarray(X, dtype=float)
        u = np.asarray(u, dtype=float)
        p = np.asarray(p, dtype=float)
        for name, a, rows in (("X", X, 2), ("u", u, 3), ("p", p, 2)):
            if a.shape != (rows, self.n):
                raise ArgumentError(f"batch: {name} must have shape ({rows}, {self.n}), got {a.shape}")
        if not self._native:
            Xn, valid, status = [np.asarray(r.full()) for r in self._call(X, u, p)]
            return Xn.reshape(2, self.n), np.ravel(valid), np.ravel(status).astype(int)
        starts = range(0, self.n, self.chunk)
        if self._pool is None:
            parts = [self._chunk(X, u, p, a) for a in starts]
        else:
            parts = list(self._pool.map(lambda a: self._chunk(X, u, p, a), starts))
        Xn = np.concatenate([q[0] for q in parts], axis=1)
        valid = np.concatenate([q[1] for q in parts])
        status = np.concatenate([q[2] for q in parts]).astype(int)
        return Xn, valid, status

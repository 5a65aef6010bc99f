"""One evaluator of a ``casadi.Function``: compiled C or CasADi's virtual machine (VM),
numpy arrays out.

:func:`evaluator` is the one place that decides how a Function is evaluated numerically.
It takes the package's one word for that choice, ``compiled``:

* ``True`` -- compiled C (:mod:`slipcas.backends.compiled`: generated, built once per machine,
  cached on disk, loaded through :class:`~slipcas.backends.compiled.NativeFunction`);
  :class:`~slipcas.CompileError` if that is impossible (no C compiler and the library not
  in the cache, a failed build), :class:`~slipcas.UnsafeCacheError` for a cache that cannot
  be trusted;
* ``False`` -- the CasADi VM;
* ``"auto"`` -- compiled C by the rule of :func:`~slipcas.backends.compiled.auto_choice`
  (the library is already in the cache, or the caller says the Function is ``cheap`` to
  compile and a compiler is found; never with ``SLIPCAS_NO_COMPILE=1``), else the VM. A build
  that fails falls back to the VM with a ``RuntimeWarning``. Either way
  :attr:`Evaluator.reason` says why.

Outputs (the same on both paths)
--------------------------------
``ev(*args)`` returns an :class:`Outputs` tuple, in the Function's output order and also
readable by name (``out["X_next"]``, ``out.X_next``). Every output is dense (structural
zeros filled in) and fresh (the caller may keep or modify it):

* a 1 x 1 output is a ``numpy.float64`` scalar (shape ``()``; ``int(out.status)`` works);
* an ``n x 1`` column vector is a 1-D array ``(n,)``;
* anything else, row vectors included, is the declared ``(rows, cols)`` array.

Inputs are taken positionally or by name, each as :class:`~slipcas.backends.compiled.InputSpec`
says (``n`` numbers for a vector, ``(rows, cols)`` for a matrix, nothing broadcast), and a
wrong size raises :class:`~slipcas.ArgumentError` on both paths.

Many columns
------------
``batch(f, n, compiled, threads=1)`` (or ``ev.batch(n, threads)``) evaluates ``f`` over ``n``
columns (``Function.map``; only the mapped Function is compiled):
input ``i`` as a ``(rows_i, cols_i * n)`` array (column ``j``, or block ``j`` of ``cols_i``
columns, is evaluation ``j``), outputs ``(rows, cols * n)`` arrays, except that a 1 x 1
output gives ``(n,)``. Compiled, ``threads > 1`` splits the columns into that many chunks run
in parallel threads (``ctypes`` releases the GIL); on the VM it is CasADi's thread map.

Caching
-------
Evaluators are cached on the Function object itself (an attribute of the Python object),
so they live and die with it: ``evaluator(f, c) is evaluator(f, c)``, a model's cached maps
keep their evaluators, and there is no module-level cache to reset. ``"auto"`` decides on
each call of :func:`evaluator` (a changed ``SLIPCAS_NO_COMPILE`` counts) and returns the
cached Evaluator of that decision; once it has loaded the library it keeps it without
looking at the disk cache again (a loaded library stays valid in the process); a build that failed under ``"auto"`` is not retried for
that Function object (``compiled=True`` retries and raises).
"""
from __future__ import annotations

import threading
import warnings
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Callable, Literal, TypeVar

import casadi as ca
import numpy as np

from slipcas.backends import compiled as _compiled
from slipcas.backends.compiled import InputSpec, NativeFunction
from slipcas.errors import ArgumentError, CompileError, UnsafeCacheError
from slipcas.vocabulary import Compiled, check_compiled

__all__ = ["Batch", "Evaluator", "Outputs", "batch", "evaluator"]

#: the attribute of a ``casadi.Function`` that holds its evaluators
_STORE = "_slipcas_evaluators"
#: serialises the building of evaluators (compiled.py serialises the builds themselves)
_LOCK = threading.RLock()


class Outputs(tuple):
    """A Function's outputs: a tuple in output order, also readable by name
    (``out["X_next"]`` or ``out.X_next``). See :mod:`slipcas.backends.evaluation`."""

    __slots__ = ()
    names: tuple[str, ...] = ()
    _index: dict[str, int] = {}

    def __getitem__(self, key):
        if isinstance(key, str):
            try:
                key = self._index[key]
            except KeyError:
                raise KeyError(f"no output {key!r}; the outputs are {list(self.names)}") from None
        return tuple.__getitem__(self, key)

    def __getattr__(self, name: str):
        index = type(self)._index
        if name in index:
            return tuple.__getitem__(self, index[name])
        raise AttributeError(f"no output {name!r}; the outputs are {list(self.names)}")

    def as_dict(self) -> dict[str, Any]:
        """``{name: value}`` in output order."""
        return dict(zip(self.names, self))

    def __repr__(self) -> str:
        return "Outputs(" + ", ".join(f"{n}={v!r}" for n, v in zip(self.names, self)) + ")"


def _outputs_class(f: ca.Function) -> type:
    names = tuple(f.name_out())
    return type(f"{f.name()}_outputs", (Outputs,),
                {"__slots__": (), "names": names, "_index": {n: i for i, n in enumerate(names)}})


def _natural(full: np.ndarray):
    """A dense ``(rows, cols)`` output in the contract's shape."""
    rows, cols = full.shape
    if rows == 1 and cols == 1:
        return np.float64(full[0, 0])
    return full.ravel() if cols == 1 else full


class Evaluator:
    """Numeric evaluation of one ``casadi.Function``, compiled or on the VM; build it with
    :func:`evaluator`.

    Attributes
    ----------
    function : casadi.Function
        The Function evaluated.
    compiled : bool
        True when it runs as compiled C.
    requested : True, False or "auto"
        The choice asked for.
    reason : str
        Why it runs compiled or on the VM (e.g. ``"compiled='auto': SLIPCAS_NO_COMPILE is set"``).
    native : NativeFunction or None
        The compiled library (None on the VM).
    """

    def __init__(self, function: ca.Function, requested: Compiled, reason: str,
                 native: NativeFunction | None = None):
        self.function = function
        self.requested = requested
        self.reason = reason
        self.native = native
        self.compiled = native is not None
        self.name = function.name()
        self.names_in = tuple(function.name_in())
        self.names_out = tuple(function.name_out())
        self.shapes_out = tuple(function.size_out(i) for i in range(function.n_out()))
        self._spec = InputSpec(function)
        self._sparsity_in = [function.sparsity_in(i) for i in range(function.n_in())]
        self._outputs = _outputs_class(function)

    def __repr__(self) -> str:
        return f"Evaluator({self.name}, compiled={self.compiled}, reason={self.reason!r})"

    def _arguments(self, args: tuple, kwargs: dict) -> tuple:
        """The inputs in order from positional and named arguments."""
        n = len(self.names_in)
        if not kwargs:
            if len(args) != n:
                raise ArgumentError(f"{self.name} takes {n} inputs {list(self.names_in)}, got {len(args)}")
            return args
        unknown = [k for k in kwargs if k not in self.names_in]
        if unknown:
            raise ArgumentError(f"{self.name} has no input {unknown[0]!r}; its inputs are {list(self.names_in)}")
        values = dict(zip(self.names_in, args))
        twice = [k for k in kwargs if k in values]
        if len(args) > n or twice:
            raise ArgumentError(f"{self.name}: input {twice[0] if twice else self.names_in[-1]!r} given twice")
        values.update(kwargs)
        missing = [k for k in self.names_in if k not in values]
        if missing:
            raise ArgumentError(f"{self.name}: missing input {missing[0]!r} (inputs {list(self.names_in)})")
        return tuple(values[k] for k in self.names_in)

    def _vm(self, args: tuple) -> list:
        dms = [ca.DM(sp, self._spec.convert(i, a)) for i, (sp, a) in enumerate(zip(self._sparsity_in, args))]
        return self.function(*dms) if len(self.names_out) != 1 else [self.function(*dms)]

    def full(self, *args, **kwargs) -> list[np.ndarray]:
        """Every output as a dense array of exactly its declared ``(rows, cols)`` shape."""
        args = self._arguments(args, kwargs)
        if self.native is not None:
            return [np.asarray(o).reshape(s, order="F") for o, s in zip(self.native(*args), self.shapes_out)]
        return [np.asarray(r.full(), dtype=float).reshape(s) for r, s in zip(self._vm(args), self.shapes_out)]

    def __call__(self, *args, **kwargs) -> Outputs:
        """The outputs in the contract's shapes (module docstring), as an :class:`Outputs` tuple."""
        args = self._arguments(args, kwargs)
        if self.native is not None:
            outs = [np.float64(o[0]) if s == (1, 1) else o for o, s in zip(self.native(*args), self.shapes_out)]
        else:
            outs = [_natural(np.asarray(r.full(), dtype=float)) for r in self._vm(args)]
        return tuple.__new__(self._outputs, outs)

    def raw(self, *args) -> list[np.ndarray]:
        """The outputs as 1-D arrays of their structural non-zeros (column-major), for tight
        loops that reshape what they keep. Compiled, these are the calling thread's output
        buffers, overwritten by its next call: copy what is kept."""
        if self.native is not None:
            return self.native.raw(*args)
        args = self._arguments(args, {})
        return [np.array(r.nonzeros(), dtype=float) for r in self._vm(args)]

    def batch(self, n: int, threads: int = 1) -> "Batch":
        """:func:`batch` of this Evaluator's Function, on the same path: compiled (its map
        compiled too, as ``compiled=True`` if that was asked, else as a cheap ``"auto"``) or
        the VM."""
        again: Compiled = False
        if self.compiled:
            again = True if self.requested is True else "auto"
        return batch(self.function, n, again, threads=threads, cheap=True)


def _positive_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ArgumentError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


class Batch:
    """A Function over ``n`` columns (:func:`batch`; module docstring for the shapes).

    Attributes
    ----------
    function : casadi.Function
        The Function evaluated on each column.
    n, threads, chunk : int
        Columns, threads and columns per call (``ceil(n / threads)`` compiled, ``n`` on the VM).
    compiled : bool
        True when the mapped Function runs as compiled C.
    reason : str
        Why (the reason of the mapped Function's :class:`Evaluator`).
    """

    def __init__(self, f: ca.Function, n: int, threads: int, part: Evaluator, chunk: int):
        self.function = f
        self.n = n
        self.threads = threads
        self._part = part
        self.compiled = part.compiled
        self.reason = part.reason
        self.chunk = chunk
        self._pool = None
        if self.compiled and self.chunk < n:
            self._pool = ThreadPoolExecutor(threads, thread_name_prefix="slipcas-batch")
        self._cols_in = [f.size2_in(i) for i in range(f.n_in())]
        self._whole = InputSpec(f.map(n)) if self.chunk < n else part._spec
        self._rows_in = [f.size1_in(i) for i in range(f.n_in())]
        self._scalar_out = [f.size_out(i) == (1, 1) for i in range(f.n_out())]
        self._outputs = _outputs_class(f)

    def _columns(self, args: tuple) -> list[np.ndarray]:
        if len(args) != len(self._cols_in):
            raise ArgumentError(f"{self._whole.function_name} takes {len(self._cols_in)} inputs, got {len(args)}")
        return [self._whole.convert(i, a).reshape(r, c * self.n, order="F")
                for i, (a, r, c) in enumerate(zip(args, self._rows_in, self._cols_in))]

    def _call_chunk(self, cols: list[np.ndarray], a: int) -> list[np.ndarray]:
        b = min(a + self.chunk, self.n)
        pad = self.chunk - (b - a)
        part = []
        for M, c in zip(cols, self._cols_in):
            block = M[:, a * c:b * c]
            part.append(np.concatenate([block, np.tile(M[:, (b - 1) * c:b * c], pad)], axis=1) if pad else block)
        return [o[:, :(b - a) * (o.shape[1] // self.chunk)] for o in self._part.full(*part)]

    def __call__(self, *args) -> Outputs:
        cols = self._columns(args)
        starts = range(0, self.n, self.chunk)
        if self._pool is None:
            parts = [self._call_chunk(cols, a) for a in starts]
        else:
            parts = list(self._pool.map(lambda a: self._call_chunk(cols, a), starts))
        outs = [q[0] if len(parts) == 1 else np.concatenate(q, axis=1) for q in zip(*parts)]
        outs = [o.ravel() if s else o for o, s in zip(outs, self._scalar_out)]
        return tuple.__new__(self._outputs, outs)


def _store(f: ca.Function) -> dict:
    """The evaluators kept on ``f`` (made on first use)."""
    store = getattr(f, _STORE, None)
    if store is None:
        store = {}
        setattr(f, _STORE, store)
    return store


_Kept = TypeVar("_Kept")


def _kept(store: dict, key: tuple, build: Callable[[], _Kept]) -> _Kept:
    if key not in store:
        store[key] = build()
    return store[key]


def _load(store: dict, f: ca.Function) -> NativeFunction:
    """``f``'s compiled library, built or loaded once per Function object.

    Raises
    ------
    CompileError
        No compiler (and the library not in the cache), a failed build or load.
    UnsafeCacheError
        The cache cannot be trusted.
    """
    if "native" not in store:
        try:
            store["native"] = NativeFunction(f)
        except UnsafeCacheError:
            raise
        except CompileError as exc:
            raise CompileError(f"cannot evaluate {f.name()} as compiled C: {exc}; compiled=False (or "
                               "'auto') evaluates it on the CasADi VM") from exc
        except OSError as exc:  # the built library cannot be loaded
            raise CompileError(f"cannot load the compiled library of {f.name()}: {exc}") from exc
    return store["native"]


def _auto(store: dict, f: ca.Function, cheap: bool) -> Evaluator:
    """The Evaluator ``"auto"`` gives for ``f`` now."""
    failed = store.get("auto_failed")
    if failed is not None:
        return _kept(store, ("vm", failed), lambda: Evaluator(f, "auto", failed))
    loaded = store.get("auto_compiled")
    if loaded is not None and not _compiled.compiling_disabled():
        return loaded  # a loaded library stays valid: no second look at the disk cache
    try:
        use, why = _compiled.auto_choice(f, cheap)
    except UnsafeCacheError as exc:
        warnings.warn(f"compiled {f.name()} not used: {exc}", RuntimeWarning, stacklevel=3)
        why = f"compiled='auto': the cache cannot be trusted ({exc})"
        return _kept(store, ("vm", why), lambda: Evaluator(f, "auto", why))
    why = f"compiled='auto': {why}"
    if not use:
        return _kept(store, ("vm", why), lambda: Evaluator(f, "auto", why))
    try:
        native = _load(store, f)
    except (CompileError, UnsafeCacheError) as exc:
        warnings.warn(f"compiled {f.name()} not used: {exc}", RuntimeWarning, stacklevel=3)
        store["auto_failed"] = f"compiled='auto': compiling failed ({exc})"
        return _auto(store, f, cheap)
    store["auto_compiled"] = _kept(store, ("c", why), lambda: Evaluator(f, "auto", why, native))
    return store["auto_compiled"]


def _check_function(function: Any) -> None:
    if not isinstance(function, ca.Function):
        raise ArgumentError(f"evaluator needs a casadi.Function, got {type(function).__name__}")


def batch(function: ca.Function, n: int, compiled: bool | Literal["auto"] = "auto", *, threads: int = 1,
          cheap: bool = False) -> Batch:
    """``function`` over ``n`` columns (``Function.map``), compiled or on the VM.

    Only the mapped Function is compiled (``function`` itself is not): compiled, the map
    over ``ceil(n / threads)`` columns, called once per chunk of columns (in ``threads``
    parallel threads when ``threads > 1``, the last chunk padded); on the VM, the map over
    ``n`` columns (CasADi's thread map when ``threads > 1``). ``compiled`` and ``cheap``
    decide as for :func:`evaluator`, for the mapped Function.

    Parameters
    ----------
    function : casadi.Function
        The Function of one column.
    n : int
        Columns per call.
    compiled : True, False or "auto"
        See :func:`evaluator`.
    threads : int
        Parallel threads of compiled evaluation (chunks of columns) or of CasADi's thread map.
    cheap : bool
        See :func:`evaluator`.

    Returns
    -------
    Batch
        Called with input ``i`` as a ``(rows_i, cols_i * n)`` array; returns an
        :class:`Outputs` tuple of ``(rows, cols * n)`` arrays, ``(n,)`` for a 1 x 1 output.
        Cached on ``function`` per ``(n, threads)`` and decision.

    Raises
    ------
    ArgumentError
        A bad ``function``, ``n``, ``threads`` or ``compiled``.
    CompileError, UnsafeCacheError
        As for :func:`evaluator` with ``compiled=True``.
    """
    _check_function(function)
    n, threads = _positive_int("n", n), _positive_int("threads", threads)
    compiled = check_compiled(compiled)
    threads = min(threads, n)
    with _LOCK:
        store = _store(function)
        part = None
        if compiled is not False:
            size = -(-n // threads)
            part = evaluator(_kept(store, ("map", size), lambda: function.map(size)), compiled, cheap=cheap)
        if part is None or not part.compiled:
            vm = _kept(store, ("map", n, threads),
                       lambda: function.map(n, "thread", threads) if threads > 1 else function.map(n))
            part = evaluator(vm, False) if part is None else _kept(
                _store(vm), ("vm", part.reason), lambda: Evaluator(vm, part.requested, part.reason))
        chunk = -(-n // threads) if part.compiled else n
        return _kept(store, ("batch", n, threads, id(part)), lambda: Batch(function, n, threads, part, chunk))


def evaluator(function: ca.Function, compiled: bool | Literal["auto"] = "auto", *,
              cheap: bool = False) -> Evaluator:
    """The :class:`Evaluator` of ``function`` for the choice ``compiled``.

    Parameters
    ----------
    function : casadi.Function
        Any Function (compiled evaluation needs one that CasADi can generate C for).
    compiled : True, False or "auto"
        Compiled C, the CasADi VM, or compiled C when it is cached or cheap and a compiler
        is found (module docstring).
    cheap : bool
        For ``"auto"``: the caller knows ``function`` compiles in about a second (an AAS
        map, an update law), so "auto" compiles it when it is not in the cache yet.

    Returns
    -------
    Evaluator
        Cached on ``function``: the same Function and decision give the same object.

    Raises
    ------
    ArgumentError
        ``function`` is not a ``casadi.Function`` or ``compiled`` not True, False, "auto".
    CompileError
        ``compiled=True`` and the Function cannot be compiled or loaded (no C compiler, ...).
    UnsafeCacheError
        ``compiled=True`` and the compiled-library cache cannot be trusted.
    """
    _check_function(function)
    compiled = check_compiled(compiled)
    with _LOCK:
        store = _store(function)
        if compiled is False:
            return _kept(store, ("vm", "compiled=False"), lambda: Evaluator(function, False, "compiled=False"))
        if compiled is True:
            native = _load(store, function)
            return _kept(store, ("c", "compiled=True"),
                         lambda: Evaluator(function, True, "compiled=True", native))
        return _auto(store, function, bool(cheap))

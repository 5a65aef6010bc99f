"""Compiled evaluation of CasADi Functions: generate C, build a shared library with the
system C compiler, load it back with ``casadi.external``.

Libraries are cached on disk by a hash of the Function's serialisation, so each map
is compiled once per machine (``SLIPCAS_CACHE`` overrides the folder, default
``~/.cache/slipcas``).
"""
from __future__ import annotations

import functools
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

_LOADED: dict[str, ca.Function] = {}

#: compiler flags of compiled evaluation: ``-march=native`` lets gcc use the machine's
#: FMA/AVX instructions, which makes the exact map's Jacobian 1.5-2x faster than
#: ``-O2`` (``benchmarks/exact_map.py``); libraries built with it are keyed to the CPU
#: (:func:`host_tag`), so a cache folder shared by different machines stays safe.
DEFAULT_FLAGS: tuple[str, ...] = ("-O3", "-march=native")


@functools.lru_cache(maxsize=None)
def host_tag() -> str:
    """An identifier of this machine's CPU model and instruction-set flags."""
    import platform

    info = platform.machine()
    try:
        with open("/proc/cpuinfo") as fh:
            lines = [ln for ln in fh if ln.startswith(("model name", "flags", "Features"))]
        info += "".join(sorted(set(lines)))
    except OSError:
        info += platform.processor()
    return hashlib.sha1(info.encode()).hexdigest()[:8]


def cache_dir() -> Path:
    """The folder that holds compiled libraries."""
    root = os.environ.get("SLIPCAS_CACHE") or os.path.join(os.path.expanduser("~"), ".cache", "slipcas")
    path = Path(root)
    path.mkdir(parents=True, exist_ok=True)
    return path


def compiler() -> str:
    """The C compiler used (``CC`` or ``cc``/``gcc``), or RuntimeError if there is none."""
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return cand
    raise RuntimeError("no C compiler found: set CC or install gcc to use compiled evaluation")


def compile_function(f: ca.Function, flags: tuple[str, ...] = DEFAULT_FLAGS) -> ca.Function:
    """Return ``f`` compiled to native code (same name, inputs and outputs).

    Parameters
    ----------
    f : casadi.Function
        Any code-generatable Function.
    flags : tuple of str
        Optimisation flags passed to the compiler.
    """
    lib = build_library(f, flags)
    key = str(lib)
    if key not in _LOADED:
        _LOADED[key] = ca.external(f.name(), key)
    return _LOADED[key]


def library_path(f: ca.Function, flags: tuple[str, ...] = DEFAULT_FLAGS) -> Path:
    """Where :func:`build_library` keeps ``f`` compiled with ``flags`` (it may not exist)."""
    tag = host_tag() if any(fl.startswith(("-march=native", "-mcpu=native")) for fl in flags) else ""
    key = hashlib.sha1((f.serialize() + "|".join(flags) + tag).encode()).hexdigest()[:16]
    return cache_dir() / f"{f.name()}_{key}.so"


def build_library(f: ca.Function, flags: tuple[str, ...] = DEFAULT_FLAGS) -> Path:
    """Compile ``f`` to a shared library in the cache; return its path."""
    name = f.name()
    lib = library_path(f, flags)
    if not lib.exists():
        with tempfile.TemporaryDirectory() as tmp:
            cfile = os.path.join(tmp, f"{name}.c")
            gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
            gen.add(f)
            gen.generate(tmp + os.sep)
            tmp_lib = os.path.join(tmp, "lib.so")
            cmd = [compiler(), *flags, "-shared", "-fPIC", cfile, "-o", tmp_lib, "-lm"]
            subprocess.run(cmd, check=True, capture_output=True)
            shutil.move(tmp_lib, lib)
    return lib


class NativeFunction:
    """A compiled CasADi Function called through ``ctypes`` with preallocated work
    arrays: the call costs about a microsecond of Python overhead instead of the
    tens of microseconds of ``casadi.Function.__call__``.

    Call it with one array-like per input; it returns a list of dense numpy arrays,
    1-D for column vectors and 2-D (rows, cols) for matrices (fresh copies). Not
    thread-safe; make one per thread.
    """

    def __init__(self, f: ca.Function, flags: tuple[str, ...] = DEFAULT_FLAGS):
        import ctypes

        import numpy as np

        self._np = np
        self.function = f
        self.name = f.name()
        self.path = build_library(f, flags)
        lib = ctypes.CDLL(str(self.path))
        self._lib = lib
        ci = ctypes.c_longlong
        sizes = [ci() for _ in range(4)]
        getattr(lib, f"{self.name}_work")(*[ctypes.byref(s) for s in sizes])
        n_arg, n_res, n_iw, n_w = (s.value for s in sizes)
        incref = getattr(lib, f"{self.name}_incref", None)
        if incref is not None:
            incref()
        checkout = getattr(lib, f"{self.name}_checkout", None)
        self._mem = checkout() if checkout is not None else 0
        self._ins = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        self._outs = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        dp = ctypes.POINTER(ctypes.c_double)
        self._arg = (dp * max(n_arg, f.n_in()))(*[a.ctypes.data_as(dp) for a in self._ins])
        self._res = (dp * max(n_res, f.n_out()))(*[o.ctypes.data_as(dp) for o in self._outs])
        self._iw = (ci * max(n_iw, 1))()
        self._w = (ctypes.c_double * max(n_w, 1))()
        self._fn = getattr(lib, self.name)
        self._fn.restype = ctypes.c_int
        self._dense = [f.sparsity_out(i).is_dense() for i in range(f.n_out())]
        self._shapes = [f.size_out(i) for i in range(f.n_out())]
        self._sp = [f.sparsity_out(i) for i in range(f.n_out())]

    def __call__(self, *args):
        if len(args) != len(self._ins):
            raise TypeError(f"{self.name} takes {len(self._ins)} inputs, got {len(args)}")
        for buf, a in zip(self._ins, args):
            buf[:] = a if self._np.ndim(a) == 0 else self._np.ravel(a, order="F")
        if self._fn(self._arg, self._res, self._iw, self._w, self._mem) != 0:
            raise RuntimeError(f"{self.name} failed")
        out = []
        for i, (o, dense, (rows, cols)) in enumerate(zip(self._outs, self._dense, self._shapes)):
            o = o.copy() if dense else self._densify(i)
            out.append(o.reshape((rows, cols), order="F") if cols > 1 else o)
        return out

    def _densify(self, i):
        dm = ca.DM(self._sp[i], self._outs[i])
        return self._np.asarray(dm.full()).ravel(order="F")

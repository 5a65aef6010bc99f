"""Compile a :func:`slipcas.codegen.generate` folder on the host and call its ``*_eval``
functions through ``ctypes`` (used by the tests and ``benchmarks/codegen.py``)."""
from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path
from typing import Sequence

import numpy as np

from slipcas.codegen.spec import GeneratedCode

#: flags of the host build of our own wrapper (warnings are errors there)
WRAPPER_FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror")
#: flags of CasADi's generated file
CASADI_FLAGS = ("-std=c99", "-O2", "-Wall")


def compile_objects(gen: GeneratedCode, cc: str = "gcc", casadi_flags: Sequence[str] = CASADI_FLAGS,
                    wrapper_flags: Sequence[str] = WRAPPER_FLAGS, pic: bool = True,
                    suffix: str = ".o") -> tuple[list[Path], dict[str, str]]:
    """Compile the wrapper and CasADi sources to objects.

    Returns
    -------
    objects : list of Path
    warnings : dict
        Compiler stderr per source file name (empty string: no warnings).
    """
    wrapper, casadi = gen.sources()
    objs, warns = [], {}
    for src, flags in ((wrapper, wrapper_flags), (casadi, casadi_flags)):
        obj = src.with_suffix(suffix)
        cmd = [cc, *flags, *(["-fPIC"] if pic else []), "-c", str(src), "-o", str(obj)]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stderr[-4000:]}")
        warns[src.name] = r.stderr
        objs.append(obj)
    return objs, warns


def link_shared(gen: GeneratedCode, objects: Sequence[Path], cc: str = "gcc") -> Path:
    """Link the objects into ``lib<prefix>.so`` in the folder."""
    lib = gen.out_dir / f"lib{gen.prefix}.so"
    subprocess.run([cc, "-shared", *map(str, objects), "-o", str(lib), "-lm"], check=True,
                   capture_output=True)
    return lib


class NativeExport:
    """The ``*_eval`` calls of a compiled export, called with numpy arrays.

    ``call(key, *inputs)`` returns ``(outputs, status)``: a list of 1-D float64 arrays (one
    per documented output, column-major; a single-precision export's float outputs widened)
    and the int status. Inputs are rounded to ``casadi_real`` (float in single precision).
    """

    def __init__(self, gen: GeneratedCode, lib: Path):
        self.gen = gen
        self.lib = ctypes.CDLL(str(lib))
        self.exports = {e.key: e for e in gen.exports}
        single = getattr(gen, "precision", "double") == "single"
        #: numpy dtype of ``casadi_real`` (float32 for a single-precision export)
        self.dtype = np.float32 if single else np.float64
        dp = ctypes.POINTER(ctypes.c_float if single else ctypes.c_double)
        self._fns = {}
        self._bufs = {}
        for e in gen.exports:
            fn = getattr(self.lib, f"{gen.prefix}_{e.key}_eval")
            fn.restype = ctypes.c_int
            fn.argtypes = [dp] * (len(e.inputs) + len(e.outputs))
            ins = [np.zeros(p.size, dtype=self.dtype) for p in e.inputs]
            outs = [np.zeros(p.size, dtype=self.dtype) for p in e.outputs]
            ptrs = [a.ctypes.data_as(dp) for a in ins + outs]
            self._fns[e.key] = (fn, ptrs)
            self._bufs[e.key] = (ins, outs)

    def call(self, key: str, *inputs) -> tuple[list[np.ndarray], int]:
        fn, ptrs = self._fns[key]
        ins, outs = self._bufs[key]
        if len(inputs) != len(ins):
            raise TypeError(f"{key} takes {len(ins)} inputs, got {len(inputs)}")
        for buf, a in zip(ins, inputs):
            buf[:] = np.ravel(np.asarray(a, dtype=float), order="F")
        status = fn(*ptrs)
        return [o.astype(float) for o in outs], int(status)

    def raw(self, key: str):
        """``(fn, inputs, outputs)``: the ctypes function, its argument pointers and the input
        and output buffers, for timing loops."""
        fn, ptrs = self._fns[key]
        ins, outs = self._bufs[key]
        return fn, ptrs, ins, outs


def build_native(gen: GeneratedCode, casadi_flags: Sequence[str] = CASADI_FLAGS,
                 cc: str = "gcc") -> tuple[NativeExport, dict[str, str]]:
    """Compile and load ``gen``; return the loader and the compiler warnings per file."""
    objs, warns = compile_objects(gen, cc=cc, casadi_flags=casadi_flags)
    lib = link_shared(gen, objs, cc=cc)
    return NativeExport(gen, lib), warns

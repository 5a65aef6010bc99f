"""Compiled evaluation of CasADi Functions: generate C, build a shared library with the
system C compiler, load it back with ``casadi.external`` or ``ctypes``.

Libraries are cached on disk by a hash of the Function's serialisation, so each map
is compiled once per machine (``SLIPCAS_CACHE`` overrides the folder, default
``~/.cache/slipcas``, created private: mode 0700).

The cache is safe to share between processes (process pools, Dask workers) and against
crashes or a full disk:

- a library is compiled inside the cache folder under a unique temporary name, checked
  (compiler status, ELF header, size) and moved to its final name with ``os.replace``,
  so a library under its final name is always complete and never overwritten in place
  while another process has it loaded;
- the build holds a lock file (``fcntl.flock``) beside the library: concurrent processes
  wait for one build and then load it;
- the size and SHA-256 of each library are recorded beside it (``<library>.sha256``)
  and checked before every load: a damaged, truncated or unrecorded library is rebuilt,
  never loaded;
- loading a library runs its code, so a cache folder that the group or other users can
  write to, or one or a library owned by another user, is refused with
  :class:`~slipcas.UnsafeCacheError` (as ssh refuses a world-writable key folder);
- a library compiled on another machine of the same platform (a Dask client shipping
  its libraries to the workers, :mod:`slipcas.cluster`) is installed with the same lock,
  temporary name, check and record (:func:`install_library`), after its bytes matched
  the SHA-256 they were sent with.
"""
from __future__ import annotations

import contextlib
import errno
import functools
import hashlib
import json
import os
import re
import shutil
import stat
import subprocess
import sys
import tempfile
import threading
from pathlib import Path
from typing import Any, Iterator

import casadi as ca

from slipcas.errors import ArgumentError, CompileError, UnsafeCacheError

try:  # POSIX; without it (Windows) builds are not locked across processes
    import fcntl
except ImportError:  # pragma: no cover
    fcntl = None  # type: ignore[assignment]

_LOADED: dict[str, ca.Function] = {}
#: libraries this process built or found in its cache (path -> function name), in order:
#: what a Dask client ships to its workers (:func:`libraries_in_use`)
_USED: dict[str, str] = {}
#: libraries verified in this process: path -> (inode, mtime_ns, size) of library and record
_VERIFIED: dict[str, tuple[int, ...]] = {}
#: serialises builds and loads inside one process (the file lock does it across processes)
_PROCESS_LOCK = threading.RLock()

#: compiler flags of compiled evaluation: ``-march=native`` lets gcc use the machine's
#: FMA/AVX instructions, which makes the exact map's Jacobian 1.5-2x faster than
#: ``-O2`` (``benchmarks/exact_map.py``); libraries built with it are keyed to the CPU
#: (:func:`host_tag`), so a cache folder shared by different machines stays safe.
DEFAULT_FLAGS: tuple[str, ...] = ("-O3", "-march=native")

#: suffix of the record (size and SHA-256) kept beside each library
RECORD_SUFFIX = ".sha256"
_ELF_MAGIC = b"\x7fELF"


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


def default_cache_dir() -> Path:
    """``~/.cache/slipcas``: the cache folder when ``SLIPCAS_CACHE`` is not set."""
    return Path(os.path.expanduser("~")) / ".cache" / "slipcas"


def cache_dir() -> Path:
    """The folder that holds compiled libraries (``SLIPCAS_CACHE`` or
    :func:`default_cache_dir`), created with mode 0700 if missing.

    Raises
    ------
    UnsafeCacheError
        A ``PermissionError``: the folder is not a folder, belongs to another user or is
        writable by the group or others.
    """
    root = os.environ.get("SLIPCAS_CACHE") or str(default_cache_dir())
    path = Path(root).expanduser()
    if not path.exists():
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            try:
                path.mkdir(mode=0o700)
            except FileExistsError:  # created by a concurrent process
                pass
        except OSError as exc:  # a file where a folder is expected, a read-only place, ...
            anc = next((a for a in path.parents if a.exists()), None)
            why = (f"{anc} is a file, not a folder" if anc is not None and not anc.is_dir()
                   else exc.strerror or str(exc))
            raise UnsafeCacheError(f"compiled-library cache {path} (SLIPCAS_CACHE) cannot be created: "
                                   f"{why}; set SLIPCAS_CACHE to a folder you can write") from None
    check_cache_folder(path)
    return path


def _free_text(folder: Path) -> str:
    """Free space of the file system under ``folder`` ("12 kB free"), or "" if unknown."""
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return ""
    for unit, size in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if free >= size:
            return f"{free / size:.3g} {unit} free"
    return f"{free} bytes free"


def _full_disk(folder: Path, name: str) -> str:
    """The one-line message for a full disk under the cache."""
    free = _free_text(folder)
    return (f"building {name} failed: the disk is full under the compiled-library cache {folder} "
            f"(SLIPCAS_CACHE{f', {free}' if free else ''}); free some space there or set SLIPCAS_CACHE "
            f"to another folder")


def _owner_text(uid: int) -> str:
    try:
        import pwd

        return f"{pwd.getpwuid(uid).pw_name} (uid {uid})"
    except (ImportError, KeyError):
        return f"uid {uid}"


def _check_owned_not_writable(path: Path, st: os.stat_result, what: str) -> None:
    geteuid = getattr(os, "geteuid", None)
    if geteuid is not None and st.st_uid != geteuid():
        raise UnsafeCacheError(
            f"{what} {path} belongs to {_owner_text(st.st_uid)}, not to you ({_owner_text(geteuid())}): "
            "loading a compiled library runs its code, so slipcas refuses it; set SLIPCAS_CACHE to "
            "a folder of your own"
        )
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        who = " and ".join(w for w, bit in (("the group", stat.S_IWGRP), ("other users", stat.S_IWOTH))
                           if st.st_mode & bit)
        raise UnsafeCacheError(
            f"{what} {path} is writable by {who} (mode {stat.S_IMODE(st.st_mode):04o}): loading a "
            f"compiled library runs its code, so slipcas refuses it; run `chmod go-w {path}` or set "
            "SLIPCAS_CACHE to a private folder"
        )


def check_cache_folder(path: Path) -> None:
    """Refuse (:class:`~slipcas.UnsafeCacheError`) a cache folder that is not a folder, is
    owned by another user or is writable by the group or others."""
    try:
        st = os.stat(path)
    except OSError as exc:
        raise UnsafeCacheError(f"compiled-library cache {path} cannot be used: {exc.strerror}") from None
    if not stat.S_ISDIR(st.st_mode):
        raise UnsafeCacheError(f"compiled-library cache {path} (SLIPCAS_CACHE) is not a folder")
    _check_owned_not_writable(path, st, "compiled-library cache folder")


def compiler() -> str:
    """The C compiler used (``CC`` or ``cc``/``gcc``), or RuntimeError if there is none."""
    for cand in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if cand and shutil.which(cand):
            return cand
    raise CompileError("no C compiler found: set CC or install gcc to use compiled evaluation")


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
    with _PROCESS_LOCK:
        if key not in _LOADED:
            _LOADED[key] = ca.external(f.name(), key)
        return _LOADED[key]


#: the attribute of a ``casadi.Function`` that keeps the hash of its serialization
_SERIAL_HASH = "_slipcas_serial_sha1"


def _serial_hash(f: ca.Function) -> "hashlib._Hash":
    """SHA-1 state after ``f``'s serialization, kept on the Function: a Function does not
    change, and serializing a large one (an exact-map chunk) takes milliseconds, which
    ``compiled="auto"`` would otherwise spend on every call that asks for its evaluator."""
    h = getattr(f, _SERIAL_HASH, None)
    if h is None:
        h = hashlib.sha1(f.serialize().encode())
        setattr(f, _SERIAL_HASH, h)
    return h


def library_path(f: ca.Function, flags: tuple[str, ...] = DEFAULT_FLAGS) -> Path:
    """Where :func:`build_library` keeps ``f`` compiled with ``flags`` (it may not exist).
    The key hashes the serialization, the flags and (for ``-march=native``) the host."""
    tag = host_tag() if any(fl.startswith(("-march=native", "-mcpu=native")) for fl in flags) else ""
    h = _serial_hash(f).copy()
    h.update(("|".join(flags) + tag).encode())
    return cache_dir() / f"{f.name()}_{h.hexdigest()[:16]}.so"


def record_path(lib: Path) -> Path:
    """The record (size and SHA-256) kept beside a cached library."""
    return lib.with_name(lib.name + RECORD_SUFFIX)


def _digest(path: str | Path) -> tuple[int, str]:
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
            size += len(block)
    return size, h.hexdigest()


def library_ok(lib: Path) -> bool:
    """Whether ``lib`` exists, is complete and matches its record (size and SHA-256).

    Raises
    ------
    UnsafeCacheError
        The library or its record belongs to another user or is writable by others.
    """
    try:
        st = os.stat(lib)
    except FileNotFoundError:
        return False
    _check_owned_not_writable(lib, st, "compiled library")
    rec = record_path(lib)
    try:
        rst = os.stat(rec)
    except FileNotFoundError:
        return False
    _check_owned_not_writable(rec, rst, "compiled-library record")
    stamp = (st.st_ino, st.st_mtime_ns, st.st_size, rst.st_ino, rst.st_mtime_ns, rst.st_size)
    if _VERIFIED.get(str(lib)) == stamp:
        return True
    try:
        with open(rec) as fh:
            want = json.load(fh)
        size, sha = int(want["size"]), str(want["sha256"])
    except (OSError, ValueError, KeyError, TypeError):
        return False
    if st.st_size != size:
        return False
    try:
        got_size, got_sha = _digest(lib)
    except OSError:
        return False
    if (got_size, got_sha) != (size, sha):
        return False
    _VERIFIED[str(lib)] = stamp
    return True


@contextlib.contextmanager
def _build_lock(lib: Path) -> Iterator[None]:
    """Hold the lock of ``lib``: in this process and, through ``flock`` on
    ``<library>.lock``, across processes on the same machine (the kernel releases it if
    the holder dies)."""
    with _PROCESS_LOCK:
        if fcntl is None:  # pragma: no cover
            yield
            return
        fd = os.open(lib.with_name(lib.name + ".lock"), os.O_RDWR | os.O_CREAT, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            yield
        finally:
            os.close(fd)  # releases the flock


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - not possible on every system
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def _remove(*paths: Path) -> None:
    for p in paths:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(p)


def build_library(f: ca.Function, flags: tuple[str, ...] = DEFAULT_FLAGS) -> Path:
    """Compile ``f`` to a shared library in the cache unless a verified one is there;
    return its path.

    Concurrent callers (threads or processes) wait for one build. A library that does
    not match its record is removed and rebuilt.

    Raises
    ------
    CompileError
        A ``RuntimeError``: no compiler, the compiler failed, or writing the result failed
        (e.g. a full disk). Nothing is left under the library's final name.
    UnsafeCacheError
        See :func:`cache_dir` and :func:`library_ok`.
    """
    lib = library_path(f, flags)
    _USED.setdefault(str(lib), f.name())
    if library_ok(lib):
        return lib
    with _build_lock(lib):
        if library_ok(lib):  # built by another process while we waited
            return lib
        _remove(lib, record_path(lib))  # damaged or unrecorded: never loaded, frees its space
        _VERIFIED.pop(str(lib), None)
        for stale in lib.parent.glob(f".build-{lib.stem}-*"):  # left by a killed build of lib
            shutil.rmtree(stale, ignore_errors=True)
        _build_into(f, flags, lib)
    if not library_ok(lib):  # pragma: no cover - only if the folder changes under us
        raise CompileError(f"the library just built at {lib} does not match its record")
    return lib


#: Rough compile time of generated C with :data:`DEFAULT_FLAGS`, s: start-up plus a power
#: of the C size (gcc's time grows faster than the size on the maps' long functions).
#: Fitted to gcc 12 on a 2-core machine under load: AAS predictors (53 kB, 106 kB of C)
#: 0.6 s and 0.7 s, the SLIP exact predictor (2.0 MB) 42 s; checked on the TD-SLIP exact
#: predictor (6.8 MB): 220 s measured, 222 s estimated.
COMPILE_SECONDS_FIXED = 0.3
COMPILE_SECONDS_PER_MB = 16.0
COMPILE_SIZE_EXPONENT = 1.37


def compile_time_estimate(c_bytes: int) -> float:
    """Rough seconds to compile ``c_bytes`` of generated C (see :data:`COMPILE_SECONDS_PER_MB`)."""
    return COMPILE_SECONDS_FIXED + COMPILE_SECONDS_PER_MB * (c_bytes / 1e6) ** COMPILE_SIZE_EXPONENT


def _about(seconds: float) -> str:
    if seconds < 1.5:
        return "about 1 s"
    if seconds < 10:
        return f"about {round(seconds):d} s"
    if seconds < 90:
        return f"about {5 * round(seconds / 5):d} s"
    return f"about {round(seconds / 60):d} min"


def announce_compilation(name: str, c_bytes: int, folder: Path) -> None:
    """One line on stderr when a library is actually compiled (never when it is loaded from
    the cache): what, roughly how long, and where it is kept."""
    print(f"slipcas: compiling {name} ({c_bytes / 1e3:,.0f} kB of C; first use on this machine, "
          f"{_about(compile_time_estimate(c_bytes))}; cached in {folder})", file=sys.stderr, flush=True)


def _build_into(f: ca.Function, flags: tuple[str, ...], lib: Path) -> None:
    """Compile ``f`` in a private temporary folder inside the cache, check the result,
    record it and move library and record to their final names."""
    name = f.name()
    cc = compiler()
    folder = lib.parent
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f".build-{lib.stem}-", dir=folder))
    except OSError as exc:
        if exc.errno == errno.ENOSPC:
            raise CompileError(_full_disk(folder, f.name())) from exc
        raise CompileError(f"cannot build {lib.name} in the compiled-library cache {folder} "
                           f"(SLIPCAS_CACHE): {exc.strerror or exc}") from exc
    try:
        cfile = tmp / f"{name}.c"
        out = tmp / lib.name
        try:
            gen = ca.CodeGenerator(f"{name}.c", {"with_header": False})
            gen.add(f)
            source = gen.dump()
        except RuntimeError as exc:
            raise CompileError(f"generating C for {name} failed: {exc}") from exc
        announce_compilation(name, len(source), folder)
        # written here, not by CodeGenerator.generate, which truncates silently on a full disk
        with open(cfile, "w") as fh:
            fh.write(f"/* {name}: generated by CasADi {ca.__version__} for slipcas */\n")
            fh.write(source)
            fh.flush()
            os.fsync(fh.fileno())
        cmd = [cc, *flags, "-shared", "-fPIC", str(cfile), "-o", str(out), "-lm"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            tail = (r.stderr or r.stdout or "")[-3000:]
            if "No space left" in tail:
                raise CompileError(_full_disk(folder, name) + f" ({cc} said: "
                                   f"{' '.join(tail.split())[-300:]})")
            hint = ""
            raise CompileError(f"compiling {name} failed{hint} (exit {r.returncode}): {' '.join(cmd)}\n{tail}")
        _place(out, tmp, lib, {"function": name, "flags": list(flags)}, "the compiler's output")
    except OSError as exc:
        if not _matches(lib):  # e.g. the record could not be written: no unrecorded library
            _remove(lib, record_path(lib))
        if exc.errno == errno.ENOSPC:
            raise CompileError(_full_disk(folder, name)) from exc
        raise CompileError(f"building {lib.name} in the compiled-library cache {folder} (SLIPCAS_CACHE) "
                           f"failed: {exc}") from exc
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _place(out: Path, tmp: Path, lib: Path, record: dict, what: str) -> None:
    """Check the library ``out`` (built or received in the private folder ``tmp`` inside
    the cache), record its size and SHA-256 and move both to their final names with
    ``os.replace`` (atomic: a library under its final name is always complete)."""
    with open(out, "rb") as fh:
        head = fh.read(4)
    size, sha = _digest(out)
    if head != _ELF_MAGIC and sys.platform.startswith("linux"):
        raise CompileError(f"{what} {out} is not a shared library ({size} bytes)")
    if size == 0:
        raise CompileError(f"{what} {out} is empty")
    os.chmod(out, 0o755)
    rec_tmp = tmp / (lib.name + RECORD_SUFFIX)
    with open(rec_tmp, "w") as fh:
        json.dump({"size": size, "sha256": sha, **record}, fh)
        fh.flush()
        os.fsync(fh.fileno())
    os.chmod(rec_tmp, 0o644)  # whatever the umask: the loader refuses group-writable files
    fd = os.open(out, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(out, lib)  # same folder, same filesystem: atomic, never a copy
    os.replace(rec_tmp, record_path(lib))
    _fsync_dir(lib.parent)


#: the file name of a cached library: ``<function>_<16 hex digits>.so``
_LIBRARY_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*_[0-9a-f]{16}\.so")


def libraries_in_use() -> list[tuple[Path, str]]:
    """``(library, function name)`` of every compiled library this process built or
    loaded from its cache, in first-use order (what a Dask client ships to its workers)."""
    return [(Path(p), name) for p, name in _USED.items() if Path(p).exists()]


def recorded_sha256(lib: Path) -> str | None:
    """The SHA-256 recorded beside ``lib`` if the library matches its record, else None."""
    if not library_ok(lib):
        return None
    with open(record_path(lib)) as fh:
        return str(json.load(fh)["sha256"])


def install_library(file_name: str, data: bytes, sha256: str, function: str = "",
                    flags: tuple[str, ...] = DEFAULT_FLAGS) -> tuple[Path, bool]:
    """Install a library compiled elsewhere (shipped by a Dask client) into this machine's
    cache under ``file_name``, with the cache's safety: the bytes must match ``sha256``
    and be a shared library; they are written in a private temporary folder inside the
    cache, recorded and moved into place with ``os.replace`` while holding the library's
    lock, so concurrent installs, builds and loads never see a partial file.

    Returns
    -------
    (pathlib.Path, bool)
        The library and whether it was installed now (False: a verified copy with the same
        SHA-256 was already there).

    Raises
    ------
    CompileError
        A ``RuntimeError``: a file name that is not a cache library name, bytes that do not
        match ``sha256`` or are not a shared library, or writing failed (nothing is left
        under the final name).
    UnsafeCacheError
        See :func:`cache_dir` and :func:`library_ok`.
    """
    if not isinstance(file_name, str) or not _LIBRARY_NAME.fullmatch(file_name):
        raise CompileError(f"refusing to install {file_name!r}: not the name of a cached library")
    got = hashlib.sha256(data).hexdigest()
    if got != str(sha256).lower():
        raise CompileError(f"refusing to install {file_name}: its bytes have SHA-256 {got[:16]}..., "
                           f"not the {str(sha256)[:16]}... they were sent with (damaged in transit?)")
    lib = cache_dir() / file_name
    if recorded_sha256(lib) == got:
        return lib, False
    with _build_lock(lib):
        if recorded_sha256(lib) == got:
            return lib, False
        _remove(lib, record_path(lib))
        _VERIFIED.pop(str(lib), None)
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f".build-{lib.stem}-", dir=lib.parent))
        except OSError as exc:
            raise CompileError(f"cannot install {file_name} in {lib.parent}: {exc}") from exc
        try:
            out = tmp / file_name
            with open(out, "wb") as fh:
                fh.write(data)
                fh.flush()
                os.fsync(fh.fileno())
            _place(out, tmp, lib, {"function": function, "flags": list(flags), "shipped": True},
                   "the shipped library")
        except OSError as exc:
            _remove(lib, record_path(lib))
            hint = " (the disk is full)" if exc.errno == errno.ENOSPC else ""
            raise CompileError(f"installing {file_name} in {lib.parent} failed{hint}: {exc}") from exc
        except CompileError:
            _remove(lib, record_path(lib))
            raise
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    return lib, True


def _matches(lib: Path) -> bool:
    try:
        return library_ok(lib)
    except UnsafeCacheError:
        return False


class _ThreadState:
    """One thread's argument/result buffers and CasADi memory slot of a NativeFunction."""

    def __init__(self, owner: "NativeFunction"):
        import ctypes

        import numpy as np

        f = owner.function
        ci = ctypes.c_longlong
        self.ins = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        self.outs = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        dp = ctypes.POINTER(ctypes.c_double)
        n_arg, n_res, n_iw, n_w = owner._sizes
        self.arg = (dp * max(n_arg, f.n_in()))(*[a.ctypes.data_as(dp) for a in self.ins])
        self.res = (dp * max(n_res, f.n_out()))(*[o.ctypes.data_as(dp) for o in self.outs])
        self.iw = (ci * max(n_iw, 1))()
        self.w = (ctypes.c_double * max(n_w, 1))()
        with _PROCESS_LOCK:  # the generated checkout is not thread-safe
            self.mem = owner._checkout() if owner._checkout is not None else 0


class InputSpec:
    """The inputs of a Function and the one rule for numeric arguments, shared by compiled
    and VM evaluation (:class:`NativeFunction`, :func:`slipcas.backends.evaluator`).

    A column or row vector of ``n`` entries takes any array of ``n`` numbers; a
    ``(rows, cols)`` matrix takes a ``(rows, cols)`` array or ``rows*cols`` numbers in
    column-major order; a sparse input takes its structural non-zeros. Anything else raises
    :class:`~slipcas.ArgumentError` (a ``ValueError``) naming the input and the expected
    shape; nothing is broadcast.
    """

    def __init__(self, f: ca.Function):
        self.function_name = f.name()
        self.names = list(f.name_in())
        self.shapes = [f.size_in(i) for i in range(f.n_in())]
        self.nnz = [f.nnz_in(i) for i in range(f.n_in())]
        self.dense = [f.sparsity_in(i).is_dense() for i in range(f.n_in())]

    def expected(self, i: int) -> str:
        """The accepted shape of input ``i``, in words."""
        rows, cols = self.shapes[i]
        if not self.dense[i]:
            return f"{self.nnz[i]} structural non-zeros of a sparse {rows}x{cols} matrix"
        if rows == 1 or cols == 1:
            return f"shape ({rows * cols},) ({rows * cols} numbers)"
        return f"shape ({rows}, {cols}) (or {rows * cols} numbers, column-major)"

    def convert(self, i: int, a: Any):
        """Argument ``a`` of input ``i`` as a 1-D float array of its non-zeros (column-major)."""
        import numpy as np

        name = self.names[i]
        try:
            arr = np.asarray(a, dtype=float)
        except (TypeError, ValueError):
            raise ArgumentError(
                f"{self.function_name}: input {name} must be numbers of {self.expected(i)}, got {_short(a)}"
            ) from None
        rows, cols = self.shapes[i]
        ok = arr.size == self.nnz[i]
        if ok and self.dense[i] and arr.ndim >= 2 and rows != 1 and cols != 1:
            ok = arr.shape == (rows, cols)
        if ok and arr.ndim >= 2 and (rows == 1 or cols == 1):
            ok = sum(s != 1 for s in arr.shape) <= 1
        if not ok:
            raise ArgumentError(
                f"{self.function_name}: input {name} must have {self.expected(i)}, got shape {arr.shape}"
            )
        return arr.ravel(order="F")


class NativeFunction:
    """A compiled CasADi Function called through ``ctypes`` with preallocated work
    arrays: the call costs about a microsecond of Python overhead instead of the
    tens of microseconds of ``casadi.Function.__call__``.

    Call it with one array-like per input; it returns a list of dense numpy arrays,
    1-D for column vectors and 2-D (rows, cols) for matrices (fresh copies).

    Thread-safe: each thread gets its own work arrays (made on its first call), so one
    instance can be shared, e.g. through a model's cache.

    Each input must hold exactly the input's number of entries: a column or row vector
    of ``n`` entries takes any array of ``n`` numbers; a ``(rows, cols)`` matrix takes a
    ``(rows, cols)`` array or ``rows*cols`` numbers in column-major order. Anything else
    raises :class:`~slipcas.ArgumentError` (a ``ValueError``) naming the input and the
    expected shape; nothing is broadcast.
    """

    def __init__(self, f: ca.Function, flags: tuple[str, ...] = DEFAULT_FLAGS):
        import ctypes

        import numpy as np

        self._np = np
        self._ndarray = np.ndarray
        self._float = np.dtype(float)
        self.function = f
        self.name = f.name()
        self.path = build_library(f, flags)
        with _PROCESS_LOCK:
            lib = ctypes.CDLL(str(self.path))
            self._lib = lib
            ci = ctypes.c_longlong
            sizes = [ci() for _ in range(4)]
            getattr(lib, f"{self.name}_work")(*[ctypes.byref(s) for s in sizes])
            self._sizes = tuple(s.value for s in sizes)
            incref = getattr(lib, f"{self.name}_incref", None)
            if incref is not None:
                incref()
        self._checkout = getattr(lib, f"{self.name}_checkout", None)
        self._fn = getattr(lib, self.name)
        self._fn.restype = ctypes.c_int
        # declared argument types: ctypes then passes the arrays without inspecting them
        dp = ctypes.POINTER(ctypes.c_double)
        self._fn.argtypes = [ctypes.POINTER(dp), ctypes.POINTER(dp), ctypes.POINTER(ctypes.c_longlong),
                             ctypes.POINTER(ctypes.c_double), ctypes.c_int]
        self._spec = InputSpec(f)
        self._in_names = self._spec.names
        self._in_nnz = self._spec.nnz
        self._dense = [f.sparsity_out(i).is_dense() for i in range(f.n_out())]
        self._shapes = [f.size_out(i) for i in range(f.n_out())]
        self._sp = [f.sparsity_out(i) for i in range(f.n_out())]
        self._local = threading.local()
        self._state()  # the constructing thread's buffers, and an early failure if any

    def _state(self) -> _ThreadState:
        st = getattr(self._local, "state", None)
        if st is None:
            st = self._local.state = _ThreadState(self)
        return st

    def _convert(self, i: int, a: Any):
        return self._spec.convert(i, a)

    def raw(self, *args) -> list:
        """Evaluate, and return this thread's output buffers themselves: 1-D arrays of each
        output's structural non-zeros (column-major), overwritten by this thread's next
        call; copy what is kept. The inputs are taken as by :meth:`__call__`. For tight
        loops (:meth:`slipcas.maps.return_map.ReturnMap.jacobian_eval`): it saves the copies
        and reshapes of every output."""
        if len(args) != len(self._in_names):
            raise TypeError(f"{self.name} takes {len(self._in_names)} inputs, got {len(args)}")
        st = self._state()
        nnz = self._in_nnz
        for i, (buf, a) in enumerate(zip(st.ins, args)):
            # fast path: a 1-D float array of the right length (what loops pass)
            if type(a) is self._ndarray and a.ndim == 1 and a.size == nnz[i] and a.dtype == self._float:
                buf[:] = a
            else:
                buf[:] = self._convert(i, a)
        if self._fn(st.arg, st.res, st.iw, st.w, st.mem) != 0:
            raise RuntimeError(f"{self.name} failed")
        return st.outs

    def __call__(self, *args):
        raw = self.raw(*args)
        out = []
        for i, (o, dense, (rows, cols)) in enumerate(zip(raw, self._dense, self._shapes)):
            o = o.copy() if dense else self._densify(i, o)
            out.append(o.reshape((rows, cols), order="F") if cols > 1 else o)
        return out

    def _densify(self, i, values):
        dm = ca.DM(self._sp[i], values)
        return self._np.asarray(dm.full()).ravel(order="F")


def _short(value: Any, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def compiling_disabled() -> bool:
    """Whether ``SLIPCAS_NO_COMPILE`` forbids ``compiled="auto"`` to run compiled C (set and
    not ``0``)."""
    return os.environ.get("SLIPCAS_NO_COMPILE", "") not in ("", "0")


def auto_choice(f: ca.Function, cheap: bool) -> tuple[bool, str]:
    """Whether ``compiled="auto"`` should evaluate ``f`` as compiled C, and why.

    Yes when compilation is allowed (``SLIPCAS_NO_COMPILE`` unset or ``0``) and either ``f``
    is already in the disk cache, complete and matching its record, or ``cheap`` (the caller
    knows ``f`` compiles in about a second, e.g. an AAS map) and a C compiler is found.
    Building the library is the caller's step; a failed build also falls back to the VM.

    Raises
    ------
    UnsafeCacheError
        The cache folder or the cached library cannot be trusted (see :func:`library_ok`).
    """
    if compiling_disabled():
        return False, "SLIPCAS_NO_COMPILE is set"
    if library_ok(library_path(f)):
        return True, "the library is in the compiled cache"
    if not cheap:
        return False, ("not in the compiled cache and compiling it may take long (cheap=False); "
                       "compiled=True compiles it")
    try:
        cc = compiler()
    except CompileError as exc:
        return False, str(exc)
    return True, f"compiled with {cc} (cheap to compile)"



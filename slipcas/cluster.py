"""Where the many independent cells of a study run: in this process, a process pool, or a
Dask cluster (a ``LocalCluster`` or a scheduler at an address), and how to reach that
scheduler safely.

This is the one module behind ``--executor process|dask``, ``--scheduler ADDRESS``,
``--jobs``, ``--insecure`` and ``--tls-ca-file/--tls-cert/--tls-key`` of ``slipcas study``,
``robustness``, ``analyze viability|basin`` and ``table`` (:func:`open_cluster`; the flags
themselves are declared once, in ``slipcas/cli/_cluster.py``), and behind ``executor=`` of
the Python APIs, which takes a ``concurrent.futures.Executor``, a ``distributed.Client`` or
a scheduler address (:func:`executor_from`).

Security
--------
Dask sends pickles, and unpickling runs code: whoever can reach an open scheduler port can
run programs on the scheduler, the workers and the client. So a ``tcp://`` address is used
only when its host is loopback, read from the literal text (``127.x.x.x``, ``::1``,
``localhost``); any other ``tcp://`` host is refused with :class:`InsecureScheduler`
*before* any name is resolved or any connection made, unless ``insecure=True``
(``--insecure``: the network is trusted, e.g. a private cluster network). ``tls://``
addresses need mutual TLS (``distributed.Security``: a CA, a certificate and its key; the
scheduler and every worker must present certificates signed by that CA).

Compiled pieces
---------------
Before a study's chunks are sent, the client has built (or found in its cache) every
compiled library; :func:`ship_compiled` registers a worker plugin that carries each
library's bytes and SHA-256 to every worker, including workers that join later (a worker
restarted after a crash). A worker checks the hash and installs the library into its own
private cache with the cache's lock, temporary name, atomic replace and record
(:func:`slipcas.backends.compiled.install_library`). A worker whose CPU differs from the
client's (the libraries are built with ``-march=native``) installs nothing, says so in its
log, and compiles for itself.
"""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import ipaddress
import os
import platform
import shlex
import sys
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator, Sequence

from slipcas._lazy import lazy_import
from slipcas.errors import ArgumentError, CompileError, SlipcasError

#: compiled libraries (casadi), loaded when a chunk is shipped: checking a scheduler
#: address or the cluster flags loads nothing
_compiled = lazy_import("slipcas.backends.compiled")

__all__ = ["InsecureScheduler", "ClusterLost", "Cluster", "is_loopback", "check_scheduler", "executor_from",
           "check_executor", "open_cluster", "ship_compiled", "install_shipped", "run_tasks",
           "lost_message"]

SCHEMES = ("tcp://", "tls://")


class InsecureScheduler(ArgumentError):
    """A scheduler address refused before any connection: a ``tcp://`` host that is not
    loopback without ``insecure``, another scheme, or ``tls://`` without its files."""


class ClusterLost(SlipcasError, RuntimeError):
    """The connection to the Dask scheduler was lost (killed, network), or a cell killed
    the workers that ran it; finished work is saved where the command saves it."""


# ---------------------------------------------------------------- addresses
def split_address(address: str) -> tuple[str, str, str]:
    """``(scheme, host, port)`` of ``tcp://HOST:PORT`` / ``tls://[IPV6]:PORT`` from the text
    alone (nothing is resolved); :class:`InsecureScheduler` for another scheme."""
    if not isinstance(address, str) or not address.startswith(SCHEMES):
        raise InsecureScheduler(f"scheduler address must start with tcp:// or tls://, got {address!r}")
    scheme, rest = address[:3], address[6:]
    rest = rest.split("/", 1)[0]
    if rest.startswith("["):
        host, _, tail = rest[1:].partition("]")
        port = tail[1:] if tail.startswith(":") else ""
    elif rest.count(":") == 1:
        host, port = rest.split(":")
    else:  # no port, or a bare IPv6 literal
        host, port = rest, ""
    if not host:
        raise InsecureScheduler(f"scheduler address {address!r} has no host")
    if port and not port.isdigit():
        raise InsecureScheduler(f"scheduler address {address!r}: port must be a number, got {port!r}")
    return scheme, host, port


def is_loopback(host: str) -> bool:
    """Whether ``host`` is loopback by its literal text: an IP literal in 127.0.0.0/8 or
    ``::1``, or the name ``localhost`` (no name is resolved)."""
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return host.lower().rstrip(".") == "localhost"


def check_scheduler(address: str, insecure: bool = False, tls: Sequence[str | None] = (None, None, None)) -> str:
    """Refuse an address that must not be used, before any connection (see the module
    docstring); return it unchanged.

    Parameters
    ----------
    address : str
        ``tcp://HOST:PORT`` or ``tls://HOST:PORT``.
    insecure : bool
        Allow a ``tcp://`` host that is not loopback.
    tls : (ca_file, cert, key)
        The mutual-TLS files; all three for ``tls://``, none for ``tcp://``.

    Raises
    ------
    InsecureScheduler
        An ``ArgumentError`` naming the CLI flags.
    """
    scheme, host, _ = split_address(address)
    given = [t for t in tls if t]
    if scheme == "tcp":
        if given:
            raise InsecureScheduler("--tls-ca-file/--tls-cert/--tls-key need a tls:// --scheduler address, "
                                    f"got {address}")
        if not is_loopback(host) and not insecure:
            raise InsecureScheduler(
                f"refusing --scheduler {address}: Dask sends pickles, which run as code, so anyone who can "
                f"reach an unencrypted tcp:// port can run programs on the client and the workers; use tls:// "
                "with --tls-ca-file --tls-cert --tls-key, or --insecure on a trusted network")
    elif len(given) != 3:
        missing = [f for f, t in zip(("--tls-ca-file", "--tls-cert", "--tls-key"), tls) if not t]
        raise InsecureScheduler(f"--scheduler {address}: tls:// needs mutual TLS; give {' '.join(missing)}")
    else:
        for flag, path in zip(("--tls-ca-file", "--tls-cert", "--tls-key"), tls):
            if not os.path.isfile(path):
                raise InsecureScheduler(f"{flag}: file {path} does not exist")
    return address


def security(tls: Sequence[str | None]):
    """``distributed.Security`` for mutual TLS from ``(ca_file, cert, key)``, or None."""
    if not any(tls):
        return None
    from distributed import Security

    ca, cert, key = tls
    return Security(tls_ca_file=ca, tls_client_cert=cert, tls_client_key=key, require_encryption=True)


# ---------------------------------------------------------------- executors
@dataclass
class Cluster:
    """What :func:`open_cluster` opened.

    Attributes
    ----------
    executor : concurrent.futures.Executor or None
        Where to submit cells; None: run them in this process.
    client : distributed.Client or None
        The Dask client when the executor is Dask's.
    where : str
        For messages: ``"this process"``, ``"2 processes"``, ``"Dask scheduler tcp://..."``.
    """

    executor: cf.Executor | None
    client: Any = None
    where: str = "this process"
    _close: list = field(default_factory=list, repr=False)


def _client_of(executor) -> Any:
    """The ``distributed.Client`` behind a Dask ``ClientExecutor``, else None."""
    client = getattr(executor, "_client", None)
    return client if type(client).__name__ == "Client" else None


#: seconds to wait for the scheduler (the TCP connection and, for tls://, the handshake)
CONNECT_TIMEOUT = 10.0


def _connect(address: str, tls=(None, None, None), timeout: float | None = None):
    from distributed import Client

    timeout = CONNECT_TIMEOUT if timeout is None else timeout
    try:
        return Client(address, security=security(tls), timeout=f"{timeout}s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
        reason = " ".join(str(exc).split()) or type(exc).__name__
        raise ClusterLost(f"cannot reach the Dask scheduler at {address} (--scheduler): {reason}") from None


def check_executor(executor) -> None:
    """Refuse an ``executor=`` that :func:`executor_from` would refuse, without connecting."""
    if executor is None or isinstance(executor, cf.Executor):
        return
    if isinstance(executor, str):
        check_scheduler(executor)
        return
    if not (type(executor).__name__ == "Client" and hasattr(executor, "get_executor")):
        raise ArgumentError(f"executor must be a concurrent.futures.Executor, a distributed.Client or a scheduler "
                            f"address, got {executor!r}")


def worker_count(executor) -> int | None:
    """Worker threads of a Dask ``executor`` (a Client or its executor) now, else None."""
    client = executor if type(executor).__name__ == "Client" else _client_of(executor)
    if client is None:
        return None
    try:
        return max(1, sum(w.get("nthreads", 1) for w in client.scheduler_info()["workers"].values()))
    except Exception:  # pragma: no cover - a client that cannot answer: the default applies
        return None


@contextlib.contextmanager
def executor_from(executor) -> Iterator[Cluster]:
    """The Python API's ``executor=``: None (the caller's default), a
    ``concurrent.futures.Executor`` (used as it is, never shut down), a
    ``distributed.Client`` (its executor; not closed) or a scheduler address (a loopback
    ``tcp://`` one; connected here and closed on exit; for another host pass a Client made
    with ``distributed.Security``).

    Raises
    ------
    InsecureScheduler
        An address that is not loopback ``tcp://`` (see :func:`check_scheduler`).
    ArgumentError
        Anything else.
    """
    if executor is None:
        yield Cluster(None)
        return
    if isinstance(executor, cf.Executor):
        client = _client_of(executor)
        yield Cluster(executor, client, "Dask" if client is not None else type(executor).__name__)
        return
    if isinstance(executor, str):
        check_scheduler(executor)
        client = _connect(executor)
        try:
            yield Cluster(client.get_executor(), client, f"Dask scheduler {executor}")
        finally:
            _close_client(client)
        return
    if type(executor).__name__ == "Client" and hasattr(executor, "get_executor"):
        yield Cluster(executor.get_executor(), executor, f"Dask scheduler {executor.scheduler.address}")
        return
    raise ArgumentError(f"executor must be a concurrent.futures.Executor, a distributed.Client or a scheduler "
                        f"address, got {executor!r}")


def _close_client(client) -> None:
    with contextlib.suppress(Exception):
        client.close(timeout=3)


@contextlib.contextmanager
def open_cluster(kind: str | None = "process", scheduler: str | None = None, jobs: int | None = 1,
                 insecure: bool = False, tls: Sequence[str | None] = (None, None, None)) -> Iterator[Cluster]:
    """Open the executor of the CLI's flags; close what was opened on exit.

    Parameters
    ----------
    kind : {"process", "dask"} or None
        ``process``: a process pool of ``jobs`` workers (``jobs`` 1: this process);
        ``dask``: the scheduler at ``scheduler``, or without one a ``LocalCluster`` of
        ``jobs`` worker processes (one thread each). None: ``dask`` with a scheduler,
        else ``process``.
    scheduler : str, optional
        ``tcp://`` or ``tls://`` address (checked by :func:`check_scheduler` first).
    jobs : int, optional
        Worker processes (default: all cores).
    insecure, tls
        See :func:`check_scheduler`.
    """
    kind = kind or ("dask" if scheduler else "process")
    jobs = int(jobs or os.cpu_count() or 1)
    if scheduler is not None:
        if kind != "dask":
            raise InsecureScheduler("--scheduler needs --executor dask (or no --executor)")
        check_scheduler(scheduler, insecure, tls)
        client = _connect(scheduler, tls)
        try:
            yield Cluster(client.get_executor(), client, f"Dask scheduler {scheduler}")
        finally:
            _close_client(client)
        return
    if kind == "dask":
        import logging

        from distributed import Client, LocalCluster

        lc = LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True, dashboard_address=":0",
                          silence_logs=logging.ERROR)
        client = Client(lc, set_as_default=False)
        try:
            yield Cluster(client.get_executor(), client, f"Dask LocalCluster of {jobs} workers")
        finally:
            _close_client(client)
            with contextlib.suppress(Exception):
                lc.close(timeout=5)
        return
    if jobs <= 1:
        yield Cluster(None)
        return
    pool = cf.ProcessPoolExecutor(max_workers=jobs)
    try:
        yield Cluster(pool, None, f"{jobs} processes")
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def run_tasks(fn: Callable, items: Sequence, executor: cf.Executor | None, bar=None,
              what: str = "cells", size: Callable | None = None) -> list:
    """``[fn(item) for item in items]``, on ``executor`` when given (results in order),
    updating the progress ``bar`` by ``size(item)`` (default 1) per finished item.
    ``executor`` is anything :func:`executor_from` takes (an executor, a
    ``distributed.Client``, a loopback scheduler address).

    Raises
    ------
    ClusterLost
        The scheduler connection was lost, or a worker pool died (nothing is saved: the
        commands that use this compute in memory).
    """
    if executor is not None and not isinstance(executor, cf.Executor):  # a Client or an address
        with executor_from(executor) as cl:
            return run_tasks(fn, items, cl.executor, bar, what, size)
    if executor is None:
        out = []
        for it in items:
            out.append(fn(it))
            if bar is not None:
                bar.update(size(it) if size else 1)
        return out
    client = _client_of(executor)
    if client is not None:
        ship_compiled(client)  # what this process compiled so far; the workers install it
    futures = {executor.submit(fn, it): i for i, it in enumerate(items)}
    results: list = [None] * len(items)
    try:
        for fut in cf.as_completed(futures):
            try:
                results[futures[fut]] = fut.result()
            except BaseException as exc:
                reason = lost_reason(exc)
                if reason is None:
                    raise
                raise ClusterLost(f"{reason}; the {what} were not finished; run the command again") from None
            if bar is not None:
                bar.update(size(items[futures[fut]]) if size else 1)
    finally:
        for fut in futures:
            fut.cancel()
    return results


def lost_reason(exc: BaseException) -> str | None:
    """Why a future failed when the executor (not the cell's code) failed: the scheduler
    connection lost, a dead process pool, a cell that killed its workers; else None."""
    if isinstance(exc, cf.CancelledError):
        return "lost the connection to the Dask scheduler (killed, or the network?)"
    if isinstance(exc, cf.process.BrokenProcessPool):
        return "a worker process died (killed or out of memory?)"
    name = type(exc).__name__
    if name == "KilledWorker":
        return f"a task killed every worker that ran it ({' '.join(str(exc).split())[:200]})"
    if name in ("CommClosedError", "FutureCancelledError"):
        return "lost the connection to the Dask scheduler (killed, or the network?)"
    return None


def lost_message(exc: SlipcasError, command: str, flags: Sequence[str]) -> str:
    """``str(exc)`` with its resume ``command`` extended by the cluster ``flags``."""
    text = str(exc)
    if flags and command and command in text:
        text = text.replace(command, command + " " + shlex.join(list(flags)))
    return text


# ---------------------------------------------------------------- compiled pieces
def _payload() -> list[dict]:
    entries = []
    for lib, name in _compiled.libraries_in_use():
        sha = _compiled.recorded_sha256(lib)
        if sha is None:
            continue
        entries.append(dict(file=lib.name, function=name, sha256=sha, data=lib.read_bytes(), host=_compiled.host_tag(),
                            machine=platform.machine()))
    return entries


def ship_compiled(client, entries: list[dict] | None = None) -> int:
    """Register (once per set of libraries) a worker plugin that installs the compiled
    libraries of this process (:func:`slipcas.backends.compiled.libraries_in_use`) on
    every worker, present and future; return how many libraries it carries."""
    import hashlib

    entries = _payload() if entries is None else entries
    if not entries:
        return 0
    key = hashlib.sha256("".join(sorted(e["sha256"] for e in entries)).encode()).hexdigest()[:16]
    client.register_plugin(_shipped_libraries_class()(entries), name=f"slipcas-compiled-{key}")
    return len(entries)


def _log(msg: str) -> None:
    import logging

    logging.getLogger("slipcas.cluster").info(msg)
    print(f"slipcas: {msg}", file=sys.stderr, flush=True)


def install_shipped(entries: list[dict], where: str = "this worker") -> list[str]:
    """Install shipped libraries into this machine's cache (see the module docstring);
    return the names installed now. A platform other than the sender's installs nothing
    (this machine compiles for itself); a library whose bytes do not match its SHA-256
    is refused. Each case is logged on stderr."""

    installed = []
    for e in entries:
        if e.get("host") != _compiled.host_tag() or e.get("machine") != platform.machine():
            _log(f"{where}: the shipped libraries were built for another platform ({e.get('machine')}, CPU tag "
                 f"{e.get('host')}; this is {platform.machine()}, CPU tag {_compiled.host_tag()}): compiling for itself")
            return installed
        try:
            _, new = _compiled.install_library(e["file"], e["data"], e["sha256"], e.get("function", ""))
        except CompileError as exc:
            _log(f"{where}: {exc}; it compiles that library for itself")
            continue
        if new:
            installed.append(e["file"])
    if installed:
        _log(f"{where}: installed {len(installed)} shipped compiled libraries (SHA-256 checked)")
    return installed


def _shipped_libraries_class() -> type:
    """The Dask worker plugin class that installs the client's compiled libraries on a
    worker's start (:func:`install_shipped`). Built on first use, so that importing this
    module does not import ``distributed`` (a second or more); pickled by reference as
    ``slipcas.cluster._ShippedLibraries`` (the module's ``__getattr__`` builds it there too)."""
    cls = globals().get("_ShippedLibraries")
    if cls is not None:
        return cls
    from distributed.diagnostics.plugin import WorkerPlugin

    class _ShippedLibraries(WorkerPlugin):
        idempotent = True

        def __init__(self, entries: list[dict]):
            self.entries = entries

        def setup(self, worker=None):
            install_shipped(self.entries, where=f"worker {getattr(worker, 'address', '?')}")

    _ShippedLibraries.__qualname__ = "_ShippedLibraries"
    globals()["_ShippedLibraries"] = _ShippedLibraries
    return _ShippedLibraries


def __getattr__(name: str):
    if name == "_ShippedLibraries":  # unpickling a plugin on a worker
        return _shipped_libraries_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

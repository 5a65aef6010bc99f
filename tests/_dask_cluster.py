"""A real Dask cluster on 127.0.0.1 for the tests: ``dask scheduler`` and ``dask worker``
processes (this Python, so this checkout's slipcas), random free ports, each worker with its
own HOME and SLIPCAS_CACHE as on separate machines. Every process is started in its own
process group and stopped (SIGTERM, then SIGKILL) by :meth:`LocalDask.stop`, which the
fixtures register as a finalizer, so a failing test leaves nothing running."""
from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

distributed = pytest.importorskip("distributed")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_port(port: int, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if proc.poll() is not None:
            raise RuntimeError(f"process exited with {proc.returncode} before listening on {port}")
        with socket.socket() as s:
            s.settimeout(0.5)
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    raise RuntimeError(f"nothing listens on 127.0.0.1:{port} after {timeout} s")


def stop(proc: subprocess.Popen, grace: float = 5.0) -> None:
    """Stop ``proc`` and its process group (it was started with a new session)."""
    if proc.poll() is not None:
        with_group(proc, signal.SIGKILL)
        return
    with_group(proc, signal.SIGTERM)
    try:
        proc.wait(grace)
    except subprocess.TimeoutExpired:
        with_group(proc, signal.SIGKILL)
        proc.wait(grace)


def with_group(proc: subprocess.Popen, sig) -> None:
    try:
        os.killpg(proc.pid, sig)  # the group id is the leader's pid (start_new_session)
    except (ProcessLookupError, PermissionError):
        pass


def _pythonpath() -> str:
    """The tests folder first: the tests' helper functions are sent by reference."""
    tests = str(Path(__file__).resolve().parent)
    return os.pathsep.join(p for p in (tests, os.environ.get("PYTHONPATH", "")) if p)


class LocalDask:
    """A scheduler and ``n`` workers; ``address``, ``workers`` (Popen), ``worker_env``."""

    def __init__(self, root: Path, n_workers: int = 2, scheme: str = "tcp", tls: dict | None = None,
                 worker_tls: list[dict | None] | None = None):
        self.root = Path(root)
        self.procs: list[subprocess.Popen] = []
        self.workers: list[subprocess.Popen] = []
        self.worker_env: list[dict] = []
        self.logs: list[Path] = []
        self.port = free_port()
        self.address = f"{scheme}://127.0.0.1:{self.port}"
        self.tls = tls or {}
        self.worker_tls = worker_tls
        self.n_workers = n_workers

    def _popen(self, args, env, log: Path) -> subprocess.Popen:
        fh = open(log, "wb")
        try:
            p = subprocess.Popen(args, env=env, stdout=fh, stderr=subprocess.STDOUT, start_new_session=True,
                                 cwd=self.root)
        finally:
            fh.close()
        self.procs.append(p)
        self.logs.append(log)
        return p

    def _tls_args(self, tls: dict | None, role: str) -> list[str]:
        if not tls:
            return []
        return ["--tls-ca-file", tls["ca"], "--tls-cert", tls["cert"], "--tls-key", tls["key"]]

    def start(self) -> "LocalDask":
        env = dict(os.environ, PYTHONUNBUFFERED="1", PYTHONPATH=_pythonpath())
        env.pop("SLIPCAS_CACHE", None)
        sched = self._popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                             "--port", str(self.port), "--no-dashboard", "--no-show",
                             *(["--protocol", "tls"] if self.address.startswith("tls") else []),
                             *self._tls_args(self.tls, "scheduler")],
                            env, self.root / "scheduler.log")
        self.scheduler = sched
        wait_port(self.port, sched)
        for i in range(self.n_workers):
            self.add_worker(i)
        return self

    def add_worker(self, i: int, tls: dict | None = None) -> subprocess.Popen:
        home = self.root / f"worker{i}_home"
        cache = self.root / f"worker{i}_cache"
        home.mkdir(exist_ok=True)
        env = dict(os.environ, HOME=str(home), SLIPCAS_CACHE=str(cache), PYTHONUNBUFFERED="1",
                   MPLBACKEND="Agg", PYTHONPATH=_pythonpath())
        wt = tls if tls is not None else (self.worker_tls[i] if self.worker_tls else self.tls)
        p = self._popen([sys.executable, "-m", "distributed.cli.dask_worker", self.address, "--nthreads", "1",
                         "--nworkers", "1", "--no-dashboard", "--host", "127.0.0.1", "--name", f"w{i}",
                         "--local-directory", str(self.root / f"worker{i}_scratch"),
                         *self._tls_args(wt, "worker")],
                        env, self.root / f"worker{i}.log")
        self.workers.append(p)
        self.worker_env.append(env)
        return p

    def client(self, **kw):
        sec = None
        if self.tls:
            sec = distributed.Security(tls_ca_file=self.tls["ca"], tls_client_cert=self.tls["cert"],
                                       tls_client_key=self.tls["key"], require_encryption=True)
        return distributed.Client(self.address, security=sec, timeout="30s", set_as_default=False, **kw)

    def wait_workers(self, n: int | None = None, timeout: float = 90.0) -> None:
        with self.client() as c:
            c.wait_for_workers(self.n_workers if n is None else n, timeout=timeout)

    def log(self, i: int) -> str:
        return (self.root / f"worker{i}.log").read_text(errors="replace")

    def stop(self) -> None:
        for p in reversed(self.procs):
            stop(p)

    @contextlib.contextmanager
    def running(self):
        """The cluster started with all its workers joined, stopped on leaving (also when
        the body fails)."""
        self.root.mkdir(parents=True, exist_ok=True)
        try:
            self.start()
            self.wait_workers()
            yield self
        finally:
            self.stop()

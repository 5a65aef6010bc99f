"""The systematic simulation studies of thesis sections 3.2.2-3.2.4 and 3.3.2-3.3.4.

:func:`run_study` runs every configuration (``nonadaptive``, ``aas``, ``esm``, ``exact``)
over a grid of goals ``z*`` (m), ``ydot*`` (m/s), true ``k`` (N/m), ``d`` (N s/m) (Table
3.1 / 3.3 ranges) and initial estimate deviations ``k_hat0/k``, ``d_hat0/d`` in
[0.8, 1.2]; each run starts at the goal apex and goes until steady state or a stride cap
(:mod:`slipcas.control.studies.engine`), giving ``SSE_a``, ``SSE_k``, ``SSE_d``
(3.13)-(3.15) in percent.

Work is split into chunks (:class:`~slipcas.control.studies.engine.ChunkTask`) run by any
``concurrent.futures.Executor`` — by default a process pool on all cores; pass
``executor=distributed.Client(...).get_executor()`` to run on a Dask cluster. Each
finished chunk is appended to ``runs.csv`` and recorded in ``done.txt``; a rerun with the
same arguments skips finished chunks (an interrupted study resumes where it stopped) and
gives the same table, because the table is computed from the rows sorted by run.

Resuming trusts nothing: a chunk counts as done only if ``done.txt`` lists it with the
SHA-256 of its rows as written *and* ``runs.csv`` holds exactly its runs, each once and
complete, with that checksum. Edited values (a changed cell) are named in a
:class:`StudyRowsEdited` warning and in the table text, and their chunks computed again. Rows of other chunks,
duplicates, a truncated last line (no newline) and malformed rows are dropped, and
chunks whose rows are missing (``runs.csv`` deleted or truncated) are computed again.

One study at a time per folder: ``run_study`` holds an exclusive ``fcntl.flock`` on
``OUT/.lock`` while it runs (released when the process ends, even if killed); a second
study on the same folder raises :class:`StudyFolderBusy` at once. A worker process that
dies (killed, out of memory) raises :class:`StudyWorkerDied` after the finished chunks
are saved; its message holds the command that resumes.
"""
from __future__ import annotations

import concurrent.futures as cf
import csv
import errno
import fcntl
import hashlib
import io
import json
import os
import shlex
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from slipcas.backends.compiled import compiler
from slipcas.cluster import check_executor, executor_from, lost_reason, ship_compiled, worker_count
from slipcas.control.studies.engine import (
    ESTIMATE_TOL,
    PLANT_STEPS,
    STEADY_TOL,
    ChunkTask,
    make_model,
    pieces,
    run_chunk,
)
from slipcas.control.studies.report import plot_study, summarize, write_outputs
from slipcas.errors import ArgumentError, SlipcasError
from slipcas.figures import short_repr
from slipcas.models.base import HopperModel
from slipcas.models.registry import model_class, model_names
from slipcas.progress import Progress

__all__ = ["SIZES", "CONFIG_NAMES", "COLUMNS", "grid_axes", "grid_params", "run_study", "StudyResult",
           "StudyFolderBusy", "StudyWorkerDied", "StudyRowsEdited", "resume_command"]

#: grid sizes: points along z*, ydot*, k, d, k_dev, d_dev
SIZES: dict[str, tuple[int, int, int, int, int, int]] = {
    "smoke": (2, 1, 2, 1, 2, 2),  # 16 runs per configuration, CI
    "small": (3, 3, 3, 3, 5, 5),  # 2,025 runs per configuration
    "full": (7, 7, 9, 9, 9, 9),  # 321,489 runs per configuration (thesis Table 3.2)
}
CONFIG_NAMES = ("nonadaptive", "aas", "esm", "exact")
DEVIATION = (0.8, 1.2)
#: columns of runs.csv (errors in percent, deviations as ratios, SI otherwise)
COLUMNS = ["config", "index", "chunk", "z_goal", "ydot_goal", "k", "d", "k_dev", "d_dev", "sse_a", "sse_k",
           "sse_d", "strides", "status", "z", "ydot", "k_hat", "d_hat", "infeasible", "damped", "skipped"]
RUNS_CSV = "runs.csv"
DONE = "done.txt"
META = "study.json"
LOCK = ".lock"


class StudyFolderBusy(SlipcasError, RuntimeError):
    """Another process runs a study in the same output folder (it holds ``OUT/.lock``)."""


class StudyWorkerDied(SlipcasError, RuntimeError):
    """A worker process died (killed, out of memory) or the Dask scheduler was lost;
    finished chunks are saved.

    Attributes
    ----------
    command : str
        The ``slipcas study ...`` command that resumes the study.
    """

    def __init__(self, message: str, command: str):
        super().__init__(message)
        self.command = command


def grid_axes(model, size: str | Sequence[int]) -> list[np.ndarray]:
    """The six grid axes: ``z*`` (m), ``ydot*`` (m/s), ``k`` (N/m), ``d`` (N s/m) over the
    model's Table 3.1 / 3.3 ranges and ``k_dev``, ``d_dev`` over [0.8, 1.2]; a single
    point sits in the middle of its range."""
    if isinstance(size, str) and size not in SIZES:
        raise ValueError(f"size must be one of {list(SIZES)} or six positive counts, got {size!r}")
    counts = SIZES[size] if isinstance(size, str) else tuple(int(c) for c in size)
    if len(counts) != 6 or min(counts) < 1:
        raise ValueError(f"size must be one of {list(SIZES)} or six positive counts, got {size!r}")
    r = model.ranges
    ranges = [r["z"], r["ydot"], r["k"], r["d"], DEVIATION, DEVIATION]
    return [np.linspace(lo, hi, n) if n > 1 else np.array([(lo + hi) / 2]) for (lo, hi), n in zip(ranges, counts)]


def grid_params(axes: Sequence[np.ndarray], index: np.ndarray) -> np.ndarray:
    """Rows ``[z*, ydot*, k, d, k_dev, d_dev]`` of the runs ``index`` (C order of the axes)."""
    sub = np.unravel_index(np.asarray(index, dtype=np.int64), [len(a) for a in axes])
    return np.column_stack([a[s] for a, s in zip(axes, sub)])


@dataclass
class StudyResult:
    """What :func:`run_study` produced.

    Attributes
    ----------
    out : pathlib.Path
        Folder with ``runs.csv``, ``table.txt``, ``table.csv`` and the figures.
    rows : dict
        Every run, columns of :data:`COLUMNS` as numpy arrays, sorted by configuration
        and run number.
    table : list of dict
        Per configuration: counts by status and mean/std of each measure (converged runs).
    text : str
        The table printed next to the thesis' values.
    wall_time : float
        Seconds spent in this call (not counting resumed chunks).
    runs_done : int
        Runs computed in this call.
    figures : list of pathlib.Path
    model : str
        The model's name (``"slip"``, ``"tdslip"``).
    """

    out: Path
    rows: dict
    table: list
    text: str
    wall_time: float
    runs_done: int
    figures: list
    model: str = ""

    def __repr__(self) -> str:
        return short_repr(self, ["model", "out", "runs_done", "wall_time"])

    def plot(self, folder: str | Path | None = None) -> list[Path]:
        """Draw the study's figures (Fig. 3.4/3.8, 3.11/3.15): steady-state tracking and
        estimation errors (%) against the initial ``k`` and ``d`` deviation, mean ± std over
        converged runs; ``fig_tracking.png`` and ``fig_estimation.png``, each written
        all-or-nothing.

        Parameters
        ----------
        folder : str or path-like, optional
            Where to write them; default :attr:`out`. It must exist.

        Returns
        -------
        list of pathlib.Path
            The files written.

        Raises
        ------
        slipcas.ArgumentError
            A ValueError naming ``folder`` if it is not an existing folder.
        """
        target = Path(self.out if folder is None else folder)
        if not target.is_dir():
            raise ArgumentError(f"folder {str(target)!r}: not an existing folder")
        return plot_study(target, self.model, self.rows, [e["config"] for e in self.table])


def _meta(model_name: str, size, configs, max_strides, chunk_size, width, sample, seed, tol, estimate_tol,
          gain) -> dict[str, Any]:
    return {"model": model_name, "size": size if isinstance(size, str) else list(size), "configs": list(configs),
            "max_strides": int(max_strides), "chunk_size": int(chunk_size), "width": int(width),
            "sample": None if sample is None else int(sample), "seed": int(seed), "tol": float(tol),
            "estimate_tol": float(estimate_tol), "gain": float(gain), "plant_steps": PLANT_STEPS,
            "initial_apex": "goal"}


def _model_spec(model) -> tuple[str, tuple]:
    """``(name, constants)`` of a study's model: a registered name (default constants,
    ``()``) or a :class:`HopperModel` instance of a registered class (its ``m``, ``rho0``,
    ``g``, which the worker processes rebuild it from)."""

    def model_registered(name):
        return model_class(name) if name in model_names() else None

    if isinstance(model, HopperModel):
        if model_registered(model.name) is not type(model):
            raise ArgumentError(f"model {model!r}: register its class (slipcas.models.register_model) so that "
                                "the study's worker processes can rebuild it")
        return model.name, tuple(sorted(dict(m=model.m, rho0=model.rho0, g=model.g).items()))
    if not isinstance(model, str):
        raise ArgumentError(f"model must be a HopperModel or a registered model name, got {model!r}")
    model_class(model)  # ArgumentError naming the known models
    return model, ()


def _select(n_grid: int, sample: int | None, seed: int) -> np.ndarray:
    if sample is None or sample >= n_grid:
        return np.arange(n_grid)
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(n_grid, size=int(sample), replace=False))


def _tasks(model_name, configs, axes, runs, chunk_size, opts) -> list[ChunkTask]:
    """Chunks of every configuration, interleaved; chunk ``c`` holds every
    ``n_chunks``-th run, so each chunk (and any finished subset) spreads over the grid."""
    n_chunks = max(1, -(-len(runs) // chunk_size))
    tasks = []
    for c in range(n_chunks):
        idx = runs[c::n_chunks]
        for config in configs:
            tasks.append(ChunkTask(model_name, config, c, idx, grid_params(axes, idx), **opts))
    return tasks


def _chunk_key(config: str, chunk: int) -> str:
    return f"{config}:{chunk}"


def _format(v) -> str:
    if isinstance(v, (float, np.floating)):
        return "" if not np.isfinite(v) else repr(float(v))
    return str(v)


class StudyRowsEdited(SlipcasError, UserWarning):
    """Rows of ``runs.csv`` no longer match the checksum recorded when they were written
    (edited by hand or by a tool); their chunks were computed again."""


def _rows_digest(rows: Sequence[Sequence[str]]) -> str:
    """SHA-256 (hex, 16 digits) of a chunk's runs.csv rows as text, sorted by run index."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(sorted(rows, key=lambda r: int(r[1])))
    return hashlib.sha256(buf.getvalue().encode()).hexdigest()[:16]


def _append_chunk(out: Path, task: ChunkTask, res: dict) -> int:
    """Append a chunk's rows to runs.csv, then its key to done.txt (both flushed)."""
    params = task.params
    lines = []
    for j, i in enumerate(res["index"]):
        row = [task.config, int(i), task.chunk, *params[j, :6], res["sse_a"][j], res["sse_k"][j], res["sse_d"][j],
               int(res["strides"][j]), res["status"][j], res["z"][j], res["ydot"][j], res["k_hat"][j],
               res["d_hat"][j], int(res["infeasible"][j]), int(res["damped"][j]), int(res["skipped"][j])]
        lines.append(row)
    path = out / RUNS_CSV
    with open(path, "a", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        for row in lines:
            w.writerow([_format(v) for v in row])
        fh.flush()
        os.fsync(fh.fileno())
    with open(out / DONE, "a") as fh:
        fh.write(f"{_chunk_key(task.config, task.chunk)} {_rows_digest([[_format(v) for v in r] for r in lines])}\n")
        fh.flush()
        os.fsync(fh.fileno())
    return len(lines)


def _read_meta(out: Path) -> dict | None:
    path = out / META
    if not path.exists():
        return None
    try:
        old = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path} is damaged ({exc}); remove the folder {out} or use another --out") from None
    if not isinstance(old, dict):
        raise ValueError(f"{path} is damaged (not a JSON object); remove the folder {out} or use another --out")
    return old


def _complete_lines(path: Path) -> list[str]:
    """Lines of a text file, without a last line cut short (no final newline)."""
    if not path.exists():
        return []
    text = path.read_text(errors="replace")
    lines = text.split("\n")
    return lines[:-1]  # the part after the last newline is empty or a truncated line


def _valid_row(row: list[str]) -> bool:
    """Every field of a runs.csv row parses as its column's type."""
    if len(row) != len(COLUMNS):
        return False
    try:
        for name, v in zip(COLUMNS, row):
            if name in ("config", "status"):
                continue
            if name in ("index", "chunk", "strides", "infeasible", "damped", "skipped"):
                int(v)
            elif v != "":
                float(v)
    except ValueError:
        return False
    return row[0] in CONFIG_NAMES


def _resume(out: Path, meta: dict, tasks: Sequence[ChunkTask]) -> tuple[set[str], list[str]]:
    """``(done, edited)``: finished chunk keys of an earlier run with the same arguments,
    checked against ``runs.csv`` (a chunk is done only if ``done.txt`` lists it and
    ``runs.csv`` holds each of its runs exactly once with the checksum ``done.txt``
    recorded), and the keys of complete chunks whose rows fail their checksum (edited).
    Rewrites ``runs.csv`` with the rows of the done chunks only (one per run) and
    ``done.txt`` with their keys and checksums."""
    old = _read_meta(out)
    meta_path = out / META
    if old is not None and old != meta:
        raise ValueError(f"{out} holds a study with other arguments ({old}); use another --out or remove it")
    if old is None:
        for name in (RUNS_CSV, DONE):
            if (out / name).exists():
                (out / name).unlink()
        tmp = meta_path.with_suffix(".tmp")
        tmp.write_text(json.dumps(meta, indent=1))
        os.replace(tmp, meta_path)
    expected = {_chunk_key(t.config, t.chunk): {int(i) for i in t.index} for t in tasks}
    digests: dict[str, str | None] = {}
    for line in _complete_lines(out / DONE):
        parts = line.split()
        if parts and parts[0] in expected:
            digests[parts[0]] = parts[1] if len(parts) == 2 else None
    listed = set(digests)
    rows: dict[str, dict[int, list[str]]] = {key: {} for key in listed}
    path = out / RUNS_CSV
    for row in csv.reader(_complete_lines(path)[1:]):
        if not _valid_row(row):
            continue
        key = _chunk_key(row[0], int(row[2]))
        i = int(row[1])
        if key in rows and i in expected[key]:
            rows[key].setdefault(i, row)  # a duplicated run keeps its first row
    complete = {key for key in listed if set(rows[key]) == expected[key]}
    done = {key for key in complete if digests[key] == _rows_digest(list(rows[key].values()))}
    edited = sorted(complete - done)
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(COLUMNS)
        for key in sorted(done):
            w.writerows(rows[key][i] for i in sorted(rows[key]))
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    tmp = (out / DONE).with_suffix(".tmp")
    tmp.write_text("".join(f"{key} {digests[key]}\n" for key in sorted(done)))
    os.replace(tmp, out / DONE)
    return done, edited


def _lock(out: Path):
    """Take the folder's exclusive lock (an open file; closing it releases the lock)."""
    fh = open(out / LOCK, "a+")
    try:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        fh.close()
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            raise StudyFolderBusy(f"another study is running in {out} (it holds {out / LOCK}); "
                                  "wait for it to finish or use another --out") from None
        raise
    return fh


def resume_command(meta: dict, out: Path) -> str:
    """The ``slipcas study`` command line that resumes the study of ``meta`` in ``out``
    (``--chunk-size`` explicit, so a different ``--jobs`` resumes the same chunks)."""
    if not isinstance(meta["size"], str):
        return (f"run_study({meta['model']!r}, {meta['size']!r}, configs={meta['configs']!r}, out={str(out)!r}, "
                f"chunk_size={meta['chunk_size']}, max_strides={meta['max_strides']}, sample={meta['sample']!r}, "
                f"seed={meta['seed']})")
    parts = ["slipcas", "study", "--model", meta["model"], "--size", meta["size"], "--out", str(out),
             "--chunk-size", str(meta["chunk_size"]), "--max-strides", str(meta["max_strides"])]
    if list(meta["configs"]) != list(CONFIG_NAMES):
        parts += ["--configs", *meta["configs"]]
    if meta["sample"] is not None:
        parts += ["--sample", str(meta["sample"]), "--seed", str(meta["seed"])]
    return shlex.join(parts)


TEXT_COLUMNS = ("config", "status")
INT_COLUMNS = ("index", "chunk", "strides", "infeasible", "damped", "skipped")


def _sorted_rows(cols: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Columns sorted by configuration order, then run number."""
    order = {c: i for i, c in enumerate(CONFIG_NAMES)}
    rank = np.array([order.get(c, 99) for c in cols["config"]], dtype=np.int64)
    perm = np.lexsort((np.asarray(cols["index"], dtype=np.int64), rank))
    return {name: np.asarray(col)[perm] for name, col in cols.items()}


def rows_of_chunks(chunks: Sequence[tuple[ChunkTask, dict]]) -> dict[str, np.ndarray]:
    """The rows :func:`read_runs` reads back from ``runs.csv`` after these chunks were
    appended (``(task, run_chunk(task))`` pairs), built in memory: the same columns, types
    and values (floats round-trip through the CSV's ``repr``; a non-finite one is written
    empty and read as NaN), sorted the same way."""
    cols: dict[str, list] = {name: [] for name in COLUMNS}
    for task, res in chunks:
        n = len(res["index"])
        params = np.asarray(task.params, dtype=float)
        cols["config"].append(np.full(n, task.config, dtype=object))
        cols["index"].append(np.asarray(res["index"], dtype=np.int64))
        cols["chunk"].append(np.full(n, task.chunk, dtype=np.int64))
        for j, name in enumerate(("z_goal", "ydot_goal", "k", "d", "k_dev", "d_dev")):
            cols[name].append(params[:n, j])
        for name in ("sse_a", "sse_k", "sse_d", "z", "ydot", "k_hat", "d_hat"):
            cols[name].append(np.asarray(res[name], dtype=float))
        for name in ("strides", "infeasible", "damped", "skipped"):
            cols[name].append(np.asarray(res[name], dtype=np.int64))
        cols["status"].append(np.array(res["status"], dtype=object))
    out: dict[str, np.ndarray] = {}
    for name in COLUMNS:
        if name in TEXT_COLUMNS:
            out[name] = np.concatenate(cols[name]) if cols[name] else np.zeros(0, dtype=object)
        elif name in INT_COLUMNS:
            out[name] = np.concatenate(cols[name]) if cols[name] else np.zeros(0, dtype=int)
        else:
            v = np.concatenate(cols[name]) if cols[name] else np.zeros(0)
            out[name] = np.where(np.isfinite(v), v, np.nan)
    return _sorted_rows(out)


def read_runs(path) -> dict[str, np.ndarray]:
    """``runs.csv`` as columns (numpy arrays), sorted by configuration order and run."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    cols: dict[str, np.ndarray] = {}
    for name in COLUMNS:
        vals = [r[name] for r in rows]
        if name in TEXT_COLUMNS:
            cols[name] = np.array(vals, dtype=object)
        elif name in INT_COLUMNS:
            cols[name] = np.array([int(v) for v in vals], dtype=int)
        else:
            cols[name] = np.array([float(v) if v != "" else np.nan for v in vals])
    return _sorted_rows(cols)


def _prepare(model_name: str, configs, width: int, compiled: bool, gain: float, constants=()) -> None:
    """Build (and compile) every configuration's pieces in this process first, so worker
    processes load the compiled libraries from the disk cache instead of racing to build them."""
    for config in configs:
        pieces(model_name, config, width, compiled, gain, constants)


def run_study(
    model: str = "slip",
    size: str | Sequence[int] = "small",
    configs: Sequence[str] | None = None,
    out: str | os.PathLike | None = None,
    jobs: int | None = None,
    executor: cf.Executor | None = None,
    chunk_size: int | None = None,
    width: int = 64,
    max_strides: int = 60,
    compiled: bool | str = "auto",
    sample: int | None = None,
    seed: int = 0,
    tol: float = STEADY_TOL,
    estimate_tol: float = ESTIMATE_TOL,
    gain: float = 0.5,
    progress: bool | str = True,
    figures: bool = True,
    max_chunks: int | None = None,
    warm_start: bool = True,
    ship: bool = True,
) -> StudyResult:
    """Run (or resume) a study and write its CSV, table and figures.

    Parameters
    ----------
    model : HopperModel or str
        A model instance (its constants are used by every worker) or a registered model
        name with its default constants: ``"slip"`` (:class:`~slipcas.Slip`, Table 3.1),
        ``"tdslip"`` (:class:`~slipcas.TdSlip`, Table 3.3).
    size : {"smoke", "small", "full"} or six counts
        Grid (:data:`SIZES`): points along ``z*``, ``ydot*``, ``k``, ``d``, ``k_dev``, ``d_dev``.
    configs : sequence of str, optional
        Subset of :data:`CONFIG_NAMES` (default all four).
    out : path, optional
        Output folder (default ``study_<model>_<size>``). An existing folder of the same
        study is resumed.
    jobs : int, optional
        Worker processes of the default executor (default: all cores; on a Dask cluster: its
        worker threads, for the default chunk size); 1 runs in this process.
    executor : concurrent.futures.Executor, distributed.Client or str, optional
        Runs the chunks instead: an executor (e.g. ``distributed.Client().get_executor()``;
        not shut down), a ``distributed.Client`` (not closed) or a loopback ``tcp://``
        scheduler address (connected and closed here; any other host: pass a Client made
        with ``distributed.Security``, see :mod:`slipcas.cluster`). On Dask, a lost worker's
        chunks run again elsewhere; a lost scheduler raises :class:`StudyWorkerDied`.
    chunk_size : int, optional
        Runs per chunk (default: about 8 chunks per worker and configuration, 64-1024 runs).
    width : int
        Lock-step slots per chunk.
    max_strides : int
        Stride cap per run.
    compiled : True, False or "auto"
        Compile the batched Functions to C; "auto": when the grid has over 200 runs and a
        C compiler exists (compiling all configurations once takes about two minutes;
        libraries are cached on disk).
    sample : int, optional
        Run only this many grid points, drawn without replacement with ``seed``.
    seed : int
        Seed of ``sample``.
    tol, estimate_tol : float
        Steady-state tolerances (:func:`~slipcas.control.studies.engine.is_steady`).
    gain : float
        ``K_e`` of (3.8).
    progress : bool or "force"
        Progress bar with rate and time left on stderr ("force": also when stderr is not
        a terminal, one line every 30 s, for logs).
    figures : bool
        Write the figures.
    max_chunks : int, optional
        Stop after this many chunks (for tests of resuming; the study stays incomplete).
    warm_start : bool
        Warm-start each deadbeat solve from the run's previous stride (default True, as
        :class:`~slipcas.control.AdaptiveController`); False: every solve from the energy
        seed (recorded in ``study.json``; for measuring the warm start).
    ship : bool
        On Dask with ``compiled``: send this process's compiled libraries to the workers
        (:func:`slipcas.cluster.ship_compiled`; default True); False: each worker finds or
        compiles them itself (for measuring the difference).

    Returns
    -------
    StudyResult

    Raises
    ------
    ValueError
        Bad arguments; ``out`` is a file, or holds a study with other arguments.
    StudyFolderBusy
        Another process runs a study in ``out`` (checked before any work).
    StudyWorkerDied
        A worker process of the pool died, or the connection to the Dask scheduler was
        lost; finished chunks are saved, the message (and ``.command``) gives the command
        that resumes.
    slipcas.cluster.InsecureScheduler
        ``executor`` is an address that is not loopback ``tcp://`` (nothing is done).
    """
    check_executor(executor)  # an unsafe address is refused before anything is written
    model, constants = _model_spec(model)
    configs = list(CONFIG_NAMES if configs is None else configs)
    for c in configs:
        if c not in CONFIG_NAMES:
            raise ValueError(f"config must be among {list(CONFIG_NAMES)}, got {c!r}")
    m = make_model(model, constants)
    axes = grid_axes(m, size)
    n_grid = int(np.prod([len(a) for a in axes]))
    runs = _select(n_grid, sample, seed)
    if jobs is None and executor is not None:
        jobs = worker_count(executor)  # a Dask cluster: its workers set the default chunk size
    jobs = int(jobs or os.cpu_count() or 1)
    if chunk_size is None:
        chunk_size = int(np.clip(len(runs) // (8 * jobs), 64, 1024))
        chunk_size = min(chunk_size, max(len(runs), 1))
    width = int(min(width, chunk_size))
    if compiled == "auto":
        try:
            compiler()
            compiled = len(runs) > 200 and os.environ.get("SLIPCAS_NO_COMPILE", "") in ("", "0")
        except RuntimeError:
            compiled = False
    compiled = bool(compiled)
    out = Path(out or f"study_{model}_{size if isinstance(size, str) else 'custom'}")
    if out.exists() and not out.is_dir():
        raise ValueError(f"out {out} is a file, not a folder")
    out.mkdir(parents=True, exist_ok=True)
    lock = _lock(out)
    try:
        with executor_from(executor) as cluster:
            return _run_locked(out, model, size, configs, axes, runs, jobs, cluster.executor, chunk_size, width,
                               max_strides, compiled, sample, seed, tol, estimate_tol, gain, progress, figures,
                               max_chunks, constants, bool(warm_start), cluster.client, bool(ship))
    finally:
        lock.close()


@dataclass
class _Plan:
    """What a (resumed) study still has to do: every chunk, the chunks left, the runs done
    earlier, the study's meta and a note on edited rows (``""``: none)."""

    meta: dict
    all_tasks: list
    tasks: list
    resumed: int
    note: str


def _plan(out, model, size, configs, axes, runs, chunk_size, width, max_strides, compiled, sample, seed, tol,
          estimate_tol, gain, max_chunks, constants, warm_start) -> _Plan:
    """The study's meta and chunks, checked against what ``out`` already holds (:func:`_resume`)."""
    meta = _meta(model, size, configs, max_strides, chunk_size, width, sample, seed, tol, estimate_tol, gain)
    if constants:  # only for a model instance: folders of the default models keep their meta
        meta["constants"] = dict(constants)
    if not warm_start:  # the default keeps the meta of earlier folders
        meta["warm_start"] = False
    opts = dict(max_strides=int(max_strides), width=width, compiled=compiled, tol=tol, estimate_tol=estimate_tol,
                gain=gain, constants=tuple(constants), warm_start=bool(warm_start))
    all_tasks = _tasks(model, configs, axes, runs, chunk_size, opts)
    done, edited = _resume(out, meta, all_tasks)
    note = ""
    if edited:
        note = (f"note: runs.csv rows of chunk(s) {', '.join(edited)} were edited since they were written "
                f"(checksum mismatch); recomputed them")
        warnings.warn(f"{out / RUNS_CSV}: rows of chunk(s) {', '.join(edited)} were edited since they were "
                      f"written (their checksum in {DONE} does not match); computing them again",
                      StudyRowsEdited, stacklevel=4)
    left = [t for t in all_tasks if _chunk_key(t.config, t.chunk) not in done]
    resumed = len(runs) * len(configs) - sum(len(t.index) for t in left)
    tasks = left if max_chunks is None else left[:max_chunks]
    return _Plan(meta, all_tasks, tasks, resumed, note)


class _Saver:
    """Appends each finished chunk to ``runs.csv`` and keeps its rows for the table."""

    def __init__(self, out: Path, bar):
        self.out, self.bar = out, bar
        self.computed: list[tuple[ChunkTask, dict]] = []
        self.runs_done = 0

    def save(self, task: ChunkTask, result: dict) -> None:
        n = _append_chunk(self.out, task, result)
        self.computed.append((task, result))
        self.runs_done += n
        self.bar.update(n)


def _run_pool(executor, tasks, saver: _Saver) -> str | None:
    """Run ``tasks`` on ``executor``, saving each chunk as it finishes; the reason the pool
    or the scheduler was lost (None: every chunk finished)."""
    futures = {executor.submit(run_chunk, t): t for t in tasks}
    pending = set(futures)
    broken = None
    while pending:
        finished, pending = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
        for fut in finished:
            try:
                result = fut.result()
            except BaseException as exc:
                why = lost_reason(exc)
                if why is None:
                    raise
                broken = why
                if not isinstance(exc, cf.process.BrokenProcessPool):
                    pending = set()  # the scheduler is gone: save what is done and stop
                continue  # a broken pool: its other futures fail at once too
            saver.save(futures[fut], result)
    return broken


def _compute(plan: _Plan, saver: _Saver, model, jobs, executor, width, compiled, gain, constants, client,
             ship) -> None:
    """Run the plan's chunks (in this process, the given executor or an own process pool).

    Raises
    ------
    StudyWorkerDied
        The pool or the scheduler was lost (the finished chunks are saved).
    """
    if compiled:
        _prepare(model, sorted({t.config for t in plan.tasks}), width, compiled, gain, constants)
        if client is not None and ship:
            ship_compiled(client)  # the workers install these instead of compiling them
    if executor is None and jobs <= 1:
        for t in plan.tasks:
            saver.save(t, run_chunk(t))
        return
    own = cf.ProcessPoolExecutor(max_workers=jobs) if executor is None else None
    try:
        broken = _run_pool(executor if own is None else own, plan.tasks, saver)
    finally:
        if own is not None:
            own.shutdown(wait=True, cancel_futures=True)
    if broken is not None:
        saved = plan.resumed + saver.runs_done
        total = sum(len(t.index) for t in plan.all_tasks)
        cmd = resume_command(plan.meta, saver.out)
        raise StudyWorkerDied(f"{broken}; {saved} of {total} runs are saved in {saver.out}; resume with: {cmd}",
                              cmd) from None


def _run_locked(out, model, size, configs, axes, runs, jobs, executor, chunk_size, width, max_strides, compiled,
                sample, seed, tol, estimate_tol, gain, progress, figures, max_chunks,
                constants=(), warm_start=True, client=None, ship=True) -> StudyResult:
    plan = _plan(out, model, size, configs, axes, runs, chunk_size, width, max_strides, compiled, sample, seed,
                 tol, estimate_tol, gain, max_chunks, constants, warm_start)
    t0 = time.perf_counter()
    label = f"study {model} {size if isinstance(size, str) else 'custom'}"
    if plan.resumed:
        label += f" (resumed, {plan.resumed} runs already done)"
    with Progress(sum(len(t.index) for t in plan.tasks), label=label, enabled=bool(progress),
                  force=progress == "force", min_interval=0.25 if progress != "force" else 30.0) as bar:
        saver = _Saver(out, bar)
        if plan.tasks:
            _compute(plan, saver, model, jobs, executor, width, compiled, gain, constants, client, ship)
    wall = time.perf_counter() - t0
    # the table from the rows: in memory when this call computed every chunk (the same
    # rows as runs.csv holds, rows_of_chunks), else read back (a resumed study)
    computed = saver.computed
    rows = rows_of_chunks(computed) if len(computed) == len(plan.all_tasks) else read_runs(out / RUNS_CSV)
    table = summarize(rows, configs)
    text, figs = write_outputs(out, model, size, rows, table, figures=figures, total_runs=len(runs))
    if plan.note:
        text = plan.note + "\n\n" + text
    return StudyResult(out=out, rows=rows, table=table, text=text, wall_time=wall, runs_done=saver.runs_done,
                       figures=figs, model=model)

"""The systematic simulation studies of thesis sections 3.2.2-3.2.4 and 3.3.2-3.3.4.

:func:`run_study` runs every configuration (``nonadaptive``, ``aas``, ``esm``, ``exact``)
over a grid of goals ``z*`` (m), ``ydot*`` (m/s), true ``k`` (N/m), ``d`` (N s/m) (Table
3.1 / 3.3 ranges) and initial estimate deviations ``k_hat0/k``, ``d_hat0/d`` in
[0.8, 1.2]; each run starts at the goal apex and goes until steady state or a stride cap
(:mod:`slipcas.control.study_engine`), giving ``SSE_a``, ``SSE_k``, ``SSE_d``
(3.13)-(3.15) in percent.

Work is split into chunks (:class:`~slipcas.control.study_engine.ChunkTask`) run by any
``concurrent.futures.Executor`` — by default a process pool on all cores; pass
``executor=distributed.Client(...).get_executor()`` to run on a Dask cluster. Each
finished chunk is appended to ``runs.csv`` and recorded in ``done.txt``; a rerun with the
same arguments skips finished chunks (an interrupted study resumes where it stopped) and
gives the same table, because the table is computed from the rows sorted by run.
"""
from __future__ import annotations

import concurrent.futures as cf
import csv
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from slipcas.control.study_engine import ESTIMATE_TOL, PLANT_STEPS, STEADY_TOL, ChunkTask, run_chunk

__all__ = ["SIZES", "CONFIG_NAMES", "COLUMNS", "grid_axes", "grid_params", "run_study", "StudyResult"]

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
    """

    out: Path
    rows: dict
    table: list
    text: str
    wall_time: float
    runs_done: int
    figures: list


def _meta(model_name: str, size, configs, max_strides, chunk_size, width, sample, seed, tol, estimate_tol,
          gain) -> dict[str, Any]:
    return {"model": model_name, "size": size if isinstance(size, str) else list(size), "configs": list(configs),
            "max_strides": int(max_strides), "chunk_size": int(chunk_size), "width": int(width),
            "sample": None if sample is None else int(sample), "seed": int(seed), "tol": float(tol),
            "estimate_tol": float(estimate_tol), "gain": float(gain), "plant_steps": PLANT_STEPS,
            "initial_apex": "goal"}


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
        fh.write(_chunk_key(task.config, task.chunk) + "\n")
        fh.flush()
        os.fsync(fh.fileno())
    return len(lines)


def _resume(out: Path, meta: dict) -> set[str]:
    """Finished chunk keys of an earlier run with the same arguments; rewrite runs.csv
    without rows of unfinished chunks (a run killed while writing)."""
    meta_path = out / META
    if meta_path.exists():
        old = json.loads(meta_path.read_text())
        if old != meta:
            raise ValueError(f"{out} holds a study with other arguments ({old}); use another --out or remove it")
    else:
        for name in (RUNS_CSV, DONE):
            if (out / name).exists():
                (out / name).unlink()
        meta_path.write_text(json.dumps(meta, indent=1))
    done = set()
    if (out / DONE).exists():
        done = {line.strip() for line in (out / DONE).read_text().splitlines() if line.strip()}
    path = out / RUNS_CSV
    if path.exists():
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
        keep = [r for r in rows[1:] if len(r) == len(COLUMNS) and _chunk_key(r[0], int(r[2])) in done]
        tmp = path.with_suffix(".tmp")
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh, lineterminator="\n")
            w.writerow(COLUMNS)
            w.writerows(keep)
        os.replace(tmp, path)
    else:
        with open(path, "w", newline="") as fh:
            csv.writer(fh, lineterminator="\n").writerow(COLUMNS)
    return done


def read_runs(path) -> dict[str, np.ndarray]:
    """``runs.csv`` as columns (numpy arrays), sorted by configuration order and run."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    order = {c: i for i, c in enumerate(CONFIG_NAMES)}
    rows.sort(key=lambda r: (order.get(r["config"], 99), int(r["index"])))
    cols: dict[str, np.ndarray] = {}
    for name in COLUMNS:
        vals = [r[name] for r in rows]
        if name in ("config", "status"):
            cols[name] = np.array(vals, dtype=object)
        elif name in ("index", "chunk", "strides", "infeasible", "damped", "skipped"):
            cols[name] = np.array([int(v) for v in vals], dtype=int)
        else:
            cols[name] = np.array([float(v) if v != "" else np.nan for v in vals])
    return cols


def _prepare(model_name: str, configs, width: int, compiled: bool, gain: float) -> None:
    """Build (and compile) every configuration's pieces in this process first, so worker
    processes load the compiled libraries from the disk cache instead of racing to build them."""
    from slipcas.control.study_engine import pieces

    for config in configs:
        pieces(model_name, config, width, compiled, gain)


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
) -> StudyResult:
    """Run (or resume) a study and write its CSV, table and figures.

    Parameters
    ----------
    model : {"slip", "tdslip"}
        :class:`~slipcas.Slip` (Table 3.1) or :class:`~slipcas.TdSlip` (Table 3.3).
    size : {"smoke", "small", "full"} or six counts
        Grid (:data:`SIZES`): points along ``z*``, ``ydot*``, ``k``, ``d``, ``k_dev``, ``d_dev``.
    configs : sequence of str, optional
        Subset of :data:`CONFIG_NAMES` (default all four).
    out : path, optional
        Output folder (default ``study_<model>_<size>``). An existing folder of the same
        study is resumed.
    jobs : int, optional
        Worker processes of the default executor (default: all cores); 1 runs in this process.
    executor : concurrent.futures.Executor, optional
        Runs the chunks instead (e.g. ``distributed.Client().get_executor()``); not shut down.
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
        Steady-state tolerances (:func:`~slipcas.control.study_engine.is_steady`).
    gain : float
        ``K_e`` of (3.8).
    progress : bool or "force"
        Progress bar with rate and time left on stderr ("force": also when stderr is not
        a terminal, one line every 30 s, for logs).
    figures : bool
        Write the figures.
    max_chunks : int, optional
        Stop after this many chunks (for tests of resuming; the study stays incomplete).

    Returns
    -------
    StudyResult
    """
    import time

    from slipcas.control.study_engine import make_model
    from slipcas.control.study_report import summarize, write_outputs
    from slipcas.progress import Progress

    if model not in ("slip", "tdslip"):
        raise ValueError(f"model must be 'slip' or 'tdslip', got {model!r}")
    configs = list(CONFIG_NAMES if configs is None else configs)
    for c in configs:
        if c not in CONFIG_NAMES:
            raise ValueError(f"config must be among {list(CONFIG_NAMES)}, got {c!r}")
    m = make_model(model)
    axes = grid_axes(m, size)
    n_grid = int(np.prod([len(a) for a in axes]))
    runs = _select(n_grid, sample, seed)
    jobs = int(jobs or os.cpu_count() or 1)
    if chunk_size is None:
        chunk_size = int(np.clip(len(runs) // (8 * jobs), 64, 1024))
        chunk_size = min(chunk_size, max(len(runs), 1))
    width = int(min(width, chunk_size))
    if compiled == "auto":
        try:
            from slipcas.compiled import compiler

            compiler()
            compiled = len(runs) > 200 and os.environ.get("SLIPCAS_NO_COMPILE", "") in ("", "0")
        except RuntimeError:
            compiled = False
    compiled = bool(compiled)
    out = Path(out or f"study_{model}_{size if isinstance(size, str) else 'custom'}")
    out.mkdir(parents=True, exist_ok=True)
    meta = _meta(model, size, configs, max_strides, chunk_size, width, sample, seed, tol, estimate_tol, gain)
    done = _resume(out, meta)
    opts = dict(max_strides=int(max_strides), width=width, compiled=compiled, tol=tol, estimate_tol=estimate_tol,
                gain=gain)
    tasks = [t for t in _tasks(model, configs, axes, runs, chunk_size, opts)
             if _chunk_key(t.config, t.chunk) not in done]
    if max_chunks is not None:
        tasks = tasks[:max_chunks]
    todo = sum(len(t.index) for t in tasks)
    resumed = len(runs) * len(configs) - todo
    t0 = time.perf_counter()
    runs_done = 0
    label = f"study {model} {size if isinstance(size, str) else 'custom'}"
    if resumed:
        label += f" (resumed, {resumed} runs already done)"
    with Progress(todo, label=label, enabled=bool(progress), force=progress == "force",
                  min_interval=0.25 if progress != "force" else 30.0) as bar:
        if tasks:
            if compiled:
                _prepare(model, sorted({t.config for t in tasks}), width, compiled, gain)
            own = None
            if executor is None and jobs > 1:
                own = executor = cf.ProcessPoolExecutor(max_workers=jobs)
            try:
                if executor is None:
                    for t in tasks:
                        n = _append_chunk(out, t, run_chunk(t))
                        runs_done += n
                        bar.update(n)
                else:
                    futures = {executor.submit(run_chunk, t): t for t in tasks}
                    pending = set(futures)
                    while pending:
                        finished, pending = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
                        for fut in finished:
                            n = _append_chunk(out, futures[fut], fut.result())
                            runs_done += n
                            bar.update(n)
            finally:
                if own is not None:
                    own.shutdown(wait=True, cancel_futures=True)
    wall = time.perf_counter() - t0
    rows = read_runs(out / RUNS_CSV)
    table = summarize(rows, configs)
    text, figs = write_outputs(out, model, size, rows, table, figures=figures, total_runs=len(runs))
    return StudyResult(out=out, rows=rows, table=table, text=text, wall_time=wall, runs_done=runs_done, figures=figs)

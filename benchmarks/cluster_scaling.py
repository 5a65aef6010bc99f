"""Study throughput on a real Dask cluster on this machine, all measured in this one run:

1. runs per second of the same study chunks with 1 and with 2 ``dask worker`` processes
   (one thread each; two clusters of ``dask scheduler`` and workers started here on
   127.0.0.1, each worker with its own empty cache, filled by the client's shipped
   libraries; 1- and 2-worker runs alternate and the best of each counts), against the
   local process pool of 2 (the peer) on the same chunks;
2. the scheduler's overhead per chunk: wall time of the 2-worker run times 2, less the
   chunks' own compute time (measured inside the workers), per chunk; and, for comparison,
   the round trip of empty tasks carrying a chunk's arguments and result;
3. result bytes per chunk (pickled, as Dask sends them);
4. from those: the chunk size that keeps the overhead under 5 %, and on paper, for 100
   workers, the chunk size that keeps the scheduler under 1,000 tasks per second and the
   expected time of each full study (4 x 321,489 runs), from this run's per-run time and
   from the recorded full-study times (benchmarks/results/README.md); the client's own work
   per chunk (saving its rows) is measured too, since it bounds the chunks per second.

    python benchmarks/cluster_scaling.py --model slip --runs 1024 --chunk-size 64

Compilation is done (and cached) in this process before any timing. The load average is
printed: on a shared machine only ratios within one run mean something.
"""
from __future__ import annotations

import argparse
import concurrent.futures as cf
import contextlib
import os
import pickle
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

FULL_RUNS = 4 * 321_489
#: recorded full studies on this machine, 2 worker processes, idle (benchmarks/results/README.md):
#: seconds of runs
RECORDED_FULL = {"slip": 866.0, "tdslip": 1422.0}


def _load() -> str:
    try:
        return open("/proc/loadavg").read().split()[0]
    except OSError:
        return "?"


def timed_chunk(task):
    """run_chunk on a worker, with its compute time (s)."""
    from slipcas.control.studies.engine import run_chunk

    t = time.perf_counter()
    res = run_chunk(task)
    return res, time.perf_counter() - t


def empty_task(task, result_bytes: bytes):
    """A task with a chunk's arguments that returns a chunk-sized result at once."""
    return result_bytes


def _tasks(model, n_runs, chunk_size, configs):
    from slipcas.control.studies.engine import make_model
    from slipcas.control.studies.montecarlo import _select, grid_axes
    from slipcas.control.studies.montecarlo import _tasks as study_tasks

    axes = grid_axes(make_model(model), "full")
    runs = _select(int(np.prod([len(a) for a in axes])), n_runs, 0)
    opts = dict(max_strides=60, width=min(64, chunk_size), compiled=True, tol=1e-4, estimate_tol=1e-7, gain=0.5,
                constants=(), warm_start=True)
    return study_tasks(model, configs, axes, runs, chunk_size, opts)


def _run_all(executor, tasks):
    t = time.perf_counter()
    futs = [executor.submit(timed_chunk, task) for task in tasks]
    out = [f.result() for f in futs]
    wall = time.perf_counter() - t
    return wall, [o[0] for o in out], [o[1] for o in out]


def main() -> None:
    from _dask_cluster import LocalDask

    from slipcas.cluster import ship_compiled
    from slipcas.control.studies.montecarlo import _prepare

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="slip", choices=("slip", "tdslip"))
    ap.add_argument("--runs", type=int, default=1024, help="grid points of the full grid, sampled (per config)")
    ap.add_argument("--chunk-size", type=int, default=64, help="runs per chunk")
    ap.add_argument("--configs", nargs="+", default=["nonadaptive", "aas", "esm", "exact"])
    ap.add_argument("--empty-tasks", type=int, default=400)
    ap.add_argument("--repeats", type=int, default=2, help="alternating 1- and 2-worker runs; the best counts")
    args = ap.parse_args()

    tasks = _tasks(args.model, args.runs, args.chunk_size, args.configs)
    n_runs = sum(len(t.index) for t in tasks)
    print(f"{args.model}: {n_runs} runs in {len(tasks)} chunks of {args.chunk_size} runs "
          f"({', '.join(args.configs)}); load average {_load()}", flush=True)
    t = time.perf_counter()
    _prepare(args.model, args.configs, min(64, args.chunk_size), True, 0.5)
    print(f"compiled pieces ready in {time.perf_counter() - t:.1f} s (client cache)", flush=True)

    # the peer: the local process pool of 2 (warmed on one chunk per worker first)
    with cf.ProcessPoolExecutor(2) as pool:
        list(pool.map(timed_chunk, tasks[:2]))
        wall_pool, results, compute = _run_all(pool, tasks)
    print(f"process pool of 2:  {n_runs / wall_pool:8.1f} runs/s  ({wall_pool:.1f} s; load {_load()})", flush=True)
    t_run = sum(compute) / n_runs  # s per run in one worker process
    result_bytes = [len(pickle.dumps(r, protocol=5)) for r in results]
    task_bytes = [len(pickle.dumps(task, protocol=5)) for task in tasks]

    # the client's own work per chunk: append its rows to runs.csv and record it in done.txt
    # (two fsyncs), as run_study does for every chunk that comes back
    from slipcas.control.studies.montecarlo import COLUMNS, _append_chunk

    with tempfile.TemporaryDirectory() as tmp:
        (Path(tmp) / "runs.csv").write_text(",".join(COLUMNS) + "\n")
        t0 = time.perf_counter()
        for task, res in zip(tasks, results):
            _append_chunk(Path(tmp), task, res)
        client_per_chunk = (time.perf_counter() - t0) / len(tasks)

    # both clusters up at once; the 1- and 2-worker runs alternate, --repeats times, and the
    # best of each counts: the other sessions' load drifts, alternating spreads it over both
    rates: dict[int, tuple] = {}
    with tempfile.TemporaryDirectory() as tmp, contextlib.ExitStack() as stack:
        execs = {}
        for n in (1, 2):
            c = LocalDask(Path(tmp) / f"c{n}", n_workers=n)
            c.root.mkdir()
            stack.callback(c.stop)
            c.start()
            c.wait_workers()
            client = stack.enter_context(c.client())
            ship_compiled(client)
            execs[n] = client.get_executor(pure=False)
            _run_all(execs[n], tasks[:n])  # each worker loads the libraries once
        for rep in range(args.repeats):
            for n in (1, 2):
                wall, _, comp = _run_all(execs[n], tasks)
                print(f"dask, {n} worker{'s' if n > 1 else ' '} (#{rep + 1}): {n_runs / wall:8.1f} runs/s  "
                      f"({wall:.1f} s; load {_load()})", flush=True)
                if n not in rates or wall < rates[n][0]:
                    rates[n] = (wall, comp)
        payload = pickle.dumps(results[0], protocol=5)
        t0 = time.perf_counter()
        futs = [execs[2].submit(empty_task, tasks[i % len(tasks)], payload) for i in range(args.empty_tasks)]
        for f in futs:
            f.result()
        empty = (time.perf_counter() - t0) / args.empty_tasks

    wall2, comp2 = rates[2]
    overhead = max(0.0, (2 * wall2 - sum(comp2)) / len(tasks))  # s of worker time per chunk not spent computing
    speedup = rates[1][0] / wall2
    print()
    print(f"scaling 1 -> 2 dask workers (best of {args.repeats} each): {speedup:.2f}x   (dask 2 workers / process pool 2: "
          f"{wall_pool / wall2:.2f}x)")
    print(f"compute per run (one worker process): {1e3 * t_run:.2f} ms; per chunk of {args.chunk_size}: "
          f"{args.chunk_size * t_run:.3f} s")
    print(f"scheduler overhead per chunk (2 workers, wall x 2 - compute): {1e3 * overhead:.1f} ms "
          f"({100 * overhead / (args.chunk_size * t_run):.1f} % of a chunk's compute)")
    print(f"round trip of an empty task with a chunk's arguments and result (2 workers, {args.empty_tasks} "
          f"in flight): {1e3 * empty:.2f} ms per task")
    print(f"bytes per chunk: arguments {np.mean(task_bytes):,.0f}, result {np.mean(result_bytes):,.0f} "
          f"({np.mean(result_bytes) / args.chunk_size:.0f} per run)")
    print(f"the client's work per chunk (append rows + record, two fsyncs): {1e3 * client_per_chunk:.2f} ms")
    per_chunk = max(overhead, empty)
    c5 = per_chunk / (0.05 * t_run)
    print(f"chunk size for overhead < 5 %: >= {int(np.ceil(c5))} runs (overhead {1e3 * per_chunk:.1f} ms / "
          f"(0.05 x {1e3 * t_run:.2f} ms))")
    print()
    print("on paper, 100 workers (one core each, like these):")
    cases = [(args.model, "this run", t_run)] + [(m, "recorded full study", 2 * RECORDED_FULL[m] / FULL_RUNS)
                                                  for m in ("slip", "tdslip")]
    for model, src, t_use in cases:
        c_sched = int(np.ceil(100 / (1000 * t_use)))  # tasks/s = 100 / (c t_run) <= 1000
        # ... and the client, which saves every chunk as it comes back, busy at most half the time
        c_client = int(np.ceil(100 * client_per_chunk / (0.5 * t_use)))
        c = max(c_sched, c_client, int(np.ceil(per_chunk / (0.05 * t_use))), 64)
        n_chunks = FULL_RUNS / c
        expected = max(FULL_RUNS * t_use / 100 * (1 + per_chunk / (c * t_use)), n_chunks * client_per_chunk)
        print(f"  {model:6s} ({src}, {1e3 * t_use:.2f} ms/run): chunk size >= {c_sched} keeps the scheduler "
              f"under 1,000 tasks/s, >= {c_client} keeps the client under half busy; with chunks of {c} runs: "
              f"{n_chunks:,.0f} tasks, {100 / (c * t_use):,.0f} tasks/s, expected {expected:,.0f} s "
              f"({expected / 60:.1f} min) of runs per full study (plus compiling once, and the table and figures)")
    print(f"\nload average at the end: {_load()}")


if __name__ == "__main__":
    os.environ.setdefault("MPLBACKEND", "Agg")
    main()

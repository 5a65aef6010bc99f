"""Study throughput, all measured in this one run:

1. runs per second of one configuration: serial (one process), a process pool and, with
   ``--executor dask``, a ``distributed.LocalCluster`` of the same number of worker
   processes (one thread each) on the same runs;
2. the deadbeat's warm start: the lock-step compiled engine with and without it (runs per
   second, strides per second), and the Newton iterations (linear solves) and Jacobian
   evaluations of the deadbeat per stride with and without it (``simulate`` with
   :class:`AdaptiveController`, VM deadbeat, which reports them);
3. the engine against a plain Python loop over ``simulate`` on the same runs.

    python benchmarks/study.py --model slip --config exact --runs 1024 --loop-runs 16 --executor dask

Compilation is done (and cached on disk) before any timing. The machine's load is printed:
wall times on a shared machine are only comparable within one run.
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from slipcas.models.registry import model_names


def _load() -> str:
    try:
        return open("/proc/loadavg").read().split()[0]
    except OSError:
        return "?"


def _study(args, common, jobs, executor=None):
    from slipcas.control.studies.montecarlo import run_study

    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        res = run_study(args.model, "full", out=tmp, jobs=jobs, executor=executor, **common)
        wall = time.perf_counter() - t
    return wall, int(res.rows["strides"].sum()), res.text


def _dask_executor(workers: int):
    """A LocalCluster of ``workers`` processes (one thread each) and its executor."""
    import distributed

    cluster = distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                       dashboard_address=None)
    client = distributed.Client(cluster)
    return cluster, client, client.get_executor()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", choices=model_names(), default="slip")
    ap.add_argument("--config", choices=("nonadaptive", "aas", "esm", "exact"), default="exact")
    ap.add_argument("--runs", type=int, default=1024, help="runs of the full grid (random sample) for the engine")
    ap.add_argument("--loop-runs", type=int, default=16, help="runs for the plain simulate() loop")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="workers of the parallel runs")
    ap.add_argument("--executor", choices=("pool", "dask"), default="pool",
                    help="'dask': also run on a distributed.LocalCluster of --jobs workers")
    args = ap.parse_args()

    from slipcas.control.adaptive.controller import AdaptiveController
    from slipcas.control.simulation.loop import simulate
    from slipcas.control.simulation.plants import plant_from_model
    from slipcas.control.studies.engine import ChunkTask, is_steady, pieces, run_chunk
    from slipcas.control.studies.montecarlo import grid_axes, grid_params
    from slipcas.models.registry import model_from_name

    model = model_from_name(args.model)
    print(f"{args.model} {args.config}, {args.runs} runs; load average {_load()} at start "
          f"({os.cpu_count()} cores)")
    pieces(args.model, args.config, 64, True)  # compile before timing
    chunk = max(64, args.runs // (4 * args.jobs))
    common = dict(configs=[args.config], sample=args.runs, seed=1, compiled=True, progress=False, figures=False,
                  chunk_size=chunk)

    # 1. executors
    timings = {}
    runs_ = [("serial", 1, None), ("process pool", args.jobs, None)]
    _study(args, dict(common, sample=min(args.runs, 4 * chunk)), 1)  # this process builds its Functions
    for label, jobs, _ in runs_:
        timings[label] = _study(args, common, jobs)
    if args.executor == "dask":
        cluster, client, ex = _dask_executor(args.jobs)
        try:
            _study(args, dict(common, sample=min(args.runs, 4 * chunk)), args.jobs, ex)  # workers import, load
            timings["dask LocalCluster"] = _study(args, common, args.jobs, ex)
        finally:
            client.close()
            cluster.close()
    for label, (wall, strides, _) in timings.items():
        jobs = 1 if label == "serial" else args.jobs
        print(f"engine {label:>17} ({jobs} worker{'s' if jobs > 1 else ''}): {args.runs} runs, {strides} strides "
              f"in {wall:.2f} s: {args.runs / wall:,.0f} runs/s, {strides / wall:,.0f} strides/s")
    print(f"process pool speed-up: {timings['serial'][0] / timings['process pool'][0]:.2f}x on {args.jobs} workers")
    if "dask LocalCluster" in timings:
        d = timings["dask LocalCluster"]
        same = "same table" if d[2] == timings["serial"][2] else "TABLES DIFFER"
        print(f"dask / process pool: {timings['process pool'][0] / d[0]:.2f}x the runs per second ({same})")

    # 2. the warm start, one process, the same runs
    axes = grid_axes(model, "full")
    n_grid = int(np.prod([len(a) for a in axes]))
    idx = np.sort(np.random.default_rng(1).choice(n_grid, size=args.runs, replace=False))
    params = grid_params(axes, idx)
    warm_res = {}
    for warm in (True, False):
        t, c = time.perf_counter(), time.process_time()
        out = run_chunk(ChunkTask(args.model, args.config, 0, idx, params, width=64, compiled=True,
                                  warm_start=warm))
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        warm_res[warm] = (wall, out, cpu)
        s = int(out["strides"].sum())
        print(f"engine warm start {'on ' if warm else 'off'}: {args.runs} runs, {s} strides in {wall:.2f} s "
              f"({cpu:.2f} s CPU): {args.runs / wall:,.0f} runs/s, {s / wall:,.0f} strides/s; warm-started "
              f"solves kept {out['warm'].sum() / max(s, 1):.1%} of strides")
    on, off = warm_res[True], warm_res[False]
    diff = max(float(np.nanmax(np.abs(on[1][k] - off[1][k]))) for k in ("sse_a", "sse_k", "sse_d"))
    print(f"warm start speed-up {off[0] / on[0]:.2f}x wall, {off[2] / on[2]:.2f}x CPU; largest SSE difference "
          f"{diff:.1e} %, runs with other stride counts: {int(np.sum(on[1]['strides'] != off[1]['strides']))}")

    # 3. simulate() loop: iterations (linear solves) and Jacobian evaluations of the
    # deadbeat per stride with and without the warm start
    sub = np.sort(np.random.default_rng(1).choice(n_grid, size=args.loop_runs, replace=False))
    sub_params = grid_params(axes, sub)
    loop = {}
    for warm in (True, False):  # build (and load) the Python-side Functions before timing
        g, p = sub_params[0, :2], sub_params[0, 2:4]
        simulate(AdaptiveController.from_config(args.config, model, p * sub_params[0, 4:6], warm_start=warm),
                 plant_from_model(model, p, steps=16), g, g, 2)
    for warm in (True, False):
        its, jacs, n_str, t = [], [], 0, time.perf_counter()
        for i in range(len(sub)):
            goal, p = sub_params[i, :2], sub_params[i, 2:4]
            ctl = AdaptiveController.from_config(args.config, model, p * sub_params[i, 4:6], warm_start=warm)
            plant = plant_from_model(model, p, steps=16)
            control = ctl.control

            def counted(X, X_goal, control=control, ctl=ctl):
                u = control(X, X_goal)
                its.append(ctl.last_control.get("iterations"))
                jacs.append(ctl.last_control.get("jacobians"))
                return u

            ctl.control = counted
            r = simulate(ctl, plant, goal, goal, 60,
                         stop=lambda s: bool(is_steady(s.X[-2], s.X[-1], s.p_hat[-2], s.p_hat[-1])))
            n_str += r.n_strides
        loop[warm] = (time.perf_counter() - t, n_str, [i for i in its if i is not None],
                      [j for j in jacs if j is not None])
    for warm in (True, False):
        wall, n_str, its, jacs = loop[warm]
        print(f"simulate() loop, warm start {'on ' if warm else 'off'}: {len(sub)} runs, {n_str} strides in "
              f"{wall:.2f} s ({n_str / wall:,.0f} strides/s), Newton iterations per stride "
              f"{np.mean(its):.2f} (max {max(its)}), Jacobian evaluations per stride {np.mean(jacs):.2f} "
              f"(max {max(jacs)})")
    on_it, off_it = np.mean(loop[True][2]), np.mean(loop[False][2])
    on_j, off_j = np.mean(loop[True][3]), np.mean(loop[False][3])
    # the exact map's solves take Broyden steps, also without the warm start (from the AAS
    # deadbeat's solution): no Jacobian evaluations either way, so no ratio of them
    jac_ratio = f"x{on_j / off_j:.2f}" if off_j > 0 else f"{on_j:.2f} against {off_j:.2f} (no ratio)"
    print(f"with the warm start: Newton iterations per stride x{on_it / off_it:.2f} "
          f"(the exact map's solves count their Broyden steps), Jacobian evaluations per stride {jac_ratio}")
    t = time.perf_counter()  # width 64 (the compiled pieces above; idle slots cost little)
    out = run_chunk(ChunkTask(args.model, args.config, 0, sub, sub_params, width=64, compiled=True))
    t_engine = time.perf_counter() - t
    s_engine = int(out["strides"].sum())
    t_loop, s_loop = loop[True][0], loop[True][1]
    print(f"same {len(sub)} runs, one process: engine {s_engine} strides in {t_engine:.3f} s "
          f"({s_engine / t_engine:,.0f} strides/s); simulate() loop {s_loop} strides in {t_loop:.2f} s "
          f"({s_loop / t_loop:,.0f} strides/s); ratio {(s_engine / t_engine) / (s_loop / t_loop):.1f}x")
    print(f"load average {_load()} at the end")


if __name__ == "__main__":
    main()

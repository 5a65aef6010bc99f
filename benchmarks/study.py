"""Study throughput: runs per second of one configuration, serial (one process) against
parallel (a process pool), and strides per second of the lock-step compiled engine
against a plain Python loop over ``simulate`` with ``AdaptiveController`` on the same
runs, all measured in this one run.

    python benchmarks/study.py --model slip --config aas --runs 1024 --loop-runs 16

Compilation is done (and cached on disk) before any timing.
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from slipcas.models.registry import model_names


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", choices=model_names(), default="slip")
    ap.add_argument("--config", choices=("nonadaptive", "aas", "esm", "exact"), default="aas")
    ap.add_argument("--runs", type=int, default=1024, help="runs of the full grid (random sample) for the engine")
    ap.add_argument("--loop-runs", type=int, default=16, help="runs for the plain simulate() loop")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="workers of the parallel run")
    args = ap.parse_args()

    from slipcas.control.adaptive.controller import AdaptiveController
    from slipcas.control.simulation.loop import simulate
    from slipcas.control.simulation.plants import plant_from_model
    from slipcas.control.studies.engine import ChunkTask, is_steady, pieces, run_chunk
    from slipcas.control.studies.montecarlo import grid_axes, grid_params, run_study
    from slipcas.models.registry import model_from_name

    model = model_from_name(args.model)
    pieces(args.model, args.config, 64, True)  # compile before timing
    common = dict(configs=[args.config], sample=args.runs, seed=1, compiled=True, progress=False, figures=False,
                  chunk_size=max(64, args.runs // (4 * args.jobs)))
    timings = {}
    for label, jobs in (("serial", 1), ("parallel", args.jobs)):
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            res = run_study(args.model, "full", out=tmp, jobs=jobs, **common)
            wall = time.perf_counter() - t
        strides = int(res.rows["strides"].sum())
        timings[label] = (wall, strides)
        print(f"engine {label:>8} (jobs={jobs}): {args.runs} runs, {strides} strides in {wall:.2f} s: "
              f"{args.runs / wall:,.0f} runs/s, {strides / wall:,.0f} strides/s")
    print(f"parallel speed-up: {timings['serial'][0] / timings['parallel'][0]:.2f}x on {args.jobs} workers")

    # the same runs, one process: engine (compiled, lock-step) vs simulate() per run
    axes = grid_axes(model, "full")
    idx = np.sort(np.random.default_rng(1).choice(321489, size=args.loop_runs, replace=False))
    params = grid_params(axes, idx)
    width = min(64, len(idx))
    pieces(args.model, args.config, width, True)  # compile before timing
    t = time.perf_counter()
    out = run_chunk(ChunkTask(args.model, args.config, 0, idx, params, width=width, compiled=True))
    t_engine = time.perf_counter() - t
    s_engine = int(out["strides"].sum())
    t = time.perf_counter()
    s_loop = 0
    for i in range(len(idx)):
        goal, p = params[i, :2], params[i, 2:4]
        ctl = AdaptiveController.from_config(args.config, model, p * params[i, 4:6])
        plant = plant_from_model(model, p, steps=16)
        r = simulate(ctl, plant, goal, goal, 60,
                     stop=lambda s: bool(is_steady(s.X[-2], s.X[-1], s.p_hat[-2], s.p_hat[-1])))
        s_loop += r.n_strides
    t_loop = time.perf_counter() - t
    print(f"same {len(idx)} runs, one process: engine {s_engine} strides in {t_engine:.3f} s "
          f"({s_engine / t_engine:,.0f} strides/s); simulate() loop {s_loop} strides in {t_loop:.2f} s "
          f"({s_loop / t_loop:,.0f} strides/s); ratio {(s_engine / t_engine) / (s_loop / t_loop):.1f}x")


if __name__ == "__main__":
    main()

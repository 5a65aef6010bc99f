"""Time to the first finished chunk of a study on a fresh 2-worker Dask cluster whose
workers have empty compiled caches (``dask scheduler`` and two ``dask worker`` processes
started here on 127.0.0.1, each with its own HOME and SLIPCAS_CACHE, as separate
machines), in one run:

- shipped: the client has the compiled pieces in its cache and sends the library bytes
  and their SHA-256 to the workers, which install them (``run_study(..., ship=True)``,
  the default);
- the peer, compiled on each worker: the same study with ``ship=False``; every worker
  compiles the pieces it needs itself.

    python benchmarks/cluster_first_chunk.py --model slip --runs 256

A fresh cluster for each. The client's pieces are compiled (and cached) before any
timing. The load average is printed: on a shared machine the ratio is what counts.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def _load() -> str:
    try:
        return open("/proc/loadavg").read().split()[0]
    except OSError:
        return "?"


def _first_chunk(out: Path, t0: float, found: dict, stop: threading.Event) -> None:
    while not stop.is_set():
        try:
            if (out / "done.txt").read_text().strip():
                found["t"] = time.perf_counter() - t0
                return
        except FileNotFoundError:
            pass
        time.sleep(0.05)


def one(model: str, runs: int, configs, ship: bool, root: Path, max_chunks: int) -> tuple[float, float, str]:
    from _dask_cluster import LocalDask

    from slipcas.control.studies.montecarlo import run_study

    c = LocalDask(root, n_workers=2)
    root.mkdir()
    try:
        c.start()
        c.wait_workers()
        with c.client() as client:
            out = root / "study"
            found: dict = {}
            stop = threading.Event()
            t0 = time.perf_counter()
            th = threading.Thread(target=_first_chunk, args=(out, t0, found, stop), daemon=True)
            th.start()
            run_study(model, "full", configs=configs, sample=runs, out=out, executor=client, compiled=True,
                      chunk_size=64, progress=False, figures=False, ship=ship, max_chunks=max_chunks)
            total = time.perf_counter() - t0
            stop.set()
            th.join()
        logs = " ".join(c.log(i) for i in range(2))
        compiles = logs.count("slipcas: compiling")
        installs = logs.count("installed")
        return found.get("t", float("nan")), total, f"{compiles} compilations, {installs} installs in the worker logs"
    finally:
        c.stop()


def main() -> None:
    from slipcas.control.studies.montecarlo import _prepare

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", default="slip", choices=("slip", "tdslip"))
    ap.add_argument("--runs", type=int, default=256, help="sampled grid points per configuration")
    ap.add_argument("--configs", nargs="+", default=["nonadaptive", "aas", "esm", "exact"])
    ap.add_argument("--max-chunks", type=int, default=8, help="chunks to run (the first ones)")
    args = ap.parse_args()
    t = time.perf_counter()
    _prepare(args.model, args.configs, 64, True, 0.5)
    print(f"{args.model}, configs {' '.join(args.configs)}: client's compiled pieces ready in "
          f"{time.perf_counter() - t:.1f} s (its cache); load average {_load()}", flush=True)
    res = {}
    with tempfile.TemporaryDirectory() as tmp:
        for ship in (True, False):
            name = "shipped" if ship else "compiled on each worker"
            first, total, note = one(args.model, args.runs, args.configs, ship, Path(tmp) / name.split()[0],
                                     args.max_chunks)
            res[ship] = first
            print(f"{name:24s}: first chunk after {first:7.1f} s, {args.max_chunks} chunks after {total:7.1f} s "
                  f"({note}; load {_load()})", flush=True)
    print(f"\ntime to first chunk, compiled on each worker / shipped: {res[False] / res[True]:.1f}x")


if __name__ == "__main__":
    os.environ.setdefault("MPLBACKEND", "Agg")
    main()

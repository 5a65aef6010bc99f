"""A Monte Carlo study on a Dask cluster (here a ``LocalCluster`` of two worker processes).

    MPLBACKEND=Agg python examples/study_dask_cluster.py [OUT.png]

The thesis' study (section 3.3, Table 3.2) runs the four controller configurations from
a grid of goals, true parameters and initial estimate errors; ``run_study`` splits it into
chunks and runs them on any ``concurrent.futures`` executor: a Dask
``Client.get_executor()`` puts them on a cluster (on a real one, ``Client("tcp://...")``;
the command line: ``slipcas study --executor dask --scheduler ADDRESS``).  The smoke grid
(16 runs per configuration) of the damped SLIP runs on a LocalCluster bound to
127.0.0.1 and once more in this process.  Checks that both give the same rows, that every
adaptive run converges and that the exact configuration's steady-state error is below the
non-adaptive one's; exits non-zero otherwise.  Needs ``pip install "slipcas[dask]"``.
"""
from __future__ import annotations

import csv
import sys
import tempfile
from pathlib import Path

import distributed
import matplotlib.pyplot as plt
import numpy as np

from slipcas.control.studies.montecarlo import run_study

CONFIGS = ["nonadaptive", "aas", "exact"]


def rows(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return sorted(csv.DictReader(fh), key=lambda r: tuple(r.values()))


def main(out: str = "study_dask_cluster.png") -> int:
    kw = dict(configs=CONFIGS, chunk_size=8, compiled=False, progress=False, figures=False)
    with tempfile.TemporaryDirectory() as tmp:
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                      dashboard_address="127.0.0.1:0") as cluster, distributed.Client(cluster) as client:
            print(f"cluster: {len(client.scheduler_info()['workers'])} workers at {cluster.scheduler_address}")
            res = run_study("slip", "smoke", out=Path(tmp) / "dask", executor=client.get_executor(), **kw)
        local = run_study("slip", "smoke", out=Path(tmp) / "local", jobs=1, **kw)
        same = rows(res.out / "runs.csv") == rows(local.out / "runs.csv")
    print(res.text)
    print(f"{res.runs_done} runs on the cluster in {res.wall_time:.1f} s; the same rows as in this process: {same}")
    r = res.rows
    ok = same
    sse = {}
    for c in CONFIGS:
        sel = r["config"] == c
        sse[c] = r["sse_a"][sel].astype(float)
        conv = np.mean(r["status"][sel] == "converged") if c != "nonadaptive" else 1.0
        print(f"{c:12s}: {sel.sum()} runs, median SSE_a {np.median(sse[c]):.3g} %, converged {100 * conv:.0f} %")
        ok = ok and conv == 1.0
    ok = ok and np.median(sse["exact"]) < np.median(sse["nonadaptive"])

    plt.rcParams.update({"font.size": 20, "axes.titlesize": 22, "axes.titleweight": "bold",
                         "lines.linewidth": 3.5, "lines.markersize": 9, "legend.fontsize": 15})
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    ax.boxplot([np.maximum(sse[c], 1e-6) for c in CONFIGS])
    ax.set_xticks(range(1, len(CONFIGS) + 1), CONFIGS)
    ax.set_yscale("log")
    ax.set_ylabel("steady-state error SSE_a (%)")
    ax.set_title("study on a Dask cluster")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    print(f"wrote {out}")
    print("OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))

"""``slipcas study``: the Monte Carlo study of thesis Tables 3.2 / 3.4 (issue 6).

Exit codes: 0 done; 1 a worker process died (finished runs saved; the message holds the
command that resumes); 2 bad input or the folder is in use by another study (one line on
stderr, nothing computed).
"""
from __future__ import annotations

import argparse

from slipcas import cluster
from slipcas._lazy import lazy_import
from slipcas.cli import _cluster as cli_cluster
from slipcas.cli._cluster import add_arguments as add_cluster_arguments
from slipcas.cli._common import CliError, check_output_dir, fail, nonneg_int, output_dir, positive_int
from slipcas.cli._progress import add_progress_arguments, progress_mode
from slipcas.cluster import Cluster
from slipcas.errors import UnsafeCacheError
from slipcas.models.registry import model_names

# the layers this command runs, loaded when first used: a bad argument is refused first
_control_studies_montecarlo = lazy_import("slipcas.control.studies.montecarlo")

DESCRIPTION = """\
Run the systematic adaptive-control study: every configuration (nonadaptive, aas,
esm, exact) over a grid of goals z* [m], ydot* [m/s], true spring k [N/m] and damping
d [N s/m] (thesis Table 3.1 for slip, 3.3 for tdslip) and initial estimate deviations
k_hat0/k, d_hat0/d in [0.8, 1.2].  Each run starts at the goal apex and runs until
steady state (apex change < 1e-4 and relative estimate change < 1e-7) or the stride
cap; it yields the steady-state errors SSE_a, SSE_k, SSE_d (thesis 3.13-3.15, percent).
The plant is the exact map with 16 RK8 steps per stance segment; the ESM predictor
and the exact deadbeat use 8.

Sizes (points along z*, ydot*, k, d, k_dev, d_dev): smoke 2x1x2x1x2x2 = 16,
small 3x3x3x3x5x5 = 2,025, full 7x7x9x9x9x9 = 321,489 runs per configuration.

Writes OUT/runs.csv (one row per run: config, z_goal [m], ydot_goal [m/s], k [N/m],
d [N s/m], k_dev, d_dev, sse_a, sse_k, sse_d [%], strides, status, ...), table.txt and
table.csv (mean +- std next to the thesis' values; excluded runs by reason),
fig_tracking.png and fig_estimation.png.  Rerunning with the same arguments resumes
an interrupted study: runs.csv is checked against done.txt and whatever is missing or
cut short is computed again.  One study at a time per folder (a lock, OUT/.lock): a
second study on the same folder stops at once with exit code 2."""

EPILOG = """\
exit codes: 0 success; 1 a worker died, the Dask scheduler was lost or cannot be reached
            (resume command printed); 2 bad input or folder busy
example:    slipcas study --model slip --size small --out study_slip_small
dask:       slipcas study --model slip --size small --scheduler tcp://127.0.0.1:8786
            (workers lost mid-study: their chunks run elsewhere; the compiled pieces are
            built once here and shipped to the workers)"""


def register(subparsers) -> None:
    """Add the ``slipcas study`` subcommand and its options to the parser."""
    p = subparsers.add_parser(
        "study", help="adaptive-control Monte Carlo study (thesis Tables 3.2/3.4, Figs. 3.4/3.8/3.11/3.15)",
        description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--model", choices=model_names(), required=True, help="hopper model")
    p.add_argument("--size", choices=("smoke", "small", "full"), default="small", help="grid size (default small)")
    p.add_argument("--configs", nargs="+", choices=("nonadaptive", "aas", "esm", "exact"), default=None,
                   help="configurations to run (default all four)")
    p.add_argument("--jobs", type=positive_int, default=None,
                   help="worker processes of --executor process, or of the Dask LocalCluster of --executor dask "
                        "without --scheduler (default: all cores; 1 = serial)")
    p.add_argument("--out", type=output_dir, default=None, metavar="DIR",
                   help="output folder (created; default study_<model>_<size>)")
    p.add_argument("--max-strides", type=positive_int, default=60, help="stride cap per run (default 60)")
    p.add_argument("--chunk-size", type=positive_int, default=None, help="runs per chunk (default: automatic)")
    p.add_argument("--sample", type=positive_int, default=None,
                   help="run only this many grid points, drawn at random with --seed")
    p.add_argument("--seed", type=nonneg_int, default=0, help="seed of --sample (default 0)")
    p.add_argument("--no-compile", action="store_true", help="evaluate with the CasADi VM instead of compiled C")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    add_progress_arguments(p)
    add_cluster_arguments(p, jobs=False)
    p.set_defaults(func=run)



def run(args) -> int:
    """Run ``slipcas study`` with the parsed ``args``; return the exit code (0 done, 2 bad
    argument; docs/guide/cli.rst lists every code)."""
    StudyFolderBusy, StudyWorkerDied, run_study = _control_studies_montecarlo.StudyFolderBusy, _control_studies_montecarlo.StudyWorkerDied, _control_studies_montecarlo.run_study

    out = args.out or f"study_{args.model}_{args.size}"
    msg = check_output_dir(out, "--out")
    if msg:
        return fail("study", msg)
    cli_cluster.check_args(args)  # CliError (exit 2) before any connection
    dask = args.executor == "dask" or args.scheduler is not None
    try:
        with (cli_cluster.from_args(args, args.jobs) if dask else _no_cluster()) as where:
            res = run_study(args.model, args.size, configs=args.configs, out=out, jobs=args.jobs,
                            executor=where.client if dask else None,
                            chunk_size=args.chunk_size, max_strides=args.max_strides,
                            compiled=False if args.no_compile else "auto", sample=args.sample, seed=args.seed,
                            progress=progress_mode(args), figures=not args.no_figures)
    except CliError:
        raise
    except (ValueError, StudyFolderBusy) as exc:
        return fail("study", str(exc))
    except StudyWorkerDied as exc:
        fail("study", cluster.lost_message(exc, exc.command, cli_cluster.cli_flags(args)))
        return 1
    except cluster.ClusterLost as exc:
        fail("study", str(exc))
        return 1
    except OSError as exc:
        if isinstance(exc, UnsafeCacheError):  # the compiled cache, not --out
            raise
        fail("study", f"cannot write into {out}: {exc.strerror or exc}")
        return 1
    print(res.text)
    print(f"\n{res.runs_done} runs in {res.wall_time:.1f} s; outputs in {res.out}")
    return 0


def _no_cluster():
    import contextlib


    return contextlib.nullcontext(Cluster(None))

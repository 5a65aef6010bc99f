"""``slipcas robustness``: the adaptive controllers on the robot plant against apex
measurement noise and model mismatch (leg mass, torque limit, touchdown-angle bias).

Exit codes: 0 done, 1 the Dask scheduler was lost or cannot be reached (nothing written),
2 bad input (one line on stderr naming the argument; nothing run).
"""
from __future__ import annotations

import argparse
from pathlib import Path

from slipcas import cluster
from slipcas._lazy import lazy_import
from slipcas.cli import _cluster as cli_cluster
from slipcas.cli._cluster import add_arguments as add_cluster_arguments
from slipcas.cli._common import CliError, check_output_dir, choice, fail, positive_int, staged
from slipcas.cli._progress import add_progress_arguments, progress_mode
from slipcas.models.registry import model_class

# the layers this command runs, loaded when first used: a bad argument is refused first
_control_studies_robustness = lazy_import("slipcas.control.studies.robustness")

DESCRIPTION = """\
Run the configurations nonadaptive / aas / esm / exact with the estimators newton (3.8) /
rls / ekf against slipcas.control.plants.RobotPlant, varying one thing at a time:
apex noise (level x (5 mm, 0.05 m/s)), the thesis robot's encoders (1 kHz, 0.2 mm per
count, 0.2 mm noise), leg mass in the plant only (level x m, kg), hip torque limit
(N m; TD-SLIP only), touchdown-angle bias (rad). Reports, averaged over the second half
of each run and as mean +- sd over seeded runs: SSE_a (%, from the true apex), SSE_k,
SSE_d (%), and the stride-to-stride jitter of k_hat (N/m) and d_hat (N s/m).
Writes robustness.csv (one row per run, reloadable with
slipcas.control.studies.robustness.load), robustness.json (settings and table) and
robustness.png (log axes) into --out."""

EPILOG = """\
sizes:      tiny (default: 1 seed, 16 strides, aas/exact x newton/ekf, 2 levels; ~1 min),
            small (2 seeds, 30 strides, all configs and estimators, 3 levels),
            full (5 seeds, 60 strides, every level)
example:    slipcas robustness --model tdslip --size tiny --out robust/"""


def register(subparsers) -> None:
    p = subparsers.add_parser("robustness", help="adaptive control on the robot plant: noise and mismatch study",
                              description=DESCRIPTION, epilog=EPILOG,
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", type=choice("slip", "tdslip"), default="tdslip",
                   help="model of plant and controllers (default tdslip, the thesis robot)")
    p.add_argument("--size", type=choice("tiny", "small", "full"), default="tiny", help="study size (see below)")
    p.add_argument("--axes", default=None,
                   help="comma-separated subset of noise,encoder,m_leg,tau_max,angle_bias (default all)")
    p.add_argument("--seeds", type=positive_int, default=None, help="seeded runs per point (override the size)")
    p.add_argument("--strides", type=positive_int, default=None, help="strides per run (override the size)")
    p.add_argument("--out", default="robustness", help="output folder (default ./robustness)")
    p.add_argument("--no-figure", action="store_true", help="do not draw robustness.png")
    add_progress_arguments(p)
    add_cluster_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    AXES, plot, run_robustness, save, summary = _control_studies_robustness.AXES, _control_studies_robustness.plot, _control_studies_robustness.run_robustness, _control_studies_robustness.save, _control_studies_robustness.summary

    axes = None
    if args.axes is not None:
        axes = [a.strip() for a in args.axes.split(",") if a.strip()]
        bad = [a for a in axes if a not in AXES]
        if bad or not axes:
            return fail("robustness", f"--axes: unknown axis {bad[0] if bad else args.axes!r}; known: "
                                      f"{','.join(AXES)}")
        if "tau_max" in axes and "N m" not in model_class(args.model).control_units:
            return fail("robustness", f"--axes: tau_max needs a torque control; {args.model} has none "
                                      "(use --model tdslip)")
    if args.strides is not None and args.strides < 4:
        return fail("robustness", f"--strides: must be at least 4, got {args.strides}")
    msg = check_output_dir(args.out, "--out")
    if msg:
        return fail("robustness", msg)
    cli_cluster.check_args(args)
    try:
        with cli_cluster.from_args(args) as where:
            res = run_robustness(args.model, size=args.size, axes=axes, seeds=args.seeds, strides=args.strides,
                                 progress=progress_mode(args), executor=where.executor)
    except cluster.ClusterLost as exc:
        fail("robustness", str(exc))
        return 1
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "robustness.csv", out / "robustness.json", None if args.no_figure else out / "robustness.png"]
    try:
        with staged(*paths) as (tcsv, tjson, tpng):
            save(res, tcsv, tjson)
            if tpng is not None:
                plot(res, tpng)
    except CliError:
        raise
    print(summary(res))
    for p in paths:
        if p is not None:
            print(f"wrote {p}")
    return 0

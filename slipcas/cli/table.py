"""``slipcas table``: deadbeat control tables over a grid of current and goal apexes.

Exit codes: 0 written, 1 the Dask scheduler was lost or cannot be reached (nothing written),
2 bad input (one line on stderr naming the argument; nothing written).
"""
from __future__ import annotations

import argparse
from pathlib import Path

from slipcas import cluster
from slipcas._lazy import lazy_import
from slipcas.cli import _cluster as cli_cluster
from slipcas.cli._cluster import add_arguments as add_cluster_arguments
from slipcas.cli._common import (
    CliError,
    add_model_arguments,
    check_output,
    fail,
    finite_float,
    model_from_args,
    nonneg_float,
    output_file,
    positive_float,
    staged,
)
from slipcas.cli._progress import add_progress_arguments, progress_mode
from slipcas.models.registry import model_names

# the layers this command runs, loaded when first used: a bad argument is refused first
_control = lazy_import("slipcas.control")

#: file types of --plot (matplotlib infers the format from the suffix)
PLOT_SUFFIXES = (".png", ".pdf", ".svg")

DESCRIPTION = """\
Build a deadbeat control table: for every cell of a 4-D grid of the current apex
(z [m], ydot [m/s]) and the goal apex (z* [m], ydot* [m/s]) at fixed spring k [N/m]
and damping d [N s/m], the control that makes the chosen return map land on the goal
in one stride (thesis eq. 3.9 / 3.18).

Controls: slip  theta_td [rad], rho_td [m], rho_lo [m];
          tdslip theta_td [rad], tau0 [N m], t_f [s].
Grids are MIN MAX COUNT; defaults are the thesis' Table 3.1 (slip) / 3.3 (tdslip)
goal ranges with 5 points, k and d the middle of their ranges.  Model constants:
--mass [kg], --rho0 [m], --g [m/s^2].  Limits: --theta-min/--theta-max [rad],
--rho-min [m], --tau-max [N m], --tf-min/--tf-max [s].

Map: --map exact (default) inverts the exact return map, so every grid cell lands on
its goal (a table is built offline: 5 s for the default slip grid, 15-35 s for tdslip).
--map approx inverts the AAS (10-30x faster to build), but its controls miss the goal
on the exact map by the AAS error; measured on the default grids (32 cells each):
slip up to 0.8 % in height and 11 % in speed, tdslip (m = 3 or 4 kg) up to 7.6 % and
23 %.  Every build checks cells on the exact map, prints the miss and stores it in the
table's info["exact_miss"].

Writes OUT.csv (one row per cell, units in the header, infeasible cells with empty
controls and the reason) and OUT.npz (load with slipcas.control.DeadbeatTable.load).
Arguments are checked before anything is built; outputs are written all or nothing."""

EPILOG = """\
exit codes: 0 success; 1 Dask scheduler lost or unreachable; 2 bad input (nothing written)
example:    slipcas table --model tdslip --z 0.25 0.35 10 --ydot 1.2 1.8 10 \\
              --z-goal 0.25 0.35 10 --ydot-goal 1.2 1.8 10 --out td.csv --plot td.png"""


def register(subparsers) -> None:
    """Add the ``slipcas table`` subcommand and its options to the parser."""
    p = subparsers.add_parser(
        "table", help="deadbeat control table over current/goal apex grids (CSV + npz, SI units)",
        description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--model", choices=model_names(), required=True, help="hopper model")
    p.add_argument("--map", choices=("exact", "approx"), default="exact",
                   help="map to invert (default exact; approx builds faster but misses the goal on the "
                        "exact map by up to several percent, see above)")
    for flag, unit in (("--z", "m"), ("--ydot", "m/s"), ("--z-goal", "m"), ("--ydot-goal", "m/s")):
        p.add_argument(flag, nargs=3, type=finite_float, metavar=("MIN", "MAX", "COUNT"), default=None,
                       help=f"grid of the {'goal ' if 'goal' in flag else 'current '}apex "
                            f"{'height' if flag.startswith('--z') else 'speed'} [{unit}]")
    p.add_argument("--k", type=positive_float, default=None,
                   help="leg spring [N/m] (default: middle of the range)")
    p.add_argument("--d", type=nonneg_float, default=None,
                   help="leg damping [N s/m] (default: middle of the range)")
    add_model_arguments(p)
    p.add_argument("--theta-min", type=finite_float, default=None, help="min touchdown angle [rad] (default -pi/3)")
    p.add_argument("--theta-max", type=finite_float, default=None, help="max touchdown angle [rad] (default pi/6)")
    p.add_argument("--rho-min", type=positive_float, default=None, help="min leg length [m] (default 0.6 rho0)")
    p.add_argument("--tau-max", type=positive_float, default=None, help="max |hip torque| [N m] (default 20)")
    p.add_argument("--tf-min", type=positive_float, default=None,
                   help="min torque ramp duration [s] (default 0.02)")
    p.add_argument("--tf-max", type=positive_float, default=None,
                   help="max torque ramp duration [s] (default 0.3)")
    p.add_argument("--no-fallback", action="store_true",
                   help="skip the Ipopt fallback on cells where Newton fails (faster; no closest apex)")
    p.add_argument("--out", type=output_file(".csv"), default="deadbeat_table.csv", metavar="OUT.csv",
                   help="output path ending in .csv; OUT.csv and OUT.npz are written (default deadbeat_table.csv)")
    p.add_argument("--plot", type=output_file(*PLOT_SUFFIXES), default=None, metavar="OUT.png",
                   help="heat maps of the controls over the goal grid at the middle current apex "
                        "(.png, .pdf or .svg)")
    add_progress_arguments(p)
    add_cluster_arguments(p)
    p.set_defaults(func=run)


def grid_arguments(args) -> list:
    """The four ``MIN MAX COUNT`` grids as ``(min, max, count)`` or None; CliError naming
    the argument for a COUNT that is not a positive integer, MAX < MIN, a single point
    with MAX != MIN, or a non-positive height."""
    grids = []
    for name in ("z", "ydot", "z_goal", "ydot_goal"):
        val = getattr(args, name)
        flag = "--" + name.replace("_", "-")
        if val is None:
            grids.append(None)
            continue
        lo, hi, n = val
        if n != int(n) or n < 1:
            raise CliError(f"argument {flag}: COUNT must be a positive integer, got {n:g}")
        if hi < lo or (n > 1 and hi == lo):
            raise CliError(f"argument {flag}: MAX must be above MIN, got {lo:g} {hi:g}")
        if name.startswith("z") and lo <= 0:
            raise CliError(f"argument {flag}: apex heights must be positive [m], got MIN {lo:g}")
        grids.append((lo, hi, int(n)))
    return grids


def run(args) -> int:
    """Run ``slipcas table`` with the parsed ``args``; return the exit code (0 done, 2 bad
    argument; docs/guide/cli.rst lists every code)."""
    grids = grid_arguments(args)
    out = Path(args.out)
    npz = out.with_suffix(".npz")
    msg = check_output(str(npz), "--out")
    if msg:
        return fail("table", msg)
    DeadbeatLimits, build_table = _control.DeadbeatLimits, _control.build_table

    cli_cluster.check_args(args)
    try:
        model = model_from_args(args)
        r = model.ranges
        k = args.k if args.k is not None else sum(r["k"]) / 2
        d = args.d if args.d is not None else sum(r["d"]) / 2
        limits = DeadbeatLimits(theta_min=args.theta_min, theta_max=args.theta_max, rho_min=args.rho_min,
                                tau_max=args.tau_max, t_f_min=args.tf_min, t_f_max=args.tf_max)
        with cli_cluster.from_args(args) as where:
            table = build_table(model, *grids, p=(k, d), map=args.map, limits=limits,
                                fallback=not args.no_fallback, progress=progress_mode(args), executor=where.executor)
    except cluster.ClusterLost as e:
        fail("table", str(e))
        return 1
    except ValueError as e:
        return fail("table", str(e))
    with staged(out, npz, args.plot) as (tmp_csv, tmp_npz, tmp_plot):
        table.write_csv(tmp_csv)
        table.write_npz(tmp_npz)
        if args.plot:
            import matplotlib.pyplot as plt

            plt.close(table.plot(tmp_plot))
    info = table.info
    print(f"{info['cells']} cells in {table.build_seconds:.2f} s ({info['rate_cells_per_s']:.0f} cells/s): "
          f"{info['newton']} newton, {info['nlp']} nlp fallback, {info['infeasible']} infeasible")
    miss = info.get("exact_miss")
    if miss:
        print(f"{table.map_kind} table checked on the exact map at {miss['points']} grid cells: misses the goal "
              f"by up to {100 * miss['z_max']:.3g} % in height and {100 * miss['ydot_max']:.3g} % in speed "
              f"(median {100 * miss['z_median']:.3g} %, {100 * miss['ydot_median']:.3g} %)")
    print(f"wrote {out} and {npz}")
    if args.plot:
        print(f"wrote {args.plot}")
    return 0

"""``slipcas step``: one stride of a model, printed."""
from __future__ import annotations

import argparse

import numpy as np

import slipcas
from slipcas.cli._common import CliError, finite_float
from slipcas.cli._progress import add_progress_arguments
from slipcas.models.registry import model_from_name, model_names


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``slipcas step`` subcommand and its options to the parser."""
    p = sub.add_parser(
        "step",
        help="simulate one apex-to-apex stride and print the next apex and event times",
        description=(
            "One stride of the exact (or approximate) return map. Units: apex height z [m], "
            "speed ydot [m/s], spring k [N/m], damping d [N s/m]; SLIP controls "
            "theta_td [rad] rho_td [m] rho_lo [m]; TD-SLIP controls theta_td [rad] tau0 [N m] t_f [s]."
        ),
    )
    p.add_argument("--model", choices=model_names(), default="slip")
    p.add_argument("--X", nargs=2, type=finite_float, metavar=("Z", "YDOT"), help="apex [m, m/s] (default: mid-range)")
    p.add_argument("--u", nargs=3, type=finite_float, metavar=("U1", "U2", "U3"), help="controls (see above)")
    p.add_argument("--p", nargs=2, type=finite_float, metavar=("K", "D"), help="[k N/m, d N s/m] (default: mid-range)")
    p.add_argument("--approx", action="store_true", help="use the approximate analytic map (AAS)")
    add_progress_arguments(p)
    p.set_defaults(func=run)


def run(args) -> int:
    """Run ``slipcas step`` with the parsed ``args``; return the exit code (0 done, 2 bad
    argument; docs/guide/cli.rst lists every code)."""
    import sys

    if args.X is not None and args.X[0] <= 0:
        raise CliError(f"argument --X: apex height Z must be positive [m], got {args.X[0]:g}")
    if args.p is not None and (args.p[0] <= 0 or args.p[1] < 0):
        raise CliError(f"argument --p: need K > 0 [N/m] and D >= 0 [N s/m], got {args.p[0]:g} {args.p[1]:g}")
    model = model_from_name(args.model)
    mid = {k: sum(v) / 2 for k, v in model.ranges.items()}
    X = args.X or [mid["z"], mid["ydot"]]
    p = args.p or [mid["k"], mid["d"]]
    u = args.u or model.example_control()
    try:
        r = model.evaluate(X, u, p, kind="approx" if args.approx else "exact")
    except (ValueError, slipcas.StepError) as exc:
        print(f"slipcas step: {type(exc).__name__}: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    names = ", ".join(f"{n}={v:g}" for n, v in zip(model.control_names, u))
    print(f"{type(model).__name__} {'approximate (AAS)' if args.approx else 'exact'} stride")
    print(f"  apex     z = {X[0]:.6f} m, ydot = {X[1]:.6f} m/s;  k = {p[0]:g} N/m, d = {p[1]:g} N s/m")
    print(f"  controls {names}")
    print(f"  events   touchdown {r.t_td:.6f} s after apex; bottom {r.t_b:.6f} s and liftoff "
          f"{r.t_lo:.6f} s after touchdown")
    Xn = np.asarray(r.X_next)
    print(f"  next apex z = {Xn[0]:.9f} m, ydot = {Xn[1]:.9f} m/s  (stride {r.t_stride:.6f} s)")
    return 0

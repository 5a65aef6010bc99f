"""``slipcas analyze``: periodic gaits, their multipliers, continuation, viability, basins."""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import slipcas
from slipcas import analysis, cluster
from slipcas._lazy import lazy_import
from slipcas.cli import _cluster as cli_cluster
from slipcas.cli._cluster import add_arguments as add_cluster_arguments
from slipcas.cli._common import (
    CliError,
    add_model_arguments,
    check_output,
    check_output_dir,
    finite_float,
    model_from_args,
    positive_float,
    positive_int,
)
from slipcas.cli._progress import add_progress_arguments, progress_mode
from slipcas.models.registry import model_names

# the layers this command runs, loaded when first used: a bad argument is refused first
_control = lazy_import("slipcas.control")

UNITS = ("Units: apex height z [m], forward speed ydot [m/s], spring k [N/m], damping d [N s/m], "
         "energy [J], touchdown angle theta_td [rad] (negative: toe ahead of the hip); SLIP controls "
         "theta_td [rad] rho_td [m] rho_lo [m], TD-SLIP controls theta_td [rad] tau0 [N m] t_f [s]. "
         "Multipliers are dimensionless.")

#: vibly's SLIP demo: m = 80 kg, rho0 = 1 m, k = 8200 N/m, no damping, the energy of the apex
#: z = 0.85 m, ydot = 5.5 m/s; 180 heights (normalised 0.1 ... 0.995) x 161 angles (-70 ... 10 deg)
VIBLY = dict(mass=80.0, rho0=1.0, k=8200.0, d=0.0, z_apex=0.85, ydot_apex=5.5)


def _common(p: argparse.ArgumentParser, backend: str = "vm") -> None:
    p.add_argument("--model", choices=model_names(), default="slip", help="hopper model (default slip)")
    add_model_arguments(p)
    p.add_argument("--map", choices=("exact", "approx"), default="exact", help="return map (default exact)")
    p.add_argument("--backend", choices=("vm", "c"), default=backend,
                   help=f"CasADi virtual machine or compiled C (default {backend})")
    p.add_argument("--p", nargs=2, type=finite_float, metavar=("K", "D"),
                   help="spring [N/m] and damping [N s/m] (default: mid-range of the model; viability: D = 0)")
    p.add_argument("--plot", type=str, default=None, metavar="OUT.png", help="write a figure (.png, .pdf, .svg)")
    p.add_argument("--out", type=str, default=None, metavar="FOLDER",
                   help="save the result as FOLDER/<analysis>.npz (reload with slipcas.analysis.load_result)")
    add_progress_arguments(p)


def _gait_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--u", nargs=3, type=finite_float, metavar=("U1", "U2", "U3"),
                   help="controls (see the units above; default: the model's example control)")
    p.add_argument("--X0", nargs=2, type=finite_float, metavar=("Z", "YDOT"), help="initial apex guess [m, m/s]")
    p.add_argument("--free", default=None, metavar="CONTROL",
                   help="a control solved for (e.g. theta_td) so that the gait meets --target-z/--target-ydot")
    p.add_argument("--target-z", type=positive_float, default=None, metavar="Z", help="apex height to meet [m]")
    p.add_argument("--target-ydot", type=positive_float, default=None, metavar="YDOT",
                   help="apex speed to meet [m/s]")


def _grid_arg(p, name, what, unit):
    p.add_argument(name, nargs=3, type=finite_float, metavar=("START", "STOP", "N"),
                   help=f"{what}: N values from START to STOP [{unit}]")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``slipcas analyze`` subcommand and its options to the parser."""
    p = sub.add_parser("analyze", help="fixed points, multipliers, continuation, viability and basins of gaits",
                       description="Gait analysis on the return maps. " + UNITS)
    asub = p.add_subparsers(dest="analysis", metavar="<analysis>")

    fp = asub.add_parser("fixed-point", help="a periodic gait and its Floquet multipliers",
                         description="A fixed point X = map(X, u, p) of the apex map and its multipliers. " + UNITS)
    _common(fp)
    _gait_args(fp)
    fp.set_defaults(func=run)

    ct = asub.add_parser("continuation", help="a gait followed along k, d or a control, with its multipliers",
                         description="Follow a fixed point along a parameter; folds (multiplier +1) and flips "
                                     "(-1) are flagged. " + UNITS)
    _common(ct)
    _gait_args(ct)
    ct.add_argument("--param", required=True, metavar="NAME",
                    help="k [N/m], d [N s/m] or a control name (theta_td [rad], tau0 [N m], ...)")
    _grid_arg(ct, "--values", "parameter values", "unit of --param")
    ct.set_defaults(func=run)

    vb = asub.add_parser("viability", help="viability kernel over apex height x touchdown angle at fixed energy",
                         description="Viability kernel of the apex map (state: apex height at a fixed energy; "
                                     "action: touchdown angle; failure: a fall or ydot <= 0). --vibly sets "
                                     "vibly's SLIP demo (m 80 kg, k 8200 N/m, no damping, E of z 0.85 m, "
                                     "ydot 5.5 m/s, its 180 x 161 grid). " + UNITS)
    _common(vb, backend="c")
    vb.add_argument("--vibly", action="store_true", help="vibly's SLIP setting (overrides model, p, grids, energy)")
    vb.add_argument("--energy", type=positive_float, default=None, metavar="E", help="mechanical energy [J]")
    _grid_arg(vb, "--z", "apex heights", "m")
    _grid_arg(vb, "--theta", "touchdown angles", "rad")
    vb.add_argument("--threads", type=positive_int, default=1, help="threads of the compiled batch (default 1)")
    add_cluster_arguments(vb)
    vb.set_defaults(func=run)

    bs = asub.add_parser("basin", help="initial apexes from which a controller reaches its goal",
                         description="Basin of attraction of a deadbeat or adaptive controller on a grid of "
                                     "initial apexes, with a relative parameter error. " + UNITS)
    _common(bs)
    bs.add_argument("--goal", nargs=2, type=positive_float, metavar=("Z", "YDOT"), help="goal apex [m, m/s]")
    _grid_arg(bs, "--z", "initial apex heights", "m")
    _grid_arg(bs, "--ydot", "initial apex speeds", "m/s")
    bs.add_argument("--controller", choices=("deadbeat", "adaptive"), default="deadbeat")
    bs.add_argument("--p-hat-ratio", nargs=2, type=positive_float, default=(1.0, 1.0), metavar=("RK", "RD"),
                    help="the controller's estimate over the truth, k_hat/k and d_hat/d (default 1 1)")
    _grid_arg(bs, "--k-ratios", "parameter basin instead: initial k_hat/k values", "dimensionless")
    _grid_arg(bs, "--d-ratios", "parameter basin instead: initial d_hat/d values", "dimensionless")
    bs.add_argument("--start", nargs=2, type=positive_float, metavar=("Z", "YDOT"),
                    help="initial apex of the parameter basin [m, m/s] (default: 2 %% above / 3 %% below the goal)")
    bs.add_argument("--strides", type=positive_int, default=8, help="strides per initial apex (default 8)")
    bs.add_argument("--tol", type=positive_float, default=1e-6, help="relative apex error counted as reached")
    add_cluster_arguments(bs)
    bs.set_defaults(func=run)
    p.set_defaults(func=lambda args: (p.print_help(), 0)[1])


def _grid(values, name, unit):
    if values is None:
        return None
    start, stop, n = values
    if not float(n).is_integer() or n < 2:
        raise CliError(f"argument {name}: N must be an integer >= 2, got {n:g}")
    if not stop > start:
        raise CliError(f"argument {name}: STOP must be greater than START [{unit}], got {start:g} {stop:g}")
    import numpy as np

    return np.linspace(start, stop, int(n))


def _checks(args) -> None:
    for msg in (check_output(args.plot, "--plot", (".png", ".pdf", ".svg")), check_output_dir(args.out, "--out")):
        if msg:
            raise CliError(msg)
    if args.p is not None and (args.p[0] <= 0 or args.p[1] < 0):
        raise CliError(f"argument --p: need K > 0 [N/m] and D >= 0 [N s/m], got {args.p[0]:g} {args.p[1]:g}")
    if getattr(args, "X0", None) is not None and args.X0[0] <= 0:
        raise CliError(f"argument --X0: apex height Z must be positive [m], got {args.X0[0]:g}")


def _grids(args) -> dict:
    """Every ``START STOP N`` grid of the analysis (None where not given), checked."""
    grids = {}
    for name, unit in (("values", "param"), ("z", "m"), ("theta", "rad"), ("ydot", "m/s"),
                       ("k_ratios", "dimensionless"), ("d_ratios", "dimensionless")):
        if hasattr(args, name):
            grids[name] = _grid(getattr(args, name), f"--{name.replace('_', '-')}", unit)
    return grids


def _target(args, model) -> dict | None:
    """The apex to meet with ``--free`` (``{"z": ..., "ydot": ...}``), or None; CliError for
    --free without a target, a target without --free or an unknown control."""
    if getattr(args, "free", None) is not None:
        if args.free not in model.control_names:
            raise CliError(f"argument --free: must be one of {list(model.control_names)}, got {args.free!r}")
        target = {k: v for k, v in (("z", args.target_z), ("ydot", args.target_ydot)) if v is not None}
        if not target:
            raise CliError("argument --free: give --target-z and/or --target-ydot to meet")
        return target
    if getattr(args, "target_z", None) is not None or getattr(args, "target_ydot", None) is not None:
        raise CliError("argument --target-z/--target-ydot: needs --free CONTROL")
    return None


def _check_continuation(args, model, grids) -> None:
    known = ["k", "d", *model.control_names]
    if args.param not in known:
        raise CliError(f"argument --param: must be one of {known}, got {args.param!r}")
    if grids["values"] is None:
        raise CliError("argument --values: required (START STOP N)")


def _analyse(args, model, p, grids, target):
    """The analysis' result (exceptions of the analysis pass through)."""
    rmap = model.map(args.map, compiled=args.backend == "c")
    progress = progress_mode(args)
    if args.analysis == "fixed-point":
        return analysis.find_fixed_point(rmap, args.u or model.example_control(), p, X0=args.X0,
                                         free=args.free, target=target)
    if args.analysis == "continuation":
        return analysis.continuation(rmap, args.u or model.example_control(), p, args.param, grids["values"],
                                     X0=args.X0, free=args.free, target=target, progress=progress)
    with cli_cluster.from_args(args) as where:
        if args.analysis == "viability":
            return _viability(args, model, rmap, p, grids, progress, where.executor)
        return _basin(args, model, rmap, p, grids, progress, where.executor)


def _write(args, res) -> None:
    """--out (the result as .npz) and --plot (its figure)."""
    if args.out:
        Path(args.out).mkdir(parents=True, exist_ok=True)
        path = res.save(Path(args.out) / f"{args.analysis.replace('-', '_')}.npz")
        print(f"saved {path}")
    if args.plot:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        res.plot()
        plt.savefig(args.plot, dpi=120)
        plt.close("all")
        print(f"wrote {args.plot}")


def run(args) -> int:
    """Run ``slipcas analyze`` with the parsed ``args``; return the exit code (0 done, 2 bad
    argument; docs/guide/cli.rst lists every code)."""
    import sys

    _checks(args)
    grids = _grids(args)
    if args.analysis == "viability" and args.vibly:
        args.model, args.mass, args.rho0, args.g = "slip", VIBLY["mass"], VIBLY["rho0"], 9.81
    try:
        model = model_from_args(args)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    target = _target(args, model)
    if args.analysis == "continuation":
        _check_continuation(args, model, grids)
    mid = {k: sum(v) / 2 for k, v in model.ranges.items()}
    p = list(args.p) if args.p is not None else [mid["k"], mid["d"]]
    if args.analysis in ("viability", "basin"):
        cli_cluster.check_args(args)
    try:
        res = _analyse(args, model, p, grids, target)
    except cluster.ClusterLost as exc:
        print(f"slipcas analyze {args.analysis}: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    except (slipcas.StepError, analysis.NoFixedPoint, analysis.NoViableCell) as exc:
        print(f"slipcas analyze {args.analysis}: {type(exc).__name__}: {' '.join(str(exc).split())}",
              file=sys.stderr)
        return 1
    except ValueError as exc:
        raise CliError(str(exc)) from None
    print(res.summary())
    _write(args, res)
    return 0


def _viability(args, model, rmap, p, grids, progress, executor=None):
    if args.vibly:
        E = VIBLY["mass"] * (VIBLY["ydot_apex"] ** 2 / 2 + model.g * VIBLY["z_apex"])
        import numpy as np

        z = np.linspace(0.1, 1.0, 181)[:-1] * E / (model.m * model.g)
        theta = np.sort(-np.radians(np.linspace(-10.0, 70.0, 161)))
        p = [VIBLY["k"], VIBLY["d"]]
    else:
        if args.p is None:  # conservative by default: the state grid is one energy level
            p = [p[0], 0.0]
        if args.energy is None or grids["z"] is None or grids["theta"] is None:
            raise CliError("argument --energy/--z/--theta: give all three (or --vibly)")
        E, z, theta = args.energy, grids["z"], grids["theta"]
        if not all(-math.pi / 2 < t < math.pi / 2 for t in theta):
            raise CliError("argument --theta: touchdown angles must lie in (-pi/2, pi/2) [rad]")
        if z[0] <= 0:
            raise CliError("argument --z: apex heights must be positive [m]")
    return analysis.viability(rmap, z, theta, p, E, threads=args.threads, progress=progress, executor=executor)


def _basin(args, model, rmap, p, grids, progress, executor=None):
    from functools import partial

    import numpy as np

    AdaptiveController, Deadbeat = _control.AdaptiveController, _control.Deadbeat

    mid = {k: sum(v) / 2 for k, v in model.ranges.items()}
    goal = np.array(args.goal) if args.goal is not None else np.array([mid["z"], mid["ydot"]])
    z = grids["z"] if grids["z"] is not None else goal[0] * np.linspace(0.95, 1.05, 5)
    y = grids["ydot"] if grids["ydot"] is not None else goal[1] * np.linspace(0.9, 1.1, 5)
    if z[0] <= 0 or y[0] <= 0:
        raise CliError("argument --z/--ydot: initial apex heights [m] and speeds [m/s] must be positive")
    p_hat = np.array(p) * np.array(args.p_hat_ratio)
    if (grids["k_ratios"] is None) != (grids["d_ratios"] is None):
        raise CliError("argument --k-ratios/--d-ratios: give both for a parameter basin")
    if grids["k_ratios"] is not None and (grids["k_ratios"][0] <= 0 or grids["d_ratios"][0] <= 0):
        raise CliError("argument --k-ratios/--d-ratios: ratios must be positive")
    if args.controller == "deadbeat":  # a factory: with an executor each worker builds its own
        ctrl = partial(Deadbeat, model, map=args.map)
    else:
        ctrl = partial(AdaptiveController, model, p_hat, predictor=args.map, deadbeat=args.map, compiled=False)
    if executor is None:
        ctrl = ctrl()
    if grids["k_ratios"] is not None:
        start = np.array(args.start) if args.start is not None else goal * np.array([1.02, 0.97])
        return analysis.parameter_basin(ctrl, start, goal, p, grids["k_ratios"], grids["d_ratios"],
                                        plant=model.map("exact", compiled=args.backend == "c"), strides=args.strides,
                                        tol=args.tol, progress=progress, executor=executor)
    return analysis.basin(ctrl, goal, p, z, y, p_hat=p_hat, plant=model.map("exact", compiled=args.backend == "c"),
                          strides=args.strides, tol=args.tol, progress=progress, executor=executor)

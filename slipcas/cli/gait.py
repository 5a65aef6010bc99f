"""``slipcas gait``: gait metrics and figures of a planar running log (thesis section 4.3).

Exit codes: 0 done; 2 bad argument or bad log (one line naming the file, row and reason;
nothing written).
"""
from __future__ import annotations

import argparse
from pathlib import Path

from slipcas._lazy import lazy_import
from slipcas.cli._bag import add_bag_arguments, log_input, run_bag_options
from slipcas.cli._common import (
    CliError,
    check_output,
    fail,
    output_dir,
    positive_float,
    staged,
)
from slipcas.cli._progress import add_progress_arguments, progress_mode
from slipcas.progress import Stages

# the layers this command runs, loaded when first used: a bad argument is refused first
_identification = lazy_import("slipcas.identification")
_identification_running = lazy_import("slipcas.identification.running")
_identification_running_plotting = lazy_import("slipcas.identification.running.plotting")

DESCRIPTION = """\
Gait of a planar running log: hop frequency [Hz], horizontal speed [m/s], stride length
[m], flight and stance times [s], duty cycle [-], maximum leg compression [% of rho0],
apex height [m] and energy change per stride [J with --mass, else J/kg], per stride and
summarised; figures like the thesis' Figs. 4.13 and 4.15-4.19 with --plot.

Log format (CSV): optional '#' comment lines, a header, numeric rows.  Columns time, y
(horizontal hip position), z (hip height), theta (leg angle from vertical), optional tau
(hip torque), rho (leg length), contact (0/1), each with its unit in brackets, e.g.
'time [s],y [m],z [m],theta [rad],tau [N m]'; names and units can be given with the
--*-col and --*-unit options.  Strides are apex -> touchdown -> bottom -> liftoff -> apex;
what is not running (start, stop, falls, resting, non-ballistic flights) is excluded and
listed.  Units of the options: --rho0 in m, --mass in kg, --g in m/s^2."""

EPILOG = """\
exit codes: 0 done; 2 bad argument or bad log: missing column, time not increasing, no
            strides, units off (one line naming file, row and reason; nothing written)
examples:   slipcas gait --example --plot figs --json gait.json
            slipcas gait run.csv --rho0 0.225 --mass 2.58 --time-unit ms --length-unit mm"""


def _json(text: str) -> str:
    msg = check_output(text, "--json", (".json",))
    if msg:
        raise argparse.ArgumentTypeError(msg.split(": ", 1)[1])
    return text


def add_log_arguments(p, with_time: bool = True) -> None:
    """Column-name and unit options of running logs (shared with ``identify --running``,
    whose ``--time-col``/``--time-unit`` already exist: ``with_time=False``)."""
    g = p if not isinstance(p, argparse.ArgumentParser) else p.add_argument_group(
        "running-log columns and units")
    for q, what in (("time", "time"), ("y", "horizontal hip position"), ("z", "hip height"),
                    ("theta", "leg angle"), ("tau", "hip torque"), ("rho", "leg length"),
                    ("contact", "contact flag 0/1")):
        if q == "time" and not with_time:
            continue
        g.add_argument(f"--{q}-col", default=None, dest=f"{q}_column", metavar="NAME",
                       help=f"name of the {what} column (default: {q})")
    if with_time:
        g.add_argument("--time-unit", choices=("s", "ms", "us"), default=None, dest="time_unit",
                       help="unit of the time column [s], [ms] or [us] (default: header, else s)")
    g.add_argument("--length-unit", choices=("m", "mm"), default=None, dest="length_unit",
                   help="unit of y, z and rho [m] or [mm] (default: header, else m)")
    g.add_argument("--angle-unit", choices=("rad", "deg"), default=None, dest="angle_unit",
                   help="unit of theta [rad] or [deg] (default: header, else rad)")
    g.add_argument("--torque-unit", choices=("N m", "mN m"), default=None, dest="torque_unit",
                   help="unit of tau [N m] or [mN m] (default: header, else N m)")


READ_KEYS = ("time_column", "y_column", "z_column", "theta_column", "tau_column", "rho_column",
             "contact_column", "time_unit", "length_unit", "angle_unit", "torque_unit")


def read_options(args: argparse.Namespace) -> dict:
    """The read_run_log options given on the command line (columns, units, ROS bag)."""
    return {**{k: getattr(args, k) for k in READ_KEYS if getattr(args, k, None) is not None},
            **run_bag_options(args)}


def register(subparsers) -> None:
    """Add the ``slipcas gait`` subcommand and its options to the parser."""
    p = subparsers.add_parser(
        "gait", help="gait metrics [Hz, m/s, m, s, %%] and figures of a planar running log",
        description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("log", nargs="?", metavar="LOG.csv", type=log_input,
                   help="running log (see above), or a ROS bag with --topic/--field")
    p.add_argument("--example", action="store_true",
                   help="use the shipped example running log (the package's TD-SLIP simulation of the "
                        "thesis robot, 1 kHz, 0.2 mm)")
    p.add_argument("--rho0", type=positive_float, default=0.225,
                   help="leg rest length [m] (default 0.225, the thesis robot)")
    p.add_argument("--mass", type=positive_float, default=None,
                   help="body mass [kg]: energy change in J (default: per kg, J/kg)")
    p.add_argument("--g", type=positive_float, default=9.81, help="gravity [m/s^2] (default 9.81)")
    p.add_argument("--plot", metavar="DIR", type=output_dir, default=None,
                   help="write the five figures (PNG) into DIR (created if missing)")
    p.add_argument("--json", metavar="OUT.json", type=_json, default=None,
                   help="write the metrics (hop_frequency [Hz], speed [m/s], ... and per stride)")
    add_log_arguments(p)
    add_bag_arguments(p, running=True)
    add_progress_arguments(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``slipcas gait`` with the parsed ``args``; return the exit code (0 done, 2 bad
    argument; docs/guide/cli.rst lists every code)."""
    RunLogError, example_run_logs = _identification.RunLogError, _identification.example_run_logs
    gait_metrics, read_run_log, segment_run = _identification_running.gait_metrics, _identification_running.read_run_log, _identification_running.segment_run
    gait_figure_names, plot_gait = _identification_running_plotting.gait_figure_names, _identification_running_plotting.plot_gait

    if args.log is None and not args.example:
        raise CliError("LOG.csv: no log given; give LOG.csv or --example")
    if args.log is not None and args.example:
        raise CliError("--example: give either LOG.csv or --example")
    path = args.log or str(example_run_logs()[0])
    figs = gait_figure_names(path, args.plot) if args.plot is not None else {}
    finals = [*figs.values(), *([args.json] if args.json is not None else [])]
    stages = ["read", "segment", "metrics", *(f"figure {k}" for k in figs), *(["json"] if args.json else [])]
    with Stages(stages, "gait", enabled=progress_mode(args)) as bar:
        try:
            bar.stage("read")
            log = read_run_log(path, **read_options(args))
            bar.stage("segment")
            seg = segment_run(log, args.rho0, g=args.g)
            bar.stage("metrics")
            gm = gait_metrics(seg, m=args.mass)
        except (RunLogError, ValueError) as exc:
            bar.close()
            return fail("gait", str(exc))
        if figs:
            Path(args.plot).mkdir(parents=True, exist_ok=True)
        if finals:
            with staged(*finals) as temps:
                if figs:
                    plot_gait(seg, gm, args.plot, targets=dict(zip(figs, temps[:len(figs)])),
                              on_figure=lambda key: bar.stage(f"figure {key}"))
                if args.json is not None:
                    bar.stage("json")
                    gm.to_json(temps[-1])
    print(gm.text())
    for f in finals:
        print(f"wrote {f}")
    return 0

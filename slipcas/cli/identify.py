"""``slipcas identify``: k/m, d/m, r and (with one mass) k, d, m from vertical-hop logs.

Exit codes: 0 identified; 1 not identified (the fit cannot be trusted: reasons on
stderr, the numbers printed and the outputs written for diagnosis, marked
``"identified": false``); 2 bad argument or input, unit error (one line on stderr
naming the argument, file/row or unit; nothing written).
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from slipcas._lazy import lazy_import
from slipcas.atomic import umask_mode
from slipcas.cli._bag import add_bag_arguments, hop_bag_options, log_input
from slipcas.cli._common import (
    CliError,
    check_output,
    fail,
    finite_float,
    nonneg_float,
    nonneg_int,
    positive_float,
    staged,
)
from slipcas.cli._progress import add_progress_arguments, progress_mode
from slipcas.cli.gait import add_log_arguments, read_options
from slipcas.models.registry import model_class
from slipcas.progress import Stages

# the layers this command runs, loaded when first used: a bad argument is refused first
_identification = lazy_import("slipcas.identification")
_identification_running_plotting = lazy_import("slipcas.identification.running.plotting")

DESCRIPTION = """\
Identify a hopping robot's leg from vertical-hop (drop-test) logs (thesis section 4.2).

Heights alone determine k/m [1/s^2], d/m [1/s] and the liftoff velocity ratio
r = m/(m + m_leg) [-] of the stopper collision (4.3); these are always reported with
95 % intervals.  Absolute k [N/m], d [N s/m] and m [kg] need one mass: the leg mass
--m-leg [kg] or the body mass --mass [kg], each optionally with a standard deviation
(--m-leg-sd, --mass-sd [kg]) that is propagated into their intervals.  Intervals come
from the log-parameters, so they are always positive.

Log format (CSV): optional '#' comment lines, a header, numeric rows.  The time
column ('time', 't' or 'timestamp') and height column ('z' or 'height': height of the
body above the ground) are found by name or given with --time-col/--height-col; units
from the header ('time [ms]', 'z (mm)', 'time_ms', 'z_mm', quoted or not) or, for a
header without units, --time-unit s|ms|us and --height-unit m|mm|counts (counts need
--counts-per-m; a unit flag contradicting the header is an error naming both);
height [m] = value [unit] + --height-offset [m].
Held, resting, hand-lift and glitch parts of the log are excluded by physics and listed.

Units of the options: --rho0, --min-hop and --height-offset in m, --m-leg, --m-leg-sd,
--mass and --mass-sd in kg, --g in m/s^2, --cutoff in Hz, --counts-per-m in counts/m.
Output: k in N/m, d in N s/m, m in kg, k/m in 1/s^2, d/m in 1/s."""

EPILOG = """\
exit codes: 0 identified; 1 not identified (reasons printed; outputs written for
            diagnosis with "identified": false); 2 bad argument, bad log or unit error
            (one line naming it; nothing written)
running:    slipcas identify --running LOG.csv ... identifies k and d from running strides
            (planar logs: time, y, z, theta[, tau, rho, contact]) with the exact map; see
            --running options below (--mass is then the model's body mass [kg])
examples:   slipcas identify --example --plot fit.png --json fit.json
            slipcas identify --running --example --json run_fit.json
            slipcas identify rig.csv --rho0 0.225 --m-leg 0.30 --m-leg-sd 0.02 \\
                --time-col stamp --time-unit ms --height-col enc --height-unit counts \\
                --counts-per-m 5000 --height-offset 0.2"""


def _png(text: str) -> str:
    msg = check_output(text, "--plot", (".png",))
    if msg:
        raise argparse.ArgumentTypeError(msg.split(": ", 1)[1])
    return text


def _json(text: str) -> str:
    msg = check_output(text, "--json", (".json",))
    if msg:
        raise argparse.ArgumentTypeError(msg.split(": ", 1)[1])
    return text


def register(subparsers) -> None:
    """Add the ``slipcas identify`` subcommand and its options to the parser."""
    p = subparsers.add_parser(
        "identify", help="identify k/m, d/m, r and k [N/m], d [N s/m], m [kg] from hop CSV logs",
        description=DESCRIPTION, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("logs", nargs="*", metavar="LOG.csv", type=log_input,
                   help="hop logs (see format above), or ROS bags with --topic/--field")
    p.add_argument("--example", action="store_true",
                   help="use the shipped synthetic logs (thesis Table 4.2 values: k=2350 N/m, "
                        "d=6.09 N s/m, m=2.58 kg; rho0=0.225 m, m_leg=0.3 kg)")
    p.add_argument("--rho0", type=positive_float, default=None,
                   help="leg rest length = touchdown/liftoff height [m] (0.225 with --example)")
    p.add_argument("--m-leg", type=nonneg_float, default=None, dest="m_leg",
                   help="leg mass picked up by the stopper at liftoff, eq. (4.3) [kg] "
                        "(0.3 with --example); 0: no collision loss, then absolute values "
                        "need --mass")
    p.add_argument("--m-leg-sd", type=nonneg_float, default=None, dest="m_leg_sd",
                   help="standard deviation of --m-leg [kg] (default 0: exact)")
    p.add_argument("--mass", type=positive_float, default=None,
                   help="known body mass [kg]: the absolute scale instead of --m-leg")
    p.add_argument("--mass-sd", type=nonneg_float, default=None, dest="mass_sd",
                   help="standard deviation of --mass [kg] (default 0: exact)")
    g = p.add_argument_group("log columns and units")
    g.add_argument("--time-col", default=None, dest="time_column", metavar="NAME",
                   help="name of the time column (default: time, t or timestamp)")
    g.add_argument("--height-col", default=None, dest="height_column", metavar="NAME",
                   help="name of the height column (default: z or height)")
    g.add_argument("--time-unit", choices=("s", "ms", "us"), default=None, dest="time_unit",
                   help="unit of the time column: [s], [ms] or [us] (default: from the header, else s)")
    g.add_argument("--height-unit", choices=("m", "mm", "counts"), default=None,
                   dest="height_unit",
                   help="unit of the height column: [m], [mm] or encoder counts (default: "
                        "from the header, else m)")
    g.add_argument("--counts-per-m", type=positive_float, default=None, dest="counts_per_m",
                   help="encoder counts per metre of height [1/m] (with --height-unit counts)")
    g.add_argument("--height-offset", type=finite_float, default=None, dest="height_offset",
                   help="added to every height after the unit conversion [m] (default 0)")
    p.add_argument("--no-bottom", action="store_true",
                   help="fit apex heights only (thesis Table 4.1) instead of apex + bottom")
    p.add_argument("--fit", choices=("heights", "trajectory"), default="heights",
                   help="fit apex/bottom heights (default) or every sample of every stride")
    p.add_argument("--liftoff", choices=("stopper", "force"), default="stopper",
                   help="model liftoff: body back at rho0 (default, thesis) or leg force zero")
    p.add_argument("--solver", choices=("lm", "ipopt"), default="lm",
                   help="bounded Levenberg-Marquardt (default) or Ipopt")
    p.add_argument("--g", type=positive_float, default=9.81, help="gravity [m/s^2] (default 9.81)")
    p.add_argument("--cutoff", type=positive_float, default=30.0,
                   help="Butterworth low-pass cut-off for segmentation [Hz] (default 30)")
    p.add_argument("--min-hop", type=nonneg_float, default=0.005, dest="min_hop",
                   help="smallest apex above rho0 counted as a hop [m] (default 0.005)")
    p.add_argument("--plot", metavar="OUT.png", type=_png, default=None,
                   help="write measured vs fitted heights of one stride to OUT.png and the "
                        "whole-log overview(s) beside it (OUT_overview.png)")
    p.add_argument("--stride", type=nonneg_int, default=0, help="stride index for --plot (default 0)")
    p.add_argument("--json", metavar="OUT.json", type=_json, default=None,
                   help="write the full result")
    r = p.add_argument_group("running logs (--running)")
    r.add_argument("--running", action="store_true",
                   help="LOG.csv are planar running logs: identify k [N/m] and d [N s/m] from the "
                        "apex-to-apex strides with the exact map (--example: the shipped running logs)")
    r.add_argument("--model", choices=("tdslip", "slip"), default="tdslip",
                   help="model predicting the strides (default tdslip; its m = --mass [kg, default "
                        "2.58], rho0 = --rho0 [m, default 0.225], g = --g)")
    r.add_argument("--torque-profile", choices=("ramp", "constant"), default="ramp", dest="torque_profile",
                   help="TD-SLIP hip torque shape in stance (default ramp, 2.40)")
    r.add_argument("--map", choices=("exact", "approx"), default="exact",
                   help="map of the main fit (default exact; the other is fitted beside it)")
    r.add_argument("--torque-gain", action="store_true", dest="torque_gain",
                   help="also fit a gain [-] on the logged hip torque")
    r.add_argument("--angle-bias", action="store_true", dest="angle_bias",
                   help="also fit a bias [rad] added to the logged touchdown angles")
    r.add_argument("--torque", nargs=2, type=finite_float, metavar=("TAU0", "T_F"), default=None,
                   help="torque controls tau0 [N m] and t_f [s] for logs without a tau column")
    add_log_arguments(r, with_time=False)
    add_bag_arguments(p, running=True)
    add_progress_arguments(p)
    p.set_defaults(func=run)


def _check(args: argparse.Namespace) -> None:
    """Checks between arguments (after parsing, before any work); CliError naming one."""
    if not args.logs and not args.example:
        raise CliError("LOG.csv: no logs given; give LOG.csv files or --example")
    if args.rho0 is None:
        raise CliError("--rho0: required (leg rest length [m])")
    if args.m_leg is None and args.mass is None:
        raise CliError("--m-leg: required (leg mass [kg]; 0 if negligible) unless --mass [kg] "
                       "is given")
    if args.m_leg_sd is not None and args.m_leg is None:
        raise CliError("--m-leg-sd: needs --m-leg")
    if args.m_leg_sd and args.m_leg == 0:
        raise CliError("--m-leg-sd: a leg mass of 0 is exact; drop --m-leg-sd")
    if args.mass_sd is not None and args.mass is None:
        raise CliError("--mass-sd: needs --mass")
    if args.height_unit == "counts" and args.counts_per_m is None:
        raise CliError("--counts-per-m: required with --height-unit counts")
    if args.counts_per_m is not None and args.height_unit != "counts":
        raise CliError("--counts-per-m: only with --height-unit counts")


def run(args: argparse.Namespace) -> int:
    """Run ``slipcas identify`` with the parsed ``args``; return the exit code (0 done, 2 bad
    argument; docs/guide/cli.rst lists every code)."""
    if args.running:
        return _run_running(args)
    HopLogError, identify = _identification.HopLogError, _identification.identify

    logs = _hop_logs(args)
    _check(args)
    m_leg = None if args.m_leg is None else (args.m_leg, args.m_leg_sd or 0.0)
    mass = None if args.mass is None else (args.mass, args.mass_sd or 0.0)
    read = {k: getattr(args, k) for k in ("time_column", "height_column", "time_unit",
                                          "height_unit", "counts_per_m", "height_offset")
            if getattr(args, k) is not None}
    read.update(hop_bag_options(args))
    stages = [*IDENTIFY_STAGES, *(["plot"] if args.plot else []), *(["json"] if args.json else [])]
    with Stages(stages, "identify", enabled=progress_mode(args)) as bar:
        try:
            res = identify(logs, rho0=args.rho0, m_leg=m_leg, use_bottom=not args.no_bottom,
                           fit=args.fit, m=mass, g=args.g, liftoff=args.liftoff,
                           cutoff=args.cutoff, min_hop=args.min_hop, solver=args.solver,
                           on_stage=bar.stage, **read)
        except (HopLogError, ValueError) as exc:  # bad log, unit error, bad combination
            bar.close()
            return fail("identify", str(exc))
        if args.plot is not None and args.stride >= res.n_strides:
            bar.close()
            print(res.summary())
            return fail("identify", f"--stride: {args.stride} out of range (0..{res.n_strides - 1})")
        written: list[str] = []
        code = _write_outputs(res, args.plot, args.json, args.stride, written, bar.stage)
    print(res.summary())
    for final in written:
        print(f"wrote {final}")
    return code or _verdict(res)


#: Stages of a hop-log identification, as its progress bar shows them.
IDENTIFY_STAGES = ("read", "segment", "fit", "intervals")


def _hop_logs(args: argparse.Namespace) -> list[str]:
    """The LOG.csv paths, with the shipped logs and their rho0 and m_leg for --example."""
    EXAMPLE_M_LEG, EXAMPLE_RHO0, example_logs = _identification.EXAMPLE_M_LEG, _identification.EXAMPLE_RHO0, _identification.example_logs

    logs = list(args.logs)
    if args.example:
        logs += [str(p) for p in example_logs()]
        if args.rho0 is None:
            args.rho0 = EXAMPLE_RHO0
        if args.m_leg is None and args.mass is None:
            args.m_leg = EXAMPLE_M_LEG
    return logs


def _verdict(res) -> int:
    """Exit code of a result: 0 identified, 1 not (its reasons on stderr)."""
    if not res.identified:
        print("slipcas identify: not identified: " + "; ".join(res.reasons), file=sys.stderr)
        return 1
    return 0


def _write_outputs(res, plot: str | None, json_path: str | None, stride: int, written: list,
                   on_stage=None) -> int:
    """Render every output to a temporary file first, then move them all into place (their
    names appended to ``written``); ``on_stage("plot")``, ``on_stage("json")`` as each starts."""
    on_stage = on_stage or (lambda _name: None)
    staged: list[tuple[str, str]] = []
    try:
        if plot is not None:
            folder = Path(plot).resolve().parent
            tmp_dir = tempfile.mkdtemp(prefix=".slipcas-", dir=folder)
            tmp_plot = str(Path(tmp_dir) / Path(plot).name)
            on_stage("plot")
            for w in res.plot(tmp_plot, stride=stride):
                staged.append((w, str(Path(plot).parent / Path(w).name)))
        if json_path is not None:
            fd, tmp = tempfile.mkstemp(prefix=".slipcas-", suffix=".json",
                                       dir=Path(json_path).resolve().parent)
            os.close(fd)
            staged.append((tmp, json_path))
            on_stage("json")
            res.to_json(tmp)
        for tmp, final in staged:
            os.chmod(tmp, umask_mode())  # the user's umask, not mkstemp's 0600
            os.replace(tmp, final)
            written.append(final)
        staged = []
    except OSError as exc:
        return fail("identify", f"cannot write output: {exc}")
    finally:
        for tmp, _ in staged:
            if os.path.exists(tmp):
                os.unlink(tmp)
        if plot is not None and "tmp_dir" in locals() and os.path.isdir(tmp_dir):
            for f in os.listdir(tmp_dir):
                os.unlink(os.path.join(tmp_dir, f))
            os.rmdir(tmp_dir)
    return 0


def _run_running(args: argparse.Namespace) -> int:
    """``identify --running``: k and d from running logs (exit 2 for a bad log; nothing written)."""
    RunLogError, example_run_logs, identify_running = _identification.RunLogError, _identification.example_run_logs, _identification.identify_running

    logs = list(args.logs) + ([str(p) for p in example_run_logs()] if args.example else [])
    if not logs:
        raise CliError("LOG.csv: no logs given; give running LOG.csv files or --example")
    for opt in ("m_leg", "m_leg_sd", "mass_sd", "counts_per_m", "height_offset", "height_column"):
        if getattr(args, opt) is not None:
            raise CliError(f"--{opt.replace('_', '-')}: applies to hop logs, not with --running")
    model = _running_model(args)
    finals = [f for f in (args.plot, args.json) if f is not None]
    with Stages(["read and fit", *(["plot"] if args.plot else []), *(["json"] if args.json else [])],
                "identify --running", enabled=progress_mode(args)) as bar:
        bar.stage("read and fit")
        try:
            res = identify_running(logs, model=model, map=args.map, torque_gain=args.torque_gain,
                                   angle_bias=args.angle_bias, torque=args.torque, **read_options(args))
        except (RunLogError, ValueError) as exc:
            bar.close()
            return fail("identify", str(exc))
        _write_running_outputs(res, args.plot, args.json, bar.stage)
    print(res.summary())
    for f in finals:
        print(f"wrote {f}")
    return _verdict(res)


def _running_model(args: argparse.Namespace):
    """The model of ``identify --running`` (--model, --mass, --rho0, --g, --torque-profile)."""
    kw = {"m": args.mass if args.mass is not None else 2.58,
          "rho0": args.rho0 if args.rho0 is not None else 0.225, "g": args.g}
    if args.torque_profile != "ramp":
        kw["torque_profile"] = args.torque_profile
    try:
        return model_class(args.model)(**kw)
    except TypeError:
        raise CliError(f"--torque-profile: the {args.model} model has no torque profile") from None


def _write_running_outputs(res, plot: str | None, json_path: str | None, on_stage) -> None:
    """The running fit's figure and JSON, all or nothing."""
    finals = [f for f in (plot, json_path) if f is not None]
    if not finals:
        return
    plot_running_fit = _identification_running_plotting.plot_running_fit

    with staged(*finals) as temps:
        temps = list(temps)
        if plot is not None:
            on_stage("plot")
            plot_running_fit(res, temps.pop(0))
        if json_path is not None:
            on_stage("json")
            res.to_json(temps.pop(0))

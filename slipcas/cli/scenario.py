"""``slipcas scenario``: the thesis' adaptive-control example simulations (Figs. 3.3-3.16)
and ``exact-adaptive``, each as a PNG figure, a CSV of every stride and a printed table of
the final errors.

Exit codes: 0 done, 1 a run ended early (fall; outputs still written), 2 bad input (one
line on stderr naming the argument; nothing run, nothing written).
"""
from __future__ import annotations

import argparse

from slipcas._lazy import lazy_import
from slipcas.cli._common import check_output, fail, output_file, positive_int, staged
from slipcas.cli._progress import add_progress_arguments, progress_mode
from slipcas.progress import Stages

# the layers this command runs, loaded when first used: a bad argument is refused first
_control_studies = lazy_import("slipcas.control.studies")
_control_studies_open_loop = lazy_import("slipcas.control.studies.open_loop")
_control_studies_scenario_plots = lazy_import("slipcas.control.studies.scenario_plots")
_control_studies_scenarios = lazy_import("slipcas.control.studies.scenarios")

#: file types of --out (matplotlib infers the format from the suffix)
FIGURE_SUFFIXES = (".png", ".pdf", ".svg")

DESCRIPTION = """\
Run one of the thesis' example simulations of once-per-step adaptive control (eq. 3.8)
against a simulated plant (the exact map at 16 RK8 steps per stance segment, or the
scipy reference with --plant reference), draw its figure and print the final errors:
SSE_a (tracking, eq. 3.15), SSE_k, SSE_d (estimation, eqs. 3.13, 3.14), all in percent
of |X*|, k and d. Apex states are [z (m), ydot (m/s)], parameters k (N/m), d (N s/m),
time in s. The setups (true parameters, goals, stride counts) are listed in
slipcas.control.studies.scenarios and in --list."""

EPILOG = """\
exit codes: 0 success; 1 a run ended early (fall; outputs still written); 2 bad input
example:    slipcas scenario fig3.3 --out fig3.3.png --csv fig3.3.csv"""


def register(subparsers) -> None:
    """Add the ``slipcas scenario`` subcommand and its options to the parser."""
    p = subparsers.add_parser(
        "scenario", help="adaptive-control example simulations of the thesis (Figs. 3.3-3.16) with figures",
        description=DESCRIPTION, epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("name", nargs="?", help="scenario name (see --list)")
    p.add_argument("--list", action="store_true", help="list the scenarios, one line each")
    p.add_argument("--out", type=output_file(*FIGURE_SUFFIXES), metavar="FILE.png", default=None,
                   help="figure to write, .png, .pdf or .svg (default NAME.png in the current folder)")
    p.add_argument("--csv", type=output_file(".csv"), metavar="FILE.csv", default=None,
                   help="write every stride of every run (units in the header: apex m, m/s; k N/m; d N s/m; "
                        "times s)")
    p.add_argument("--plant", choices=("exact", "reference"), default="exact",
                   help="plant: exact map at 16 RK8 steps (default) or scipy DOP853 reference")
    p.add_argument("--strides", type=positive_int, default=None, help="override the number of strides")
    p.add_argument("--no-figure", action="store_true", help="do not draw the figure")
    add_progress_arguments(p)
    p.set_defaults(func=run)




def list_text() -> str:
    SCENARIO_NAME, SCENARIO_TITLE = _control_studies_open_loop.SCENARIO_NAME, _control_studies_open_loop.SCENARIO_TITLE
    SCENARIOS = _control_studies_scenarios.SCENARIOS

    width = max(len(n) for n in [*SCENARIOS, SCENARIO_NAME])
    return "\n".join([f"{n:{width}s}  {sc.title}" for n, sc in SCENARIOS.items()]
                     + [f"{SCENARIO_NAME:{width}s}  {SCENARIO_TITLE}"])


def run_open_loop_scenario(out: str | None, csv_path: str | None, strides: int | None) -> int:
    """``open-loop-4.3``: every setup of :mod:`slipcas.control.studies.open_loop` until it falls."""
    open_loop = _control_studies.open_loop

    results = open_loop.run_all(strides)
    with staged(out, csv_path) as (tmp_fig, tmp_csv):
        if tmp_fig is not None:
            open_loop.draw(results, tmp_fig)
        if tmp_csv is not None:
            open_loop.to_csv(results, tmp_csv)
    for r in results.values():
        print(r.summary())
    for path in (out, csv_path):
        if path is not None:
            print(f"wrote {path}")
    return 0


#: Unit of each column of a scenario CSV (the controls' from the model); none: dimensionless
#: or text.
CSV_UNITS = {
    "t": "s", "z": "m", "ydot": "m/s", "z_goal": "m", "ydot_goal": "m/s",
    "k_hat": "N/m", "d_hat": "N s/m", "k_true": "N/m", "d_true": "N s/m", "z_pred": "m", "ydot_pred": "m/s",
    "e_z": "m", "e_ydot": "m/s", "z_next": "m", "ydot_next": "m/s", "k_hat_next": "N/m", "d_hat_next": "N s/m",
    "t_td": "s", "t_b": "s", "t_lo": "s", "t_stride": "s", "err_a_pct": "%", "err_k_pct": "%", "err_d_pct": "%",
}


def csv_header_with_units(header: str, model) -> str:
    """The header line of a scenario CSV with each column's unit: ``z [m]``, ``theta_td [rad]``."""
    units = {**CSV_UNITS, **dict(zip(model.control_names, model.control_units))}
    return ",".join(f"{c} [{units[c]}]" if c in units else c for c in header.strip().split(","))


def _write_csv_with_units(res, path: str) -> None:
    """``res.to_csv(path)`` with the units in the header line."""
    res.to_csv(path)
    with open(path, newline="") as fh:
        header, rest = fh.readline(), fh.read()
    with open(path, "w", newline="") as fh:
        fh.write(csv_header_with_units(header, res.model) + "\n" + rest)


def run_and_write(name: str, out: str | None, csv_path: str | None, plant: str = "exact",
                  strides: int | None = None, figure: bool = True, model=None, progress=False,
                  echo: bool = True):
    """Run scenario ``name``, write the figure and CSV (all or nothing; an unwritable
    output raises :class:`~slipcas.cli._common.CliError`); return the ScenarioResult.

    ``progress`` (True, False or "force") draws a bar over the stages (run, figure, CSV);
    ``echo`` prints a ``wrote PATH`` line per file written."""
    draw = _control_studies_scenario_plots.draw
    run_scenario = _control_studies_scenarios.run_scenario

    fig_path = out if figure else None
    stages = ["run", *(["figure"] if fig_path else []), *(["csv"] if csv_path else [])]
    with Stages(stages, f"scenario {name}", enabled=progress) as bar:
        bar.stage("run")
        res = run_scenario(name, plant=plant, strides=strides, model=model)
        with staged(fig_path, csv_path) as (tmp_fig, tmp_csv):
            if tmp_fig is not None:
                bar.stage("figure")
                draw(res, tmp_fig)
            if tmp_csv is not None:
                bar.stage("csv")
                _write_csv_with_units(res, tmp_csv)
    for path in (fig_path, csv_path) if echo else ():
        if path is not None:
            print(f"wrote {path}")
    return res


def run(args: argparse.Namespace) -> int:
    """Run ``slipcas scenario`` with the parsed ``args``; return the exit code (0 done, 2 bad
    argument; docs/guide/cli.rst lists every code)."""
    SCENARIOS, summary_table = _control_studies_scenarios.SCENARIOS, _control_studies_scenarios.summary_table

    if args.list:
        print(list_text())
        return 0
    if not args.name:
        return fail("scenario", "give a scenario NAME or --list")
    SCENARIO_NAME = _control_studies_open_loop.SCENARIO_NAME

    if args.name not in SCENARIOS and args.name != SCENARIO_NAME:
        return fail("scenario", f"unknown scenario {args.name!r}; known: {', '.join([*SCENARIOS, SCENARIO_NAME])}")
    out = None if args.no_figure else (args.out or f"{args.name}.png")
    for path, what, suffixes in ((out, "--out", FIGURE_SUFFIXES), (args.csv, "--csv", (".csv",))):
        msg = check_output(path, what, suffixes)
        if msg:
            return fail("scenario", msg)
    if args.name == SCENARIO_NAME:  # the open loop: no controller, its gait and where it falls
        return run_open_loop_scenario(out, args.csv, args.strides)
    res = run_and_write(args.name, out, args.csv, plant=args.plant, strides=args.strides,
                        figure=not args.no_figure, progress=progress_mode(args))
    print(summary_table(res))
    return 0 if all(r.ok for r in res.results.values()) else 1

"""The ``slipcas`` command line.

Each subcommand lives in its own module of this package and exposes
``register(subparsers)``; modules are discovered automatically, so adding a
subcommand never touches this file.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from typing import Sequence

from slipcas import __version__
from slipcas.cli._common import CliError, Parser, fail
from slipcas.errors import CompileError, UnsafeCacheError

#: one line per subcommand, as ``slipcas --help`` lists them (each module's ``register``
#: gives the same line; a test checks): the listing needs no subcommand module imported
SUMMARIES = {
    "accuracy": "accuracy of the approximate analytic maps (AAS) against the exact map",
    "analyze": "fixed points, multipliers, continuation, viability and basins of gaits",
    "codegen": "export approx/exact maps, deadbeat and adaptive update as plain C (SI units)",
    "demo": "headline adaptive-control scenarios: figures and an error table",
    "gait": "gait metrics [Hz, m/s, m, s, %%] and figures of a planar running log",
    "identify": "identify k/m, d/m, r and k [N/m], d [N s/m], m [kg] from hop CSV logs",
    "robustness": "adaptive control on the robot plant: noise and mismatch study",
    "scenario": "adaptive-control example simulations of the thesis (Figs. 3.3-3.16) with figures",
    "step": "simulate one apex-to-apex stride and print the next apex and event times",
    "study": "adaptive-control Monte Carlo study (thesis Tables 3.2/3.4, Figs. 3.4/3.8/3.11/3.15)",
    "table": "deadbeat control table over current/goal apex grids (CSV + npz, SI units)",
}


def subcommands() -> list[str]:
    """The subcommand modules of this package (found without importing them)."""
    return sorted(i.name for i in pkgutil.iter_modules(__path__) if not i.name.startswith("_"))


def _chosen(argv: Sequence[str]) -> str | None:
    """The subcommand ``argv`` names (its first word that is not an option), if any."""
    first = next((a for a in argv if not a.startswith("-")), None)
    return first if first in subcommands() else None


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The ``slipcas`` parser. Without ``argv``: every subcommand in full (one module of
    this package each). With ``argv``: in full only the subcommand it names, the others as
    their one-line summaries, so that a command imports the modules of that subcommand
    only (``slipcas --help`` imports none)."""
    parser = Parser(
        prog="slipcas",
        description=(
            "Spring-mass hopper toolkit: SLIP / TD-SLIP return maps, deadbeat and "
            "adaptive control, hop identification. All quantities are SI: "
            "m, s, kg, N/m, N s/m, N m, rad."
        ),
    )
    parser.add_argument("--version", action="version", version=f"slipcas {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="<subcommand>")
    chosen = None if argv is None else _chosen(argv)
    for name in subcommands():
        if argv is None or name == chosen:
            importlib.import_module(f"{__name__}.{name}").register(sub)
        else:
            sub.add_parser(name, help=SUMMARIES.get(name, ""))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``slipcas ARGV``; return the exit code (0 ok, 1 a run failed, 2 bad argument).

    Usage errors (argparse, :class:`~slipcas.cli._common.CliError`) print one line on
    stderr and return 2 instead of raising ``SystemExit``, so tests can call this in-process;
    ``--help`` and ``--version`` still raise ``SystemExit(0)`` as argparse does.
    """
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser(argv)
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # a usage error (already printed on one line), or --help/--version
        if exc.code in (0, None):
            raise
        return exc.code if isinstance(exc.code, int) else 2
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    try:
        code = args.func(args)
    except CliError as exc:
        return fail(args.command, str(exc))
    except (CompileError, UnsafeCacheError) as exc:  # the compiled cache: not a bad argument
        fail(args.command, str(exc))
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return int(code or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

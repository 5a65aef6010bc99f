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


def build_parser() -> argparse.ArgumentParser:
    """The ``slipcas`` parser with every subcommand (one module of this package each)."""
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
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        register = getattr(module, "register", None)
        if register is not None:
            register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``slipcas ARGV``; return the exit code (0 ok, 1 a run failed, 2 bad argument).

    Usage errors (argparse, :class:`~slipcas.cli._common.CliError`) print one line on
    stderr and return 2 instead of raising ``SystemExit``, so tests can call this in-process;
    ``--help`` and ``--version`` still raise ``SystemExit(0)`` as argparse does.
    """
    parser = build_parser()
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

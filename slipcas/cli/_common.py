"""Pieces shared by the subcommands (a leading underscore keeps this module out of the
subcommand discovery)."""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


def fail(command: str, msg: str) -> int:
    """Print ``slipcas COMMAND: error: MSG`` on stderr; return exit code 2."""
    print(f"slipcas {command}: error: {msg}", file=sys.stderr)
    return 2


def check_output(path: str | None, what: str) -> str | None:
    """An error message if ``path`` cannot be written (missing or read-only folder), else None."""
    if path is None:
        return None
    parent = Path(path).resolve().parent
    if not parent.is_dir():
        return f"{what} {path}: directory {parent} does not exist"
    if not os.access(parent, os.W_OK):
        return f"{what} {path}: directory {parent} is not writable"
    return None


def add_model_arguments(p: argparse.ArgumentParser) -> None:
    """``--mass`` [kg], ``--rho0`` [m], ``--g`` [m/s^2] overriding the model's constants."""
    p.add_argument("--mass", type=float, default=None, help="body mass [kg] (default: model default)")
    p.add_argument("--rho0", type=float, default=None, help="leg rest length [m] (default: model default)")
    p.add_argument("--g", type=float, default=9.81, help="gravity [m/s^2] (default 9.81)")


def model_from_args(args: argparse.Namespace):
    """The :class:`~slipcas.Slip` or :class:`~slipcas.TdSlip` named by ``args.model`` with
    the constants of :func:`add_model_arguments` (ValueError for bad values)."""
    from slipcas import Slip, TdSlip

    cls = Slip if args.model == "slip" else TdSlip
    kw = {"g": args.g}
    if args.mass is not None:
        kw["m"] = args.mass
    if args.rho0 is not None:
        kw["rho0"] = args.rho0
    return cls(**kw)

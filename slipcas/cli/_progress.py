"""``--progress`` / ``--quiet``: the one pair of progress flags every subcommand has.

A bar is drawn on stderr when it is a terminal and the work takes a while; ``--quiet``
turns it off, ``--progress`` draws it also when stderr is piped or redirected (then one
plain line per redraw, for logs). :func:`progress_mode` turns the flags into the
``progress=`` value the library takes (True, False or ``"force"``).
"""
from __future__ import annotations

import argparse

from slipcas.progress import ProgressMode

__all__ = ["add_progress_arguments", "progress_mode"]


def add_progress_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--progress`` and ``--quiet`` (mutually exclusive) to the subcommand ``p``."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--progress", action="store_true", dest="progress_force",
                   help="draw the progress bar on stderr also when it is not a terminal (one line per "
                        "redraw; default: a bar on a terminal only)")
    g.add_argument("--quiet", action="store_true", help="no progress bar")


def progress_mode(args: argparse.Namespace) -> ProgressMode:
    """``"force"`` with ``--progress``, False with ``--quiet``, else True (a bar on a terminal)."""
    if getattr(args, "progress_force", False):
        return "force"
    return not getattr(args, "quiet", False)

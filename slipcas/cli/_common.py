"""Pieces shared by the subcommands (a leading underscore keeps this module out of the
subcommand discovery).

Argument validation
-------------------
Every argument is checked before any work is done, so a bad argument costs nothing and
writes nothing. Two ways to use the checks:

* as argparse ``type=`` callables (``positive_int``, ``nonneg_int``, ``finite_float``,
  ``positive_float``, ``nonneg_float``, ``choice(...)``, ``input_file``,
  ``output_file(".png", ...)``, ``output_dir``). They raise
  :class:`argparse.ArgumentTypeError`, which the ``slipcas`` parser (:class:`Parser`)
  prints as ONE line ``slipcas SUB: error: argument --x: MESSAGE`` and exit code 2;
* after parsing, for values that depend on each other or are optional: call the same
  checks through :func:`check` (``check(positive_int, args.n, "--n")`` raises
  :class:`CliError`) or the message-returning :func:`check_output` /
  :func:`check_output_dir`, and return :func:`fail` (prints the one line, returns 2).

A subcommand's ``run(args)`` may also simply ``raise CliError("--x: ...")``:
:func:`slipcas.cli.main` turns it into the one-line message and exit code 2.

Writability is tested by creating and removing a temporary file in the folder (not with
``os.access``): root may write into a read-only folder anyway, and a full or read-only
file system is only found by trying.
"""
from __future__ import annotations

import argparse
import math
import os
import re
import sys
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

import slipcas.cli as cli_package  # its build_parser, read when called (the package imports this module)
from slipcas.atomic import umask_mode
from slipcas.errors import SlipcasError
from slipcas.models.registry import model_class

__all__ = [
    "CliError", "Parser", "fail", "flag_text", "check",
    "positive_int", "nonneg_int", "finite_float", "positive_float", "nonneg_float", "choice",
    "input_file", "output_file", "output_dir", "writable_dir_problem",
    "check_output", "check_output_dir", "staged", "add_model_arguments", "model_from_args",
]


class CliError(SlipcasError, ValueError):
    """A bad command-line argument; the message names it (``--out x.xyz: ...``).
    :func:`slipcas.cli.main` prints it on one line and exits with code 2."""


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line on stderr (exit code 2):
    ``slipcas SUB: error: argument --x: MESSAGE (see slipcas SUB --help)``."""

    def error(self, message: str):  # noqa: D401 - argparse API
        print(f"{self.prog}: error: {message} (see {self.prog} --help)", file=sys.stderr)
        self.exit(2)


def fail(command: str, msg: str) -> int:
    """Print ``slipcas COMMAND: error: MSG`` on stderr (one line); return exit code 2.

    The Python option names a library message suggests (``give time_unit='ms'``) become
    the subcommand's flags (``give --time-unit ms``): see :func:`flag_text`."""
    msg = flag_text(command, " ".join(str(msg).split()))  # one line, whatever the message
    print(f"slipcas {command}: error: {msg}", file=sys.stderr)
    return 2


#: Library keyword -> parser ``dest`` where the two differ (``identify(m=...)`` is ``--mass``).
KEYWORD_ALIASES = {"m": "mass"}
_FLAGS: dict[str, dict[str, tuple[str, str]]] = {}
_VALUE = r"(\([^()]*\)|'[^']*'|\"[^\"]*\"|\.\.\.|[^\s,;()]+)"
_KW_THEN_CLI = re.compile(r"\b([a-z_][a-z0-9_]*)=" + _VALUE + r"\s*\(CLI ([^()]*)\)")
_PAREN_KW_CLI = re.compile(r"\(\s*([a-z_][a-z0-9_]*)=" + _VALUE + r",\s*CLI ([^()]*)\)")
_KW = re.compile(r"\b([a-z_][a-z0-9_]*)=" + _VALUE)
_CLI_NOTE = re.compile(r"\s*\(CLI ([^()]*)\)")


def _flags(command: str) -> dict[str, tuple[str, str]]:
    """``dest -> (long flag, metavar)`` of every option of ``slipcas COMMAND``."""
    if command not in _FLAGS:
        def walk(p, acc):
            for a in p._actions:
                if isinstance(a, argparse._SubParsersAction):
                    for q in a.choices.values():
                        walk(q, acc)
                long = [o for o in a.option_strings if o.startswith("--")]
                if long and a.dest not in acc:
                    mv = a.metavar if isinstance(a.metavar, str) else a.dest.upper()
                    acc[a.dest] = (long[0], mv)
            return acc

        sub = next(a for a in cli_package.build_parser()._actions if isinstance(a, argparse._SubParsersAction))
        for name, p in sub.choices.items():
            _FLAGS[name] = walk(p, {})
    return _FLAGS.get(command.split()[0], {})


def flag_text(command: str, msg: str) -> str:
    """``msg`` with the Python keyword arguments it suggests written as flags of ``slipcas
    COMMAND``: ``time_unit='ms' (CLI --time-unit ms)`` and ``time_unit='ms'`` become
    ``--time-unit ms``, ``time_column=...`` becomes ``--time-col NAME``, ``(m=..., CLI
    --mass)`` becomes ``(--mass)``. Keywords that are no flag of COMMAND stay as they are."""
    if "=" not in msg and "(CLI " not in msg:
        return msg
    flags = _flags(command)
    msg = _KW_THEN_CLI.sub(lambda mt: mt.group(3), msg)
    msg = _PAREN_KW_CLI.sub(lambda mt: f"({mt.group(3)})", msg)

    def kw(mt):
        dest = KEYWORD_ALIASES.get(mt.group(1), mt.group(1))
        if dest not in flags:
            return mt.group(0)
        flag, metavar = flags[dest]
        value = mt.group(2).strip("'\"")
        if value == "...":
            value = metavar
        elif value.startswith("("):
            value = " ".join(v.split("[")[0].strip() for v in value.strip("()").split(","))
        return f"{flag} {value}"

    msg = _KW.sub(kw, msg)
    return _CLI_NOTE.sub(lambda mt: "" if all(f in msg.replace(mt.group(0), "") for f in
                                              re.findall(r"--[\w-]+", mt.group(1))) else f" ({mt.group(1)})",
                         msg)


def check(validator: Callable[[str], Any], value: Any, name: str) -> Any:
    """Apply a ``type=`` validator after parsing; :class:`CliError` ``"NAME: message"``.

    ``None`` passes through (an optional argument not given)."""
    if value is None:
        return None
    try:
        return validator(str(value))
    except argparse.ArgumentTypeError as exc:
        raise CliError(f"{name}: {exc}") from None


# ---------------------------------------------------------------- numbers and choices
def _number(text: str, kind: type) -> float | int:
    try:
        return kind(text)
    except (TypeError, ValueError):
        what = "an integer" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None


def positive_int(text: str) -> int:
    """An integer >= 1."""
    v = _number(text, int)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {v}")
    return v


def nonneg_int(text: str) -> int:
    """An integer >= 0."""
    v = _number(text, int)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be a non-negative integer, got {v}")
    return v


def finite_float(text: str) -> float:
    """A finite float (no ``nan``, ``inf``)."""
    v = _number(text, float)
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return v


def positive_float(text: str) -> float:
    """A finite float > 0."""
    v = finite_float(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text}")
    return v


def nonneg_float(text: str) -> float:
    """A finite float >= 0."""
    v = finite_float(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be non-negative, got {text}")
    return v


def choice(*options: str) -> Callable[[str], str]:
    """A ``type=`` callable accepting one of ``options`` (for lists built at run time,
    e.g. variants; static lists can use argparse ``choices=``)."""
    opts = tuple(options)

    def _choice(text: str) -> str:
        if text not in opts:
            raise argparse.ArgumentTypeError(f"unknown choice {text!r}; choose from {', '.join(opts)}")
        return text

    _choice.__name__ = "choice"
    return _choice


# ---------------------------------------------------------------- paths
def input_file(text: str) -> str:
    """An existing, readable regular file."""
    p = Path(text)
    if not p.exists():
        raise argparse.ArgumentTypeError(f"file {text} does not exist")
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder, not a file")
    try:
        with open(p, "rb"):
            pass
    except OSError as exc:
        raise argparse.ArgumentTypeError(f"cannot read {text}: {exc.strerror or exc}") from None
    return text


def writable_dir_problem(folder: Path) -> str | None:
    """Why files cannot be created in ``folder`` (missing, a file, not writable), or None.

    Tries it: creates and removes a temporary file (``os.access`` lies for root)."""
    if not folder.exists():
        return f"folder {folder} does not exist"
    if not folder.is_dir():
        return f"{folder} is a file, not a folder"
    try:
        fd, tmp = tempfile.mkstemp(prefix=".slipcas-probe-", dir=folder)
    except OSError as exc:
        return f"cannot write into folder {folder}: {exc.strerror or exc}"
    os.close(fd)
    os.unlink(tmp)
    return None


def _output_file_problem(text: str, suffixes: Iterable[str]) -> str | None:
    suffixes = tuple(s.lower() for s in suffixes)
    p = Path(text)
    if text == "" or p.name == "":
        return "empty file name"
    if p.is_dir():
        return f"{text} is a folder; give a file name" + (f" ending in {'/'.join(suffixes)}" if suffixes else "")
    if suffixes and p.suffix.lower() not in suffixes:
        return f"{text}: file name must end in {' or '.join(suffixes)}"
    msg = writable_dir_problem(p.resolve().parent)
    return f"{text}: {msg}" if msg else None


def output_file(*suffixes: str) -> Callable[[str], str]:
    """A ``type=`` callable for an output file: not an existing folder, ending in one of
    ``suffixes`` (case-insensitive; none given = any), in an existing writable folder."""

    def _output_file(text: str) -> str:
        msg = _output_file_problem(text, suffixes)
        if msg:
            raise argparse.ArgumentTypeError(msg)
        return text

    _output_file.__name__ = "output_file"
    return _output_file


def output_dir(text: str) -> str:
    """An output folder: an existing writable folder, or a path whose nearest existing
    ancestor is a writable folder (it is created later). Never an existing file."""
    p = Path(text)
    if text == "":
        raise argparse.ArgumentTypeError("empty folder name")
    if p.exists():
        msg = writable_dir_problem(p)
    else:
        anc = p.resolve().parent
        while not anc.exists():
            anc = anc.parent
        msg = writable_dir_problem(anc)
        if msg and anc.is_file():
            msg = f"{text}: {anc} is a file, not a folder"
    if msg:
        raise argparse.ArgumentTypeError(msg)
    return text


def check_output(path: str | None, what: str, suffixes: Iterable[str] = ()) -> str | None:
    """Post-parse form of :func:`output_file`: ``"WHAT: message"`` or None (also for None)."""
    if path is None:
        return None
    msg = _output_file_problem(str(path), suffixes)
    return f"{what}: {msg}" if msg else None


def check_output_dir(path: str | None, what: str) -> str | None:
    """Post-parse form of :func:`output_dir`: ``"WHAT: message"`` or None (also for None)."""
    if path is None:
        return None
    try:
        output_dir(str(path))
    except argparse.ArgumentTypeError as exc:
        return f"{what}: {exc}"
    return None


@contextmanager
def staged(*paths: str | os.PathLike | None) -> Iterator[list[str | None]]:
    """Write outputs all-or-nothing: yield one temporary path per final path (same
    folder and suffix, hidden; None stays None), and on success ``os.replace`` each onto
    its final path. On any error the temporaries are removed and nothing is written; an
    ``OSError`` (disk full, read-only file system) becomes :class:`CliError`
    ``"cannot write PATH: reason"``.

    Example::

        with staged(args.out) as (tmp,):
            fig.savefig(tmp)
    """
    temps: list[str | None] = []
    try:
        for p in paths:
            if p is None:
                temps.append(None)
                continue
            p = Path(p)
            fd, tmp = tempfile.mkstemp(prefix=f".{p.stem}-", suffix=p.suffix, dir=p.resolve().parent)
            os.close(fd)
            temps.append(tmp)
        yield temps
        for tmp, p in zip(temps, paths):
            if tmp is not None:
                os.chmod(tmp, umask_mode())  # the user's umask, not mkstemp's 0600
                os.replace(tmp, p)
                temps[temps.index(tmp)] = None
    except OSError as exc:
        finals = [str(p) for p in paths if p is not None]
        name = next((str(f) for t, f in zip(temps, paths) if t is not None and str(t) == str(exc.filename)),
                    " and ".join(finals) or "output")
        raise CliError(f"cannot write {name}: {exc.strerror or exc}") from None
    finally:
        for tmp in temps:
            if tmp is not None and os.path.exists(tmp):
                os.unlink(tmp)


# ---------------------------------------------------------------- model constants
def add_model_arguments(p: argparse.ArgumentParser) -> None:
    """``--mass`` [kg], ``--rho0`` [m], ``--g`` [m/s^2], ``--m-leg`` [kg] and (TD-SLIP)
    ``--torque-profile`` overriding the model's constants (numbers positive and finite,
    the leg mass non-negative)."""
    p.add_argument("--mass", type=positive_float, default=None, help="body mass [kg] (default: model default)")
    p.add_argument("--rho0", type=positive_float, default=None,
                   help="leg rest length [m] (default: model default)")
    p.add_argument("--g", type=positive_float, default=9.81, help="gravity [m/s^2] (default 9.81)")
    p.add_argument("--m-leg", type=nonneg_float, default=None, dest="model_m_leg", metavar="KG",
                   help="leg (unsprung) mass [kg]: the stopper collision (4.3) at liftoff loses "
                        "m_leg/(m + m_leg) of the radial speed; the maps, the deadbeat and the exported "
                        "controller include it (default 0)")
    p.add_argument("--torque-profile", choices=("ramp", "constant"), default=None, dest="model_torque_profile",
                   help="tdslip: hip torque tau0 (1 - t/t_f) (ramp, the thesis' (2.40), default) or tau0 "
                        "until t_f (constant)")


def model_from_args(args: argparse.Namespace):
    """The :class:`~slipcas.Slip` or :class:`~slipcas.TdSlip` named by ``args.model`` with
    the constants of :func:`add_model_arguments` (ValueError for bad values)."""
    cls = model_class(args.model)
    kw = {"g": args.g}
    if args.mass is not None:
        kw["m"] = args.mass
    if args.rho0 is not None:
        kw["rho0"] = args.rho0
    for flag, dest, const in (("--m-leg", "model_m_leg", "m_leg"),
                              ("--torque-profile", "model_torque_profile", "torque_profile")):
        value = getattr(args, dest, None)
        if value is None:
            continue
        if const not in cls.constants:
            raise ValueError(f"{flag} does not apply to {args.model} (its constants: {', '.join(cls.constants)})")
        kw[const] = value
    return cls(**kw)

"""The flags of the commands made of many independent cells (``study``, ``robustness``,
``analyze viability|basin``, ``table``): ``--executor``, ``--scheduler``, ``--insecure``,
``--tls-ca-file``, ``--tls-cert``, ``--tls-key`` and ``--jobs``, declared and checked once
here; what they do is :mod:`slipcas.cluster` (a leading underscore keeps this module out
of the subcommand discovery)."""
from __future__ import annotations

import argparse

from slipcas.cli._common import CliError, input_file, positive_int
from slipcas.cluster import InsecureScheduler, check_scheduler, open_cluster

__all__ = ["add_arguments", "check_args", "from_args", "cli_flags"]

JOBS_HELP = "worker processes (default: {default}); with --executor dask and no --scheduler: LocalCluster workers"


def add_arguments(p: argparse.ArgumentParser, jobs_default: str = "1 = this process", jobs: bool = True) -> None:
    """Add ``--executor``, ``--scheduler``, ``--insecure``, ``--tls-ca-file``,
    ``--tls-cert``, ``--tls-key`` (and ``--jobs`` unless ``jobs=False``) to ``p``."""
    g = p.add_argument_group("where the cells run (see docs: Running on a cluster)")
    if jobs:
        g.add_argument("--jobs", type=positive_int, default=None, help=JOBS_HELP.format(default=jobs_default))
    g.add_argument("--executor", choices=("process", "dask"), default=None,
                   help="process: a local process pool of --jobs workers; dask: the Dask scheduler of --scheduler, "
                        "or without it a Dask LocalCluster of --jobs workers (default: dask if --scheduler is "
                        "given, else process)")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="Dask scheduler, tcp://HOST:PORT or tls://HOST:PORT; a tcp:// host that is not loopback "
                        "is refused without --insecure (Dask sends pickles: an open port is code execution)")
    g.add_argument("--insecure", action="store_true",
                   help="allow a tcp:// --scheduler that is not on this machine (only on a trusted network)")
    g.add_argument("--tls-ca-file", type=input_file, default=None, metavar="CA.pem",
                   help="CA certificate that signed the scheduler's and workers' certificates (tls:// only)")
    g.add_argument("--tls-cert", type=input_file, default=None, metavar="CERT.pem",
                   help="this client's certificate, signed by --tls-ca-file (tls:// only)")
    g.add_argument("--tls-key", type=input_file, default=None, metavar="KEY.pem",
                   help="the private key of --tls-cert (tls:// only)")


def _tls(args) -> tuple:
    return (args.tls_ca_file, args.tls_cert, args.tls_key)


def check_args(args) -> None:
    """Check the flags of :func:`add_arguments` (no connection made): raise
    :class:`~slipcas.cli._common.CliError` naming them."""
    if args.scheduler is None:
        if args.insecure or any(_tls(args)):
            raise CliError("--insecure/--tls-ca-file/--tls-cert/--tls-key: need --scheduler ADDRESS")
        return
    if args.executor == "process":
        raise CliError("--scheduler: needs --executor dask (or no --executor)")
    try:
        check_scheduler(args.scheduler, args.insecure, _tls(args))
    except InsecureScheduler as exc:
        raise CliError(str(exc)) from None


def from_args(args, default_jobs: int | None = 1):
    """The :func:`open_cluster` context of the parsed flags (checked first by
    :func:`check_args`)."""
    check_args(args)
    if args.executor == "dask" or args.scheduler:
        import logging

        import distributed  # noqa: F401 - its logging configuration first, then quieter

        # the command reports a lost scheduler itself, on one line (Dask would log its reconnection attempts)
        for name in ["distributed", *logging.root.manager.loggerDict]:
            if name.startswith("distributed"):
                logging.getLogger(name).setLevel(logging.CRITICAL + 1)
    jobs = getattr(args, "jobs", None) or default_jobs
    return open_cluster(args.executor, args.scheduler, jobs, args.insecure, _tls(args))


def cli_flags(args) -> list[str]:
    """The flags of :func:`add_arguments` as given, for a resume command."""
    out: list[str] = []
    if args.executor:
        out += ["--executor", args.executor]
    if args.scheduler:
        out += ["--scheduler", args.scheduler]
    if args.insecure:
        out.append("--insecure")
    for flag, v in zip(("--tls-ca-file", "--tls-cert", "--tls-key"), _tls(args)):
        if v:
            out += [flag, v]
    return out

"""``slipcas identify``: k, d, m of a hopping robot from vertical-hop logs.

Exit codes: 0 fitted, 1 the NLP did not converge (result still printed, nothing
written), 2 bad input (message on stderr naming file, row and reason; nothing written).
"""
from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
from pathlib import Path

from slipcas.cli._common import check_output, fail

DESCRIPTION = """\
Identify the leg spring k [N/m], leg damping d [N s/m] and body mass m [kg] of a
hopping robot from vertical-hop logs (thesis section 4.2), as one Ipopt NLP over all
strides of all logs, with standard errors and 95 % intervals.

Log format (CSV): optional '#' comment lines, a header, numeric rows.  Time column
'time', 't' or 'timestamp' with unit [s], [ms] or [us]; height column 'z' or 'height'
(height of the body above the ground) with unit [m] or [mm]; SI (s, m) when no unit is
given.  Example header:  time [ms],z [mm]

Units of the options: --rho0 and --min-hop in m, --m-leg and --mass in kg, --g in
m/s^2, --cutoff in Hz.  Output: k in N/m, d in N s/m, m in kg."""

EPILOG = """\
exit codes: 0 success; 1 the NLP did not converge (nothing written);
            2 bad input (message names file, row and reason; nothing written)
example:    slipcas identify --example --plot fit.png --json fit.json"""


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "identify", help="identify k [N/m], d [N s/m], m [kg] from vertical-hop CSV logs",
        description=DESCRIPTION, epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("logs", nargs="*", metavar="LOG.csv", help="hop logs (see format above)")
    p.add_argument("--example", action="store_true",
                   help="use the shipped synthetic logs (thesis Table 4.2 values: k=2350 N/m, "
                        "d=6.09 N s/m, m=2.58 kg; rho0=0.225 m, m_leg=0.3 kg)")
    p.add_argument("--rho0", type=float, default=None,
                   help="leg rest length = touchdown/liftoff height [m] (0.225 with --example)")
    p.add_argument("--m-leg", type=float, default=None, dest="m_leg",
                   help="leg mass picked up by the stopper at liftoff, eq. (4.3) [kg] "
                        "(0.3 with --example); 0 makes only k/m and d/m identifiable")
    p.add_argument("--mass", type=float, default=None,
                   help="known body mass [kg]; then only k and d are estimated")
    p.add_argument("--no-bottom", action="store_true",
                   help="fit apex heights only (thesis Table 4.1) instead of apex + bottom")
    p.add_argument("--fit", choices=("heights", "trajectory"), default="heights",
                   help="fit apex/bottom heights (default) or every sample of every stride")
    p.add_argument("--liftoff", choices=("stopper", "force"), default="stopper",
                   help="model liftoff: body back at rho0 (default, thesis) or leg force zero")
    p.add_argument("--g", type=float, default=9.81, help="gravity [m/s^2] (default 9.81)")
    p.add_argument("--cutoff", type=float, default=30.0,
                   help="Butterworth low-pass cut-off for segmentation [Hz] (default 30)")
    p.add_argument("--min-hop", type=float, default=0.005, dest="min_hop",
                   help="smallest apex above rho0 counted as a hop [m] (default 0.005)")
    p.add_argument("--plot", metavar="OUT.png", default=None,
                   help="write measured vs fitted heights of one stride")
    p.add_argument("--stride", type=int, default=0, help="stride index for --plot (default 0)")
    p.add_argument("--json", metavar="OUT.json", default=None, help="write the full result")
    p.set_defaults(func=run)




def run(args: argparse.Namespace) -> int:
    from slipcas.identification import EXAMPLE_M_LEG, EXAMPLE_RHO0, HopLogError, example_logs, identify

    logs = list(args.logs)
    if args.example:
        logs += [str(p) for p in example_logs()]
        if args.rho0 is None:
            args.rho0 = EXAMPLE_RHO0
        if args.m_leg is None:
            args.m_leg = EXAMPLE_M_LEG
    if not logs:
        return fail("identify", "no logs: give LOG.csv files or --example")
    if args.rho0 is None:
        return fail("identify", "--rho0 [m] is required (leg rest length)")
    if args.m_leg is None:
        return fail("identify", "--m-leg [kg] is required (0 if the leg mass is negligible)")
    for name, v, pos in (("--rho0", args.rho0, True), ("--m-leg", args.m_leg, False),
                         ("--g", args.g, True), ("--cutoff", args.cutoff, True),
                         ("--min-hop", args.min_hop, False)):
        if not math.isfinite(v) or v < 0 or (pos and v == 0):
            return fail("identify", f"{name} must be {'positive' if pos else 'non-negative'}, got {v}")
    if args.mass is not None and not (math.isfinite(args.mass) and args.mass > 0):
        return fail("identify", f"--mass must be positive, got {args.mass}")
    for path, what in ((args.plot, "--plot"), (args.json, "--json")):
        msg = check_output(path, what)
        if msg:
            return fail("identify", msg)

    try:
        res = identify(logs, rho0=args.rho0, m_leg=args.m_leg, use_bottom=not args.no_bottom,
                       fit=args.fit, m=args.mass, g=args.g, liftoff=args.liftoff,
                       cutoff=args.cutoff, min_hop=args.min_hop)
    except HopLogError as exc:
        return fail("identify", str(exc))
    except ValueError as exc:
        return fail("identify", str(exc))
    print(res.summary())
    if not res.solver["success"]:
        print(f"slipcas identify: the NLP did not converge ({res.solver['status']}); "
              f"nothing written", file=sys.stderr)
        return 1
    if args.stride < 0 or args.stride >= res.n_strides:
        return fail("identify", f"--stride {args.stride} out of range (0..{res.n_strides - 1})")
    return _write_outputs(res, args.plot, args.json, args.stride)


def _write_outputs(res, plot: str | None, json_path: str | None, stride: int) -> int:
    """Render every output to a temporary file first, then move them all into place."""
    staged: list[tuple[str, str]] = []
    try:
        if plot is not None:
            fd, tmp = tempfile.mkstemp(prefix=".slipcas-", suffix=Path(plot).suffix or ".png",
                                       dir=Path(plot).resolve().parent)
            os.close(fd)
            staged.append((tmp, plot))
            res.plot(tmp, stride=stride)
        if json_path is not None:
            fd, tmp = tempfile.mkstemp(prefix=".slipcas-", suffix=".json",
                                       dir=Path(json_path).resolve().parent)
            os.close(fd)
            staged.append((tmp, json_path))
            res.to_json(tmp)
        for tmp, final in staged:
            os.replace(tmp, final)
            print(f"wrote {final}")
        staged = []
    except OSError as exc:
        return fail("identify", f"cannot write output: {exc}")
    finally:
        for tmp, _ in staged:
            if os.path.exists(tmp):
                os.unlink(tmp)
    return 0

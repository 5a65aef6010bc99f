"""``slipcas demo``: the headline adaptive-control scenarios (fig3.3, fig3.7 and
exact-adaptive) with their figures in one folder and a table of the final errors."""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import slipcas
from slipcas.cli import scenario
from slipcas.cli._common import output_dir
from slipcas.cli._progress import add_progress_arguments, progress_mode
from slipcas.progress import Stages

DEMO_SCENARIOS = ("fig3.3", "fig3.7", "exact-adaptive")

DESCRIPTION = """\
Run the headline scenarios of once-per-step adaptive control on the SLIP (m = 1 kg,
rho0 = 1 m, true k = 1200 N/m, d = 8 N s/m, initial estimate 20 % high): fig3.3 (AAS
adaptive), fig3.7 (ESM adaptive) and exact-adaptive (all four configurations). Writes
NAME.png and NAME.csv for each into the output folder and prints the final tracking error
SSE_a and estimation errors SSE_k, SSE_d in percent (eqs. 3.13-3.15)."""


def register(subparsers) -> None:
    """Add the ``slipcas demo`` subcommand and its options to the parser."""
    p = subparsers.add_parser(
        "demo", help="headline adaptive-control scenarios: figures and an error table",
        description=DESCRIPTION, formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--out", type=output_dir, metavar="DIR", default="slipcas-demo",
                   help="folder for the figures and CSVs (created; default ./slipcas-demo); checked "
                        "before anything runs")
    add_progress_arguments(p)
    p.set_defaults(func=run)


def table(results: dict) -> str:
    """One line per (scenario, configuration): final SSE_a, SSE_k, SSE_d (%)."""
    lines = [f"{'scenario':16s} {'config':12s} {'SSE_a %':>10s} {'SSE_k %':>10s} {'SSE_d %':>10s}  status"]
    for name, res in results.items():
        for c, r in res.results.items():
            s = r.sse()
            lines.append(f"{name:16s} {c:12s} {s['sse_a']:10.3e} {s['sse_k']:10.3e} {s['sse_d']:10.3e}  {r.status}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    """Run ``slipcas demo`` with the parsed ``args``; return the exit code (0 done, 2 bad
    argument; docs/guide/cli.rst lists every code)."""
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"slipcas demo: error: argument --out: cannot create {out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    model = slipcas.Slip()
    results = {}
    with Stages(DEMO_SCENARIOS, "demo", enabled=progress_mode(args)) as bar:
        for name in DEMO_SCENARIOS:
            bar.stage(name)
            results[name] = scenario.run_and_write(name, str(out / f"{name}.png"), str(out / f"{name}.csv"), model=model,
                                          echo=False)
    for name in DEMO_SCENARIOS:
        for path in (out / f"{name}.png", out / f"{name}.csv"):
            print(f"wrote {path}")
    print()
    print("SLIP, k = 1200 N/m, d = 8 N s/m, estimate starts 20 % high; 3 non-adaptive strides,")
    print("then adaptive; goal [1.5 m, 2.0 m/s], stepped to [1.7 m, 2.6 m/s] after 4.55 s; errors at the")
    print("last stride (plant: exact map at 16 RK8 steps, the ESM predictor uses 8):")
    print(table(results))
    print(f"\nfigures and CSVs in {out.resolve()} ({time.perf_counter() - t0:.1f} s)")
    return 0 if all(r.ok for res in results.values() for r in res.results.values()) else 1

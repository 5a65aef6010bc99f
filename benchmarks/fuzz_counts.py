"""The fuzz test of every exported function, all of them, in both precisions, with the
counts written down (slipcas.codegen.fuzz; the default test set runs the AAS set of two
model/precision pairs, tests/test_codegen_precision.py).

For each model, precision and group of functions (AAS set; exact map, its Jacobian and the
apex estimate; the robot loop's exact controller and estimators): the export built on the
host with AddressSanitizer and UBSan, 10,000 calls per function with random and extreme
inputs, and per function the calls, the calls that returned status 0, and the calls that
broke the promise (status 0 with a non-finite output, or u / p_new / P_new not finite).

Usage: python benchmarks/fuzz_counts.py [--calls 10000] [--out benchmarks/results/fuzz_counts.txt]
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import slipcas
from slipcas.codegen import generate
from slipcas.codegen.fuzz import run_fuzz

GROUPS = {
    "aas": ("approx_map", "approx_jac_p", "deadbeat", "deadbeat_warm", "adaptive_update", "hop_stride",
            "hop_jac_theta"),
    "exact": ("exact_map", "exact_jac_p", "apex_estimate"),
    "robot": ("exact_deadbeat", "exact_update", "exact_step", "rls_update", "ekf_update"),
}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--calls", type=int, default=10000)
    ap.add_argument("--groups", default=",".join(GROUPS))
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "fuzz_counts.txt"))
    args = ap.parse_args(argv)
    head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    lines = [f"python benchmarks/fuzz_counts.py --calls {args.calls}   (commit {head})",
             "gcc -std=c99 -g -fsanitize=address,undefined -fno-sanitize-recover=all (AAS -O0, the rest -O1)",
             "calls: per function; ok: status 0; bad: status 0 with a non-finite output, or u / p_new / P_new "
             "not finite",
             "", f"{'model':7s} {'precision':9s} {'function':16s} {'calls':>7s} {'ok':>7s} {'bad':>5s}"]
    failed = False
    for name, model in (("slip", slipcas.Slip()), ("tdslip", slipcas.TdSlip())):
        for precision in ("double", "single"):
            for group in args.groups.split(","):
                t0 = time.time()
                work = Path(tempfile.mkdtemp(prefix=f"fuzz-{name}-{precision}-{group}-"))
                gen = generate(model, work / "c", functions=GROUPS[group], precision=precision)
                run, counts = run_fuzz(gen, work, calls=args.calls, opt="-O0" if group == "aas" else "-O1")
                sanitizer = "runtime error" in run.stderr or "Sanitizer" in run.stderr
                failed |= run.returncode != 0 or sanitizer
                for key in GROUPS[group]:
                    c = counts.get(key, {"calls": 0, "ok": 0, "bad": -1})
                    lines.append(f"{name:7s} {precision:9s} {key:16s} {c['calls']:7d} {c['ok']:7d} {c['bad']:5d}")
                if sanitizer:
                    lines.append(f"  sanitizer report: {run.stderr.strip().splitlines()[0]}")
                print("\n".join(lines[-len(GROUPS[group]):]), f"({time.time() - t0:.0f} s)", file=sys.stderr)
    lines.append("")
    lines.append("every call kept the promise, no sanitizer report" if not failed else "FAILURES above")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())

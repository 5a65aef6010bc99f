"""Accuracy of the single-precision controller in closed loop (issue: the controller on
the microcontroller it is for, point 5).

The exported controller (the same C a Cortex-M4F runs), built for the host in single and
in double precision and driven through ctypes in the Python loop, against
:class:`~slipcas.control.plants.RobotPlant` (the exact stride, the default encoder: 1 kHz,
0.2 mm counts and noise) from a 20 % wrong initial estimate, 10 seeded runs x 60 strides
per model and controller (AAS: deadbeat + adaptive_update; exact: exact_deadbeat then
exact_step). Beside them the Python double controller
(:meth:`AdaptiveController.from_config`) as the peer. Printed per row: the mean over the
runs of SSE_a, SSE_k, SSE_d (%) averaged over strides 30-60, the ratio single / double
(C), the largest goal miss of the single-precision deadbeat checked on the double Python
maps (the deadbeat's own map: AAS or exact, on the estimate it used), and the statuses.

Usage: python benchmarks/single_precision_loop.py [--runs 10] [--strides 60] [--out FILE]
"""
from __future__ import annotations

import argparse
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import slipcas
from slipcas.codegen import generate
from slipcas.codegen.host_controller import ExportedController
from slipcas.codegen.native import NativeExport, build_native
from slipcas.control import AdaptiveController, simulate
from slipcas.control.plants import RobotPlant

FUNCTIONS = {"aas": ["deadbeat", "adaptive_update"], "exact": ["exact_deadbeat", "exact_step"]}


def scenario(model):
    r = model.ranges
    mid = lambda k: 0.5 * sum(r[k])  # noqa: E731
    X0 = [mid("z"), mid("ydot")]
    goal = [X0[0] + 0.1 * (r["z"][1] - r["z"][0]), X0[1] + 0.1 * (r["ydot"][1] - r["ydot"][0])]
    p_true = [mid("k"), mid("d")]
    return X0, goal, p_true


def window_sse(res, lo=30, hi=60):
    a = res.tracking_error()[lo:hi]
    e = res.estimate_error()[lo:hi]
    return float(np.mean(a)), float(np.mean(e[:, 0])), float(np.mean(e[:, 1]))


def goal_misses(model, res, ctl, kind):
    """Relative goal miss of every control of an exported controller on the double Python
    map of its deadbeat, on the estimate it used."""
    misses = []
    for n in range(res.n_strides):
        X, u, goal = res.X[n], res.u[n], res.goal[n]
        # exact_step updates the estimate before its deadbeat: stride n's control used p_hat[n + 1]
        # (the first stride's exact_deadbeat used p_hat[0], which p_hat[1] equals)
        p_used = res.p_hat[n + 1] if kind == "exact" else res.p_hat[n]
        try:
            Xn = model.step(X, u, p_used, approx=(kind == "aas"))
        except slipcas.StepError:
            misses.append(math.inf)
            continue
        misses.append(float(np.linalg.norm(Xn - goal) / np.linalg.norm(goal)))
    return misses


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--strides", type=int, default=60)
    ap.add_argument("--models", default="slip,tdslip")
    ap.add_argument("--kinds", default="aas,exact")
    ap.add_argument("--out", default=str(Path(__file__).parent / "results" / "single_precision_loop.txt"))
    ap.add_argument("--build-dir", default=None,
                    help="folder of the host builds, reused when the generated C is unchanged (default: a new "
                         "temporary folder)")
    args = ap.parse_args(argv)
    lines = [f"python benchmarks/single_precision_loop.py --runs {args.runs} --strides {args.strides}",
             "SSE (%) = mean over runs of the mean over strides 30-60; C single / C double ratio; the goal miss of",
             "the single-precision deadbeat on the double Python map of its own kind; statuses of every exported call",
             ""]
    header = (f"{'model':7s} {'ctl':5s} {'controller':14s} {'SSE_a':>10s} {'SSE_k':>10s} {'SSE_d':>10s} "
              f"{'max miss':>9s} {'status!=0':>9s}")
    lines.append(header)
    ok_all = True
    tmp = Path(args.build_dir) if args.build_dir else Path(tempfile.mkdtemp(prefix="slipcas-single-loop-"))
    for name in args.models.split(","):
        model = slipcas.Slip() if name == "slip" else slipcas.TdSlip()
        X0, goal, p_true = scenario(model)
        p0 = [1.2 * v for v in p_true]
        for kind in args.kinds.split(","):
            natives = {}
            for prec in ("double", "single"):
                t0 = time.time()
                folder = tmp / f"{name}_{kind}_{prec}"
                old = {f.name: f.read_bytes() for f in folder.glob("*.c")} if folder.is_dir() else {}
                gen = generate(model, folder, functions=FUNCTIONS[kind], precision=prec, example=False)
                lib = folder / f"lib{gen.prefix}.so"
                same = old and all(old.get(f.name) == f.read_bytes() for f in folder.glob("*.c"))
                if same and lib.is_file():
                    natives[prec] = NativeExport(gen, lib)
                else:
                    natives[prec], _ = build_native(gen, casadi_flags=("-std=c99", "-O2"))
                print(f"built {name} {kind} {prec} in {time.time() - t0:.0f} s", file=sys.stderr)
            rows = {}
            for who in ("python double", "C double", "C single"):
                sse, misses, bad = [], [], 0
                for seed in range(args.runs):
                    plant = RobotPlant(model, p_true, seed=seed)
                    if who == "python double":
                        ctl = AdaptiveController.from_config(kind, model, p0)
                    else:
                        ctl = ExportedController(natives[who.split()[1]], model, p0, kind=kind)
                    res = simulate(ctl, plant, X0, goal, args.strides)
                    if res.n_strides < args.strides:
                        print(f"{name} {kind} {who} seed {seed}: {res.status} {res.message}", file=sys.stderr)
                        ok_all = False
                        continue
                    sse.append(window_sse(res))
                    if who != "python double":
                        bad += sum(1 for s in ctl.statuses if s["status"] != 0)
                        if who == "C single":
                            misses += goal_misses(model, res, ctl, kind)
                m = np.mean(sse, axis=0) if sse else [math.nan] * 3
                rows[who] = (m, max(misses) if misses else math.nan, bad)
                miss_txt = f"{rows[who][1]:9.2e}" if who == "C single" else f"{'':9s}"
                bad_txt = f"{bad:9d}" if who != "python double" else f"{'':9s}"
                lines.append(f"{name:7s} {kind:5s} {who:14s} {m[0]:10.3e} {m[1]:10.3e} {m[2]:10.3e} {miss_txt} {bad_txt}")
            ratio = np.asarray(rows["C single"][0]) / np.asarray(rows["C double"][0])
            lines.append(f"{name:7s} {kind:5s} {'single/double':14s} {ratio[0]:10.2f} {ratio[1]:10.2f} {ratio[2]:10.2f}")
            ok = bool(np.all(ratio <= 2.0)) and rows["C single"][2] == 0 and rows["C single"][1] <= 1e-4
            ok_all &= ok
            lines.append(f"{'':7s} {'':5s} {'within target':14s} {'yes' if ok else 'NO'}")
            print("\n".join(lines[-5:]), file=sys.stderr)
    lines.append("")
    lines.append(f"all targets met: {'yes' if ok_all else 'NO'} (SSE within 2x of double, status 0 on every call, "
                 "goal miss <= 1e-4)")
    text = "\n".join(lines) + "\n"
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text)
    print(text)
    return 0 if ok_all else 1


if __name__ == "__main__":
    raise SystemExit(main())

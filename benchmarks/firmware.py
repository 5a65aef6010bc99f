"""Instructions per call of the C export on emulated microcontrollers (QEMU mps2-an386:
Cortex-M4F, single-precision FPU, double in software; mps2-an500: Cortex-M7, double FPU),
in the closed loops of the firmware harness (slipcas.codegen.firmware), against the
exported exact map as the plant, from a 20 % wrong estimate.

Instructions are counted on QEMU's virtual clock (``-icount shift=0``: 1 ns per
instruction, SysTick at 25 MHz = 40 instructions per tick, +-40 per call). **They are a
lower bound of cycles**: a real core adds stalls (loads, branches, divisions, flash wait
states), so the ms columns (instructions / clock of a real part) are lower bounds of time.

Per model, board and precision:

* the AAS controller loop (deadbeat, approx_map, adaptive_update, exact_map as plant), -O2;
* the exact controller loop (exact_step warm-started from the second stride on, and the
  same step cold -- v_prev NaN, the cost of a first stride -- on the same inputs; exact_map
  as plant), -O2;
* text / data / bss of the ``deadbeat,exact_step`` export built with -Os (objects), RAM:
  the static work arrays (bss) and the largest stack depth measured by stack painting;
* instructions of one stance RK8 step: CasADi's generated step (the one the exported exact
  map loops over) and a hand-written C step of the same equations (the floor), per stage
  (12 stages), their ratio, and exact_map's instructions in such steps.

Run: ``python benchmarks/firmware.py [--model slip|tdslip|both] [--board mps2-an386|mps2-an500|both]
[--precision double|single|both] [--strides 20] [--exact-strides 6] [--no-exact]``
(writes benchmarks/results/firmware_<precision>.txt). Needs arm-none-eabi-gcc, newlib and
qemu-system-arm (Debian: gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm).
"""
from __future__ import annotations

import argparse
import datetime
import inspect
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import slipcas.codegen.firmware as FW
from slipcas.codegen import generate
from slipcas.codegen.firmware_c import BOARDS
from slipcas.maps.tableau import N_STAGES
from slipcas.models.registry import model_from_name

RESULTS = Path(__file__).resolve().parent / "results"
HAS_PRECISION = "precision" in inspect.signature(generate).parameters


def _gen(model, out, functions, precision):
    kw = {"precision": precision} if HAS_PRECISION else {}
    return generate(model, out, functions=functions, **kw)


def _ms(instr: float, mhz: float) -> float:
    return instr / (mhz * 1e3)


class Report:
    def __init__(self):
        self.lines: list[str] = []

    def __call__(self, text: str = "") -> None:
        print(text, flush=True)
        self.lines.append(text)


def _row(out: Report, label: str, instr: np.ndarray, b, note: str = "") -> None:
    med, mx = float(np.median(instr)), float(np.max(instr))
    out(f"  {label:<28}{med:>14,.0f}{mx:>14,.0f}{_ms(med, b.real_mhz):>12.3f}{_ms(mx, b.real_mhz):>12.3f}  {note}")


def _header(out: Report, b) -> None:
    out(f"  {'call':<28}{'median instr':>14}{'max instr':>14}{'median ms':>12}{'max ms':>12}"
        f"  (ms at {b.real_mhz:g} MHz, {b.real_part}: lower bounds)")


def aas(model, b, precision, strides, work: Path, out: Report) -> dict:
    gen = _gen(model, work / "aas", ("approx_map", "deadbeat", "adaptive_update", "exact_map"), precision)
    FW.write_firmware(gen, b.name, controller="aas", strides=strides)
    t0 = time.perf_counter()
    build = FW.build_firmware(gen, b.name, opt="-O2")
    tb = time.perf_counter() - t0
    run = FW.run_firmware(build, timeout=3600)
    bad = [(r["k"], fn, r[f"st.{fn}"]) for r in run.strides for fn in run.functions() if r[f"st.{fn}"] != 0]
    out(f"\n== {model.name}, {b.name} ({b.cpu}), {precision}: AAS controller loop, -O2, {len(run.strides)} strides "
        f"(end: {run.end['reason']}; build {tb:.0f} s, QEMU {run.seconds:.1f} s)")
    out(f"  non-zero statuses (stride, call, status): {bad if bad else 'none'}")
    _header(out, b)
    res = {}
    for fn in ("approx_map", "deadbeat", "adaptive_update", "exact_map"):
        instr = run.instructions(fn)
        res[fn] = instr
        _row(out, fn, instr, b, f"stack {run.stack(fn)} B")
    step = run.instructions("deadbeat") + run.instructions("adaptive_update")
    _row(out, "deadbeat + adaptive_update", step, b, "the AAS controller's work per apex")
    t, d, bss = build.export_size()
    out(f"  export objects (-O2): text {t:,} B, data {d} B, bss (static work arrays) {bss:,} B; linked image text "
        f"{build.image[0]:,} B (harness and newlib included)")
    res["exact_map_stack"] = run.stack("exact_map")
    return res


def exact(model, b, precision, strides, work: Path, out: Report) -> dict:
    gen = _gen(model, work / "exact", ("exact_map", "exact_step"), precision)
    FW.write_firmware(gen, b.name, controller="exact", strides=strides)
    t0 = time.perf_counter()
    build = FW.build_firmware(gen, b.name, opt="-O2")
    tb = time.perf_counter() - t0
    run = FW.run_firmware(build, timeout=3600)
    bad = [(r["k"], fn, r[f"st.{fn}"]) for r in run.strides for fn in ("exact_step", "exact_map")
           if r[f"st.{fn}"] != 0]
    out(f"\n== {model.name}, {b.name}, {precision}: exact controller loop, -O2, {len(run.strides)} strides "
        f"(end: {run.end['reason']}; build {tb:.0f} s, QEMU {run.seconds:.1f} s)")
    out(f"  non-zero statuses (stride, call, status): {bad if bad else 'none'}; update statuses "
        f"{[r['st.update'] for r in run.strides]} (stride 0: no last stride, skipped)")
    _header(out, b)
    start = run.instructions("exact_step", slice(0, 1))
    warm = run.instructions("exact_step", slice(1, None))
    cold = run.instructions("exact_step_cold", slice(1, None)) if len(run.strides) > 1 else np.array([])
    _row(out, "exact_step, stride 1", start, b, "no last stride: update skipped, deadbeat cold")
    if cold.size:
        _row(out, "exact_step, first (cold)", cold, b, "update + deadbeat cold (v_prev NaN), strides 2.. inputs")
    if warm.size:
        _row(out, "exact_step, strides 2..", warm, b, f"update + deadbeat warm started; stack "
             f"{run.stack('exact_step')} B")
    _row(out, "exact_map (plant)", run.instructions("exact_map"), b, f"stack {run.stack('exact_map')} B")
    t, d, bss = build.export_size()
    out(f"  export objects (-O2): text {t:,} B, data {d} B, bss (static work arrays) {bss:,} B")
    return {"first": cold, "warm": warm, "stack": run.stack("exact_step")}


def flash(model, b, precision, work: Path, out: Report, stack: int | None) -> None:
    gen = _gen(model, work / "flash", ("deadbeat", "exact_step"), precision)
    objs = []
    for src in gen.sources():
        obj = src.with_suffix(".os.o")
        subprocess.run(["arm-none-eabi-gcc", "-std=c99", "-Os", *b.cflags, "-ffunction-sections", "-fdata-sections",
                        "-c", str(src), "-o", str(obj)], check=True, capture_output=True)
        objs.append(obj)
    r = subprocess.run(["arm-none-eabi-size", *map(str, objs)], capture_output=True, text=True, check=True)
    rows = [tuple(int(v) for v in ln.split()[:3]) for ln in r.stdout.splitlines()[1:]]
    t, d, bss = (sum(x[i] for x in rows) for i in range(3))
    ram = f"{(bss + d) / 1024:.1f} kB static" + (f" + {stack / 1024:.1f} kB stack (exact_step, measured)"
                                                 if stack is not None else "")
    out(f"  deadbeat,exact_step export, -Os: text {t:,} B ({t / 1024:.0f} kB), data {d} B, bss {bss:,} B; "
        f"RAM {ram}")


def rk8(model, b, precision, work: Path, out: Report, exact_map_instr: np.ndarray | None) -> None:
    srcs = FW.write_rk8_bench(model, work / "rk8", b.name, precision)
    build = FW.build_image(work / "rk8", srcs, b.name, "-O2")
    run = FW.run_firmware(build, timeout=600)
    c = float(np.median(run.instructions("casadi_rk8")))
    h = float(np.median(run.instructions("hand_rk8")))
    r0 = run.strides[0]
    agree = float(np.max(np.abs(r0["x_casadi"] - r0["x_hand"]) / np.maximum(np.abs(r0["x_hand"]), 1e-300)))
    out(f"  RK8 stance step (-O2): CasADi's generated step {c:,.0f} instr = {c / N_STAGES:,.0f} per stage; "
        f"hand-written C {h:,.0f} = {h / N_STAGES:,.0f} per stage; ratio CasADi / hand {c / h:.2f} "
        f"(the two steps agree to {agree:.1e} relative)")
    if exact_map_instr is not None:
        m = float(np.median(exact_map_instr))
        out(f"  exact_map = {m / c:.0f} RK8 steps' worth of CasADi steps ({m / (c / N_STAGES):,.0f} stage "
            f"evaluations' worth): the map integrates 8 steps per stance segment plus the closing segments of "
            "the event solves; the rest is event logic and checks")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", choices=("slip", "tdslip", "both"), default="both")
    ap.add_argument("--board", choices=(*BOARDS, "both"), default="both")
    ap.add_argument("--precision", choices=("double", "single", "both"), default="double")
    ap.add_argument("--strides", type=int, default=20, help="strides of the AAS loop (default 20)")
    ap.add_argument("--exact-strides", type=int, default=6, help="strides of the exact loop (default 6)")
    ap.add_argument("--no-exact", action="store_true", help="skip the exact controller (its build takes minutes)")
    ap.add_argument("--out", default=None, help="results file (default benchmarks/results/firmware_<precision>.txt)")
    args = ap.parse_args()
    try:
        FW.check_tools()
    except FW.ToolMissing as exc:
        print(f"firmware benchmark: {exc}")
        return 0
    precisions = ["double", "single"] if args.precision == "both" else [args.precision]
    if "single" in precisions and not HAS_PRECISION:
        print("firmware benchmark: generate() has no precision argument yet: single precision skipped")
        precisions = [p for p in precisions if p != "single"]
        if not precisions:
            return 0
    models = ["slip", "tdslip"] if args.model == "both" else [args.model]
    boards = list(BOARDS) if args.board == "both" else [args.board]
    out = Report()
    cmd = "python benchmarks/firmware.py " + " ".join(sys.argv[1:])
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                         cwd=Path(__file__).parent).stdout.strip()
    out(f"{cmd.strip()}   ({datetime.date.today()}, commit {rev or '?'})")
    gcc = subprocess.run(["arm-none-eabi-gcc", "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    qemu = subprocess.run(["qemu-system-arm", "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    out(f"{gcc}; {qemu}; qemu -icount shift=0 (1 instruction = 1 ns, SysTick 25 MHz = 40 instructions/tick)")
    out("Instructions are a LOWER BOUND of cycles; ms = instructions / clock of the named part (lower bounds).")
    for name in models:
        model = model_from_name(name)
        for bn in boards:
            b = BOARDS[bn]
            for prec in precisions:
                with tempfile.TemporaryDirectory(prefix="slipcas-fw-") as tmp:
                    work = Path(tmp)
                    a = aas(model, b, prec, args.strides, work, out)
                    stack = None
                    if not args.no_exact:
                        e = exact(model, b, prec, args.exact_strides, work, out)
                        stack = e["stack"]
                        flash(model, b, prec, work, out, stack)
                    rk8(model, b, prec, work, out, a["exact_map"])
    RESULTS.mkdir(exist_ok=True)
    path = Path(args.out) if args.out else RESULTS / f"firmware_{'_'.join(precisions)}.txt"
    path.write_text("\n".join(out.lines) + "\n")
    print(f"\nwrote {path}")
    return 0


if __name__ == "__main__":
    if shutil.which("arm-none-eabi-gcc") is None:
        print("arm-none-eabi-gcc not found (Debian: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)")
        sys.exit(0)
    sys.exit(main())

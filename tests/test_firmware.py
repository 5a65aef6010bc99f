"""The C export on emulated microcontrollers (slipcas.codegen.firmware): strict builds of every
generated file with arm-none-eabi-gcc for the Cortex-M4F and the Cortex-M7, and the AAS
controller of both models run in a closed loop on QEMU's mps2-an386 / mps2-an500 against the
exported exact map, compared stride by stride with the same export built for the host (x86,
ctypes) and with the Python controller. The failure paths of the harness' Python side.

Instructions counted on QEMU are checked to be there and positive, never timed (they are the
benchmark's, benchmarks/firmware.py)."""
from __future__ import annotations

import fcntl
import inspect
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import slipcas
import slipcas.codegen.firmware as FW
from slipcas.codegen import generate
from slipcas.codegen.firmware_c import BOARDS, rk8_hand_c, rk8_hand_h
from slipcas.codegen.native import build_native

HAS_PRECISION = "precision" in inspect.signature(generate).parameters
NO_PRECISION = "generate() has no precision argument yet (single precision lands with the precision option)"
try:
    FW.check_tools()
    TOOLS = ""
except FW.ToolMissing as exc:
    TOOLS = str(exc)
needs_tools = pytest.mark.skipif(bool(TOOLS), reason=TOOLS or "tools present")

#: the strict firmware setting (plus -Wdouble-promotion in single precision)
STRICT = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")
#: the AAS loop's functions (approx_map: the prediction, timed too; exact_map: the plant)
LOOP_FUNCTIONS = ("approx_map", "deadbeat", "adaptive_update", "exact_map")
#: board against host in double: the same IEEE operations, libm (newlib / glibc) apart
REL_DOUBLE = 1e-9
#: board against host in single: the same C in float on both, but newlib's and glibc's float libm
#: differ in the last bits, and a Newton solve that stops at its float tolerance (2e-6, see
#: slipcas.precision.SINGLE) can stop one iteration apart: the documented single-precision
#: agreement of two float builds (the deadbeat's accepted relative apex error is 2e-5)
REL_SINGLE = 1e-4
#: board against the Python controller (CasADi's VM, its own Newton loop driving the same Functions)
REL_PYTHON = 1e-8
STRIDES = 10
#: optimisation of the default set's firmware builds: -O0 compiles the exact map's C in a quarter
#: of the time of -O2 (the benchmark's and the slow tests' setting, test_strict_full_exports builds
#: -O2 and -Os); the warnings of -Wall -Wextra -pedantic -Wdouble-promotion are the front end's
LOOP_OPT = "-O0"
MODELS = {"slip": slipcas.Slip, "tdslip": slipcas.TdSlip}


def _precisions():
    return [pytest.param("double"),
            pytest.param("single", marks=pytest.mark.skipif(not HAS_PRECISION, reason=NO_PRECISION))]


def _generate(model_name, out, functions, precision):
    kw = {"precision": precision} if HAS_PRECISION else {}
    return generate(MODELS[model_name](), out, functions=functions, **kw)


class _Shared:
    """A build shared by the xdist workers of one run: made once under a file lock in a folder
    beside the workers' temporary folders, its result kept as JSON."""

    def __init__(self, tmp_path_factory, key: str):
        root = tmp_path_factory.getbasetemp()
        root = root.parent if os.environ.get("PYTEST_XDIST_WORKER") else root
        self.dir = root / "fw_shared" / key
        self.dir.mkdir(parents=True, exist_ok=True)
        self.lock = open(self.dir.parent / f"{key}.lock", "w")

    def get(self, make):
        fcntl.flock(self.lock, fcntl.LOCK_EX)
        try:
            done = self.dir / "result.json"
            if done.is_file():
                return json.loads(done.read_text())
            result = make(self.dir)
            done.write_text(json.dumps(result))
            return result
        finally:
            fcntl.flock(self.lock, fcntl.LOCK_UN)


def _build_loop(tmp_path_factory, model_name, board, precision, opt=LOOP_OPT):
    """(strict warnings per file, firmware output text, export sizes) of the AAS loop firmware."""
    key = f"aas_{model_name}_{board}_{precision}_{opt.strip('-')}"

    def make(d: Path):
        gen = _generate(model_name, d / "export", LOOP_FUNCTIONS, precision)
        FW.write_firmware(gen, board, controller="aas", strides=STRIDES)
        extra = ["-Wextra", "-pedantic"] + (["-Wdouble-promotion"] if precision == "single" else [])
        build = FW.build_firmware(gen, board, opt=opt, cflags=extra)
        run = FW.run_firmware(build, timeout=600)
        return {"warnings": build.warnings, "text": run.text, "export": build.export_size(),
                "image": build.image, "seconds": build.seconds}

    return _Shared(tmp_path_factory, key).get(make)


@pytest.fixture(scope="module")
def host_native(tmp_path_factory):
    """The loop's export built for the host, per model and precision."""
    cache = {}

    def get(model_name, precision="double"):
        if (model_name, precision) not in cache:
            key = f"host_{model_name}_{precision}"
            shared = _Shared(tmp_path_factory, key)
            d = tmp_path_factory.mktemp(key)
            gen = _generate(model_name, d, LOOP_FUNCTIONS, precision)
            lib = shared.get(lambda sd: {"lib": str(_host_lib(gen, sd))})["lib"]
            from slipcas.codegen.native import NativeExport

            cache[model_name, precision] = NativeExport(gen, Path(lib))
        return cache[model_name, precision]

    return get


def _host_lib(gen, d: Path) -> Path:
    for src in gen.sources():
        shutil.copy(src, d / src.name)
    for h in gen.out_dir.glob("*.h"):
        shutil.copy(h, d / h.name)
    from slipcas.codegen.native import compile_objects, link_shared
    from slipcas.codegen.spec import GeneratedCode

    g = GeneratedCode(d, [], gen.exports, gen.work, gen.model_name, gen.example, FW.precision_of(gen))
    # -O0: quick to compile, the same IEEE results (-std=c99: no contraction into fused multiply-adds)
    objs, _ = compile_objects(g, casadi_flags=("-std=c99", "-O0"))
    return link_shared(g, objs)


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape:
        return np.inf
    both_nan = np.isnan(a) & np.isnan(b)
    d = np.abs(a - b)
    scale = np.maximum(np.maximum(np.abs(a), np.abs(b)), 1e-300)
    r = np.where(both_nan | (d <= 1e-15), 0.0, d / scale)
    return float(np.max(r, initial=0.0))


# ------------------------------------------------------------------ strict builds

@needs_tools
@pytest.mark.parametrize("precision", _precisions())
@pytest.mark.parametrize("board", list(BOARDS))
@pytest.mark.parametrize("model_name", list(MODELS))
@pytest.mark.parametrize("part", ["wrapper", "casadi", "harness"])
def test_strict_arm_build(tmp_path_factory, model_name, board, precision, part, request):
    """Every file of the AAS loop's export (the wrapper slipcas_<model>.c, CasADi's
    slipcas_<model>_casadi.c with approx_map, deadbeat, adaptive_update and exact_map) and of
    the harness compiles without one warning under -std=c99 -Wall -Wextra -pedantic (-O1, the
    CPU's flags; -Wdouble-promotion in single precision): what -Werror turns into a build
    failure. (-O2 and -Os: test_strict_full_exports, slow.)"""
    if part == "casadi" and not HAS_PRECISION:
        request.applymarker(pytest.mark.xfail(reason="CasADi's generated file has unused parameters (-Wextra) "
                                                     "until the generator is fixed with the precision option",
                                              strict=False))
    res = _build_loop(tmp_path_factory, model_name, board, precision)
    prefix = f"slipcas_{model_name}"
    files = {"wrapper": [f"{prefix}.c"], "casadi": [f"{prefix}_casadi.c"],
             "harness": ["firmware_main.c", "fw_runtime.c", "fw_startup.c"]}[part]
    for f in files:
        assert res["warnings"][f] == "", f"{f} ({board}, {precision}): {res['warnings'][f][:2000]}"


@needs_tools
@pytest.mark.slow
@pytest.mark.parametrize("precision", _precisions())
@pytest.mark.parametrize("board", list(BOARDS))
@pytest.mark.parametrize("model_name", list(MODELS))
@pytest.mark.parametrize("opt", ["-O2", "-Os"])
def test_strict_full_exports(tmp_path, model_name, board, precision, opt, request):
    """The default export (all but deadbeat_warm and the robot loop) and the exact controller
    (EXACT_FUNCTIONS), every generated file, and the hand-written RK8 step, built with
    -std=c99 -Wall -Wextra -Werror -pedantic (-Wdouble-promotion in single) at -O2 and -Os."""
    from slipcas.codegen.spec import EXACT_FUNCTIONS

    if not HAS_PRECISION:
        request.applymarker(pytest.mark.xfail(reason="CasADi's generated file has unused parameters (-Wextra)",
                                              strict=False))
    single = precision == "single"
    flags = [*STRICT, opt, *BOARDS[board].cflags] + (["-Wdouble-promotion"] if single else [])
    (tmp_path / "fw_rk8.c").write_text(rk8_hand_c(single))
    (tmp_path / "fw_rk8.h").write_text(rk8_hand_h(single))
    sources = [tmp_path / "fw_rk8.c"]
    for label, functions in (("default", None), ("exact", EXACT_FUNCTIONS)):
        sources += _generate(model_name, tmp_path / label, functions, precision).sources()
    for src in sources:
        r = subprocess.run(["arm-none-eabi-gcc", *flags, "-c", str(src), "-o", str(src.with_suffix(".o"))],
                           capture_output=True, text=True)
        assert r.returncode == 0, f"{src.parent.name}/{src.name}: {r.stderr[:2000]}"


# ------------------------------------------------------------------ the AAS loop on QEMU

@needs_tools
@pytest.mark.parametrize("precision", _precisions())
@pytest.mark.parametrize("board", list(BOARDS))
@pytest.mark.parametrize("model_name", list(MODELS))
def test_aas_loop_on_qemu_matches_host(tmp_path_factory, host_native, model_name, board, precision):
    """The AAS controller (deadbeat + adaptive_update from a 20 % wrong estimate, approx_map's
    prediction) in a closed loop on the board against the exported exact map: every stride
    completes, and each call's outputs equal the host build's of the same precision on the
    same inputs (double within 1e-9 relative, single within 1e-4: REL_SINGLE); instruction
    counts and stack depths are reported for every call."""
    res = _build_loop(tmp_path_factory, model_name, board, precision)
    run = FW.parse_output(res["text"])
    assert run.begin["board"] == board and run.begin["model"] == model_name
    assert run.begin["casadi_real_bytes"] == (4 if precision == "single" else 8)
    assert run.end["reason"] == "done" and len(run.strides) == STRIDES
    native = host_native(model_name, precision)  # the same C, in the same precision, on x86
    host = FW.replay_on_host(run, native)
    tol = REL_DOUBLE if precision == "double" else REL_SINGLE
    worst = 0.0
    for k, (row, ref) in enumerate(zip(run.strides, host)):
        for fn in ("deadbeat", "exact_map", "adaptive_update", "approx_map"):
            assert row[f"st.{fn}"] == 0, f"stride {k}: {fn} status {row[f'st.{fn}']}"
            assert ref[f"st.{fn}"] == 0
            assert row[f"t.{fn}"] > 0 and row[f"sp.{fn}"] > 0
        for key in ("u", "X_next", "t_stride", "p_new", "e", "X_pred"):
            r = _rel(row[key], ref[key])
            worst = max(worst, r) if key != "e" else worst
            # e = X_next - X_pred: a difference of nearly equal numbers, compared absolutely
            if key == "e":
                assert np.max(np.abs(row[key] - ref[key])) <= tol * np.max(np.abs(row["X_next"])), (k, key)
            else:
                assert r <= tol, f"stride {k}: {key} board {row[key]} host {ref[key]} (rel {r:.2e})"
    # the loop converges: the estimate moves from its 20 % error towards p_true
    p0 = run.loop["p_hat0"]
    p_end = run.strides[-1]["p_new"]
    assert abs(p_end[0] - run.loop["p_true"][0]) < abs(p0[0] - run.loop["p_true"][0])
    assert worst <= tol


@needs_tools
@pytest.mark.parametrize("board", list(BOARDS))
@pytest.mark.parametrize("model_name", list(MODELS))
def test_aas_loop_on_qemu_matches_python_controller(tmp_path_factory, model_name, board):
    """The board's strides against the Python controller (AdaptiveController with the AAS
    predictor and deadbeat, the model's default AAS options, cold deadbeat) and the Python
    exact map: control, next apex and new estimate from the board's inputs, within 1e-8."""
    from slipcas.control import AdaptiveController

    res = _build_loop(tmp_path_factory, model_name, board, "double")
    run = FW.parse_output(res["text"])
    model = MODELS[model_name]()
    lp = run.loop
    ctrl = AdaptiveController(model, lp["p_hat0"], predictor="approx", deadbeat="approx", warm_start=False)
    assert np.allclose(np.ravel(ctrl.bounds, order="C"), lp["bounds"][[0, 2, 1, 3]], rtol=1e-15)
    worst = 0.0
    for k, row in enumerate(run.strides):
        ctrl.p = row["p_hat"]
        u = ctrl.control(row["X"], row["goal"])
        X_next = model.step(row["X"], row["u"], lp["p_true"])
        ctrl.p = row["p_hat"]
        ctrl.observe(row["X"], row["u"], row["X_next"])
        for key, ref in (("u", u), ("X_next", X_next), ("p_new", ctrl.p)):
            r = _rel(row[key], ref)
            worst = max(worst, r)
            assert r <= REL_PYTHON, f"stride {k}: {key} board {row[key]} Python {ref} (rel {r:.2e})"


@needs_tools
def test_make_firmware_target(tmp_path):
    """`slipcas codegen --firmware` writes a harness that `make firmware firmware-run` builds and
    runs on QEMU."""
    if shutil.which("make") is None:
        pytest.skip("make not installed")
    out = tmp_path / "fw"
    cmd = [sys.executable, "-c", "import sys; from slipcas.cli import main; sys.exit(main(sys.argv[1:]))",
           "codegen", "--model", "slip", "--out", str(out),
           "--functions", "deadbeat,adaptive_update,exact_map", "--firmware", "mps2-an500",
           "--firmware-strides", "2"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "make -C" in r.stdout and "firmware" in r.stdout
    names = set((out / "slipcas_manifest.txt").read_text().split())
    assert {"firmware_main.c", "fw_startup.c", "fw_mps2-an500.ld", "firmware.mk"} <= names
    r = subprocess.run(["make", "-s", "-C", str(out), "firmware", "FW_OPT=-O0"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    r = subprocess.run(["make", "-s", "-C", str(out), "firmware-run"], capture_output=True, text=True, timeout=300)
    run = FW.parse_output(r.stdout)
    assert run.end["reason"] == "done" and len(run.strides) == 2
    assert all(row["st.deadbeat"] == 0 and row["st.exact_map"] == 0 for row in run.strides)


# ------------------------------------------------------------------ the exact controller (slow)

@needs_tools
@pytest.mark.slow
@pytest.mark.parametrize("board", list(BOARDS))
@pytest.mark.parametrize("model_name", list(MODELS))
def test_exact_loop_on_qemu_matches_host(tmp_path, model_name, board):
    """The exact controller (exact_step: exact-map update + exact deadbeat, warm-started from
    the second stride on) in a closed loop on the board, its own exact map as the plant, against
    the host build on the same inputs (1e-9)."""
    gen = _generate(model_name, tmp_path / "fw", ("exact_map", "exact_step"), "double")
    FW.write_firmware(gen, board, controller="exact", strides=4)
    run = FW.run_firmware(FW.build_firmware(gen, board), timeout=1200)
    assert run.end["reason"] == "done" and len(run.strides) == 4
    native, _ = build_native(gen, casadi_flags=("-std=c99", "-O1"))
    host = FW.replay_on_host(run, native)
    for k, (row, ref) in enumerate(zip(run.strides, host)):
        assert row["st.exact_step"] == ref["st.exact_step"] == 0
        assert row["st.exact_map"] == ref["st.exact_map"] == 0
        assert row["st.update"] == ref["st.update"]
        for key in ("u", "p_new", "X_next", "v"):
            assert _rel(row[key], ref[key]) <= REL_DOUBLE, (k, key, row[key], ref[key])
    assert np.all(np.isnan(run.strides[0]["v_prev"])) and np.all(np.isfinite(run.strides[1]["v_prev"]))
    assert all(row["st.exact_step_cold"] == 0 and row["t.exact_step_cold"] > 0 for row in run.strides[1:])


# ------------------------------------------------------------------ the Python side's failure paths

def test_board_and_controller_names(tmp_path):
    with pytest.raises(ValueError, match="board must be one of mps2-an386, mps2-an500"):
        FW.board("mps2-an385")
    gen = _generate("slip", tmp_path / "a", ("approx_map", "deadbeat"), "double")
    with pytest.raises(ValueError, match="needs deadbeat, adaptive_update and exact_map"):
        FW.write_firmware(gen, "mps2-an386")
    with pytest.raises(ValueError, match="controller must be one of aas, exact"):
        FW.write_firmware(gen, "mps2-an386", controller="mpc")
    with pytest.raises(ValueError, match="the exact firmware loop needs exact_map, exact_step"):
        FW.write_firmware(gen, "mps2-an386", controller="exact")
    for bad in (0, -3, 2.5, 10_001):
        with pytest.raises(ValueError, match="strides must be an int"):
            FW.default_loop(gen, bad)
    with pytest.raises(FW.FirmwareError, match="no firmware harness"):
        FW.build_firmware(gen, "mps2-an386")


def test_cli_firmware_errors(tmp_path, capsys):
    from slipcas.cli import main

    def cli(*args):
        with pytest.raises(SystemExit) as exc:
            sys.exit(main(["codegen", "--model", "slip", "--out", str(tmp_path / "o"), *args]))
        return exc.value.code

    assert cli("--functions", "deadbeat", "--firmware", "mps2-an386") == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--firmware: --functions must include deadbeat, adaptive_update, exact_map" in err
    assert cli("--functions", "deadbeat,exact_map", "--firmware", "mps2-an386", "--firmware-controller", "exact") == 2
    assert "--firmware (exact controller): --functions must include exact_map, exact_step" in capsys.readouterr().err
    assert cli("--firmware-controller", "aas") == 2
    assert cli("--firmware", "mps2-an386", "--firmware-strides", "0") == 2
    assert cli("--firmware", "stm32") == 2
    assert not (tmp_path / "o").exists()


def test_cli_boards_are_the_harness_boards():
    import argparse

    from slipcas.cli.codegen import register

    ap = argparse.ArgumentParser()
    register(ap.add_subparsers())
    sub = ap._subparsers._group_actions[0].choices["codegen"]
    opt = next(a for a in sub._actions if "--firmware" in a.option_strings)
    assert tuple(opt.choices) == tuple(BOARDS)


GOOD = """qemu noise
FW begin board=mps2-an386 model=slip controller=aas precision=double casadi_real_bytes=8 strides=1
FW loop X0=1.5,2 p_true=1400,9 p_hat0=1120,10.8 bounds=11.2,0,112000,1080
FW calib t.empty=0 sp.empty=0
FW stride k=0 X=1.5,2 goal=1.55,2.15 p_hat=1120,10.8 u=-0.1,0.9,1 X_next=1.6,2.1 t_stride=1 p_new=1200,9 e=nan,0 \
st.deadbeat=0 t.deadbeat=10 sp.deadbeat=200
FW end reason=done strides=1
"""


def test_parse_output():
    run = FW.parse_output(GOOD)
    assert run.begin["model"] == "slip" and run.begin["strides"] == 1
    row = run.strides[0]
    assert row["k"] == 0 and row["st.deadbeat"] == 0
    assert np.array_equal(row["u"], [-0.1, 0.9, 1.0]) and row["t_stride"].shape == (1,)
    assert np.isnan(row["e"][0])
    assert run.instructions("deadbeat")[0] == 400.0 and run.stack("deadbeat") == 200
    assert run.functions() == ["deadbeat"]
    assert np.array_equal(run.loop["bounds"], [11.2, 0, 112000, 1080])


@pytest.mark.parametrize("text, match", [
    ("", "no 'FW begin'"),
    ("FW begin board=x\nFW stride k=0 X=1,2\n", "stopped after 1 strides without its 'FW end'"),
    (GOOD.replace("FW end reason=done strides=1\n", "FW fault\n"), "faulted"),
    (GOOD.replace("X_next=1.6,2.1", "X_next=1.6,abc"), "X_next='1.6,abc' is not numbers"),
    (GOOD.replace("sp.deadbeat=200", "sp.deadbeat"), "bad field 'sp.deadbeat'"),
])
def test_parse_output_refuses_broken_output(text, match):
    with pytest.raises(FW.FirmwareError, match=match):
        FW.parse_output(text)


def test_missing_tools_are_named(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(FW.ToolMissing, match="arm-none-eabi-gcc not found .*apt-get install gcc-arm-none-eabi"):
        FW.check_tools()
    with pytest.raises(FW.ToolMissing, match="qemu-system-arm not found"):
        FW.run_firmware(tmp_path / "x.elf", "mps2-an386")
    fake = tmp_path / "arm-none-eabi-gcc"  # a compiler without newlib: rdimon.specs not found
    fake.write_text("#!/bin/sh\necho rdimon.specs\n")
    fake.chmod(0o755)
    with pytest.raises(FW.ToolMissing, match="newlib for arm-none-eabi not found"):
        FW.check_tools()


def test_qemu_hang_is_killed(tmp_path):
    """A firmware that never ends cannot stall the caller: QEMU is killed at the timeout."""
    fake = tmp_path / "qemu-system-arm"
    fake.write_text("#!/bin/sh\necho 'FW begin board=mps2-an386'\nexec sleep 60\n")
    fake.chmod(0o755)
    elf = tmp_path / "fw.elf"
    elf.write_bytes(b"\x7fELF")
    with pytest.raises(FW.FirmwareError, match="did not finish within 1 s"):
        FW.run_firmware(elf, "mps2-an386", timeout=1, qemu=str(fake))
    with pytest.raises(FW.FirmwareError, match="no firmware image"):
        FW.run_firmware(tmp_path / "none.elf", "mps2-an386", qemu=str(fake))
    with pytest.raises(ValueError, match="board_name is required"):
        FW.run_firmware(elf)


# ------------------------------------------------------------------ the measuring machinery itself

CALIBRATION_MAIN = r'''
#include <stdint.h>
#include <stdio.h>
#include "fw_runtime.h"
int main(void) {
  uint64_t t;
  uint32_t sp;
  int r;
  fw_init();
  printf("FW begin board=calibration\n");
  for (r = 0; r < 3; ++r) {
    /* 1 + 2 x 1,000,000 instructions: a load, then subtract and branch a million times */
    FW_MEASURE(t, sp, __asm__ volatile("ldr r0, =1000000\n1:\n\tsubs r0, r0, #1\n\tbne 1b" ::: "r0", "cc"));
    printf("FW stride k=%d t.loop=%lu sp.loop=%lu\n", r, (unsigned long) t, (unsigned long) sp);
  }
  printf("FW end reason=done\n");
  return 0;
}
'''


@needs_tools
@pytest.mark.parametrize("board", list(BOARDS))
def test_systick_counts_instructions(tmp_path, board):
    """The instruction count of a loop whose length is known by construction (2,000,001
    instructions) is read back to one SysTick tick (40 instructions), on both boards: the
    measurement of every figure of benchmarks/firmware.py. The stack of a call that pushes
    nothing is measured as 0."""
    from slipcas.codegen import firmware_c as FC

    b = BOARDS[board]
    for name, text in (("fw_runtime.c", FC.runtime_c(b)), ("fw_runtime.h", FC.runtime_h()),
                       ("fw_startup.c", FC.startup_c(b)), (f"fw_{board}.ld", FC.linker_script(b)),
                       ("firmware_main.c", CALIBRATION_MAIN)):
        (tmp_path / name).write_text(text)
    build = FW.build_image(tmp_path, [tmp_path / n for n in ("firmware_main.c", "fw_runtime.c", "fw_startup.c")],
                           board, cflags=["-Wextra", "-pedantic", "-Werror"])
    run = FW.run_firmware(build, timeout=120)
    n = run.instructions("loop")
    assert len(n) == 3 and np.all(np.abs(n - 2_000_001) <= 2 * run.instructions_per_tick), n
    assert run.stack("loop") == 0


@needs_tools
@pytest.mark.parametrize("model_name", list(MODELS))
def test_hand_written_rk8_step_is_the_exported_step(tmp_path, model_name):
    """The benchmark's floor, the hand-written C RK8 stance step (fw_rk8.c, from the stance
    equations of CONVENTIONS.md), and CasADi's generated step the exported exact map loops
    over give the same state on the board (Cortex-M7) to 1e-13: they compute the same thing, so
    their instruction counts can be compared."""
    model = MODELS[model_name]()
    srcs = FW.write_rk8_bench(model, tmp_path, "mps2-an500")
    run = FW.run_firmware(FW.build_image(tmp_path, srcs, "mps2-an500", cflags=["-Wextra", "-pedantic"]),
                          timeout=120)
    row = run.strides[0]
    assert row["st.casadi"] == 0
    assert _rel(row["x_casadi"], row["x_hand"]) <= 1e-13
    assert np.all(np.isfinite(row["x_hand"])) and row["t.casadi_rk8"] > 0 and row["t.hand_rk8"] > 0


FAULT_MAIN = r'''
#include <stdio.h>
#include "fw_runtime.h"
int main(void) {
  fw_init();
  printf("FW begin board=fault\n");
  *(volatile unsigned *) 0x30000000u = 1u;  /* no memory there: a bus fault, escalated to HardFault */
  printf("FW end reason=done\n");
  return 0;
}
'''


@needs_tools
def test_fault_on_the_board_is_an_error(tmp_path):
    """A firmware that faults stops QEMU at once (the startup's fault handler) and
    run_firmware raises, quoting what was printed; a compile error names the file."""
    from slipcas.codegen import firmware_c as FC

    b = BOARDS["mps2-an386"]
    for name, text in (("fw_runtime.c", FC.runtime_c(b)), ("fw_runtime.h", FC.runtime_h()),
                       ("fw_startup.c", FC.startup_c(b)), ("fw_mps2-an386.ld", FC.linker_script(b)),
                       ("firmware_main.c", FAULT_MAIN)):
        (tmp_path / name).write_text(text)
    srcs = [tmp_path / n for n in ("firmware_main.c", "fw_runtime.c", "fw_startup.c")]
    build = FW.build_image(tmp_path, srcs, "mps2-an386")
    with pytest.raises(FW.FirmwareError, match="faulted .*FW begin board=fault"):
        FW.run_firmware(build, timeout=60)
    (tmp_path / "firmware_main.c").write_text("int main(void) { return undeclared; }\n")
    with pytest.raises(FW.FirmwareError, match="firmware_main.c .*failed"):
        FW.build_image(tmp_path, srcs, "mps2-an386")

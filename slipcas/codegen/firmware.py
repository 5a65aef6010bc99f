"""The exported controller on an emulated microcontroller: write the firmware harness
(:mod:`slipcas.codegen.firmware_c`) beside a :func:`slipcas.codegen.generate` export,
build it with ``arm-none-eabi-gcc`` (newlib, semihosting), run it on QEMU and parse what
it prints.

The boards (:data:`BOARDS`): ``mps2-an386`` (Cortex-M4F, single-precision FPU: double
runs in software) and ``mps2-an500`` (Cortex-M7, double-precision FPU). QEMU runs with
``-icount shift=0``: every instruction takes 1 ns of virtual time, SysTick runs at the
boards' 25 MHz, so one tick is 40 instructions. **Instructions are a lower bound of
cycles** (a real core stalls on loads, branches, divisions, flash wait states).

Typical use::

    gen = generate(TdSlip(), "build/td", functions=("approx_map", "deadbeat", "adaptive_update", "exact_map"))
    write_firmware(gen, "mps2-an386")
    build = build_firmware(gen, "mps2-an386")
    run = run_firmware(build)
    run.strides[0]["t.deadbeat"], run.instructions("deadbeat")
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Sequence

import casadi as ca
import numpy as np

from slipcas.codegen import firmware_c as C
from slipcas.codegen.c_text import single_c, strict_c
from slipcas.codegen.defaults import example_defaults
from slipcas.codegen.firmware_c import BOARDS, LINE_TAG, Board
from slipcas.codegen.spec import CODEGEN_OPTIONS, MANIFEST, GeneratedCode
from slipcas.errors import SlipcasError
from slipcas.maps.exact import rk8_step_function

__all__ = ["BOARDS", "FirmwareError", "ToolMissing", "FirmwareBuild", "FirmwareRun", "check_tools",
           "default_loop", "write_firmware", "build_firmware", "run_firmware", "parse_output", "board",
           "precision_of", "replay_on_host", "build_image", "write_rk8_bench", "CONTROLLERS"]

#: the closed loops the harness runs (see :func:`slipcas.codegen.firmware_c.firmware_main`)
CONTROLLERS = ("aas", "exact")
#: compiler flags of every harness build besides the CPU's (warnings shown, not errors:
#: the strict build is tests/test_firmware.py's)
BASE_CFLAGS = ("-std=c99", "-Wall", "-ffunction-sections", "-fdata-sections")
#: QEMU's icount shift: 2**shift ns of virtual time per instruction
ICOUNT_SHIFT = 0
#: files of the harness, beside the export (the board's linker script comes on top)
HARNESS_FILES = ("firmware_main.c", "fw_runtime.c", "fw_runtime.h", "fw_startup.c", "firmware.mk")


class FirmwareError(SlipcasError, RuntimeError):
    """The firmware did not build, did not run to its end on QEMU, or printed garbage."""


class ToolMissing(FirmwareError):
    """arm-none-eabi-gcc, newlib for it, or qemu-system-arm is not installed (the message
    names the Debian package)."""


def board(name: str) -> Board:
    """The :class:`~slipcas.codegen.firmware_c.Board` called ``name`` (ValueError naming the
    known ones)."""
    try:
        return BOARDS[name]
    except KeyError:
        raise ValueError(f"board must be one of {', '.join(BOARDS)}, got {name!r}") from None


def precision_of(gen: GeneratedCode) -> str:
    """``"single"`` or ``"double"``: the export's ``casadi_real`` (double for exports made
    before the precision option)."""
    return str(getattr(gen, "precision", "double") or "double")


def check_tools(qemu: bool = True, cc: str = "arm-none-eabi-gcc") -> None:
    """Raise :class:`ToolMissing` (one line naming the Debian package) unless the ARM
    compiler, newlib's semihosting library and (``qemu``) ``qemu-system-arm`` are there."""
    if shutil.which(cc) is None:
        raise ToolMissing(f"{cc} not found (Debian: apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)")
    r = subprocess.run([cc, "-print-file-name=rdimon.specs"], capture_output=True, text=True)
    if r.returncode != 0 or not os.path.isabs(r.stdout.strip()):
        raise ToolMissing("newlib for arm-none-eabi not found: no rdimon.specs (Debian: apt-get install "
                          "libnewlib-arm-none-eabi)")
    if qemu and shutil.which("qemu-system-arm") is None:
        raise ToolMissing("qemu-system-arm not found (Debian: apt-get install qemu-system-arm)")


def default_loop(gen: GeneratedCode, strides: int = 20) -> dict:
    """The closed loop's inputs: the export's example apex ``X0`` and plant ``p_true``
    (:func:`slipcas.codegen.example_defaults`), an estimate 20 % off (``k`` 0.8x, ``d``
    1.2x), the controller's default box around it, and goals switching every 5 strides
    between the example's goal and ``X0``."""
    if not (isinstance(strides, int) and 1 <= strides <= 10_000):
        raise ValueError(f"strides must be an int in [1, 10000], got {strides!r}")
    ex = gen.example
    if ex is None:
        raise ValueError("the export has no example inputs: generate(..., example=True)")
    X0, Xg, pt = list(ex["X"]), list(ex["X_goal"]), list(ex["p_true"])
    ph = [0.8 * pt[0], 1.2 * pt[1]]
    bounds = [0.01 * ph[0], 0.0, 100.0 * ph[0], 100.0 * max(ph[1], 1.0)]
    goals = [list(Xg) if (i // 5) % 2 == 0 else list(X0) for i in range(strides)]
    return {"X0": X0, "goals": goals, "p_true": pt, "p_hat0": ph, "bounds": bounds}


def _controller_for(gen: GeneratedCode, controller: str | None) -> str:
    keys = {e.key for e in gen.exports}
    if controller is None:
        if {"deadbeat", "adaptive_update", "exact_map"} <= keys:
            return "aas"
        if {"exact_step", "exact_map"} <= keys:
            return "exact"
        raise ValueError("the firmware loop needs deadbeat, adaptive_update and exact_map (AAS controller) or "
                         f"exact_step and exact_map (exact controller) in the export; it has {', '.join(sorted(keys))}")
    if controller not in CONTROLLERS:
        raise ValueError(f"controller must be one of {', '.join(CONTROLLERS)}, got {controller!r}")
    return controller


def write_firmware(gen: GeneratedCode, board_name: str = "mps2-an386", controller: str | None = None,
                   strides: int = 20, loop: dict | None = None, opt: str = "-O2") -> list[Path]:
    """Write the firmware harness for ``board_name`` into the export's folder.

    Parameters
    ----------
    gen : GeneratedCode
        The export (:func:`slipcas.codegen.generate`); it must hold ``exact_map`` (the plant)
        and the controller's functions.
    board_name : {"mps2-an386", "mps2-an500"}
    controller : {"aas", "exact"}, optional
        Default: ``aas`` when deadbeat and adaptive_update are exported, else ``exact``.
    strides : int
        Strides of the closed loop (:func:`default_loop`).
    loop : dict, optional
        The loop's inputs (keys of :func:`default_loop`), instead of the default.
    opt : str
        Optimisation flag of ``firmware.mk`` (``-O2``, ``-Os``, ...).

    Returns
    -------
    list of Path
        The files written (also added to the export's manifest).
    """
    b = board(board_name)
    ctl = _controller_for(gen, controller)
    lp = default_loop(gen, strides) if loop is None else loop
    single = precision_of(gen) == "single"
    texts = {
        "firmware_main.c": C.firmware_main(gen, b, ctl, lp, single),
        "fw_runtime.c": C.runtime_c(b),
        "fw_runtime.h": C.runtime_h(),
        "fw_startup.c": C.startup_c(b),
        f"fw_{b.name}.ld": C.linker_script(b),
        "firmware.mk": C.firmware_mk(gen, b, opt),
    }
    out = []
    for name, text in texts.items():
        path = gen.out_dir / name
        path.write_text(text)
        out.append(path)
    manifest = gen.out_dir / MANIFEST
    if manifest.is_file():
        have = manifest.read_text()
        listed = set(have.split())
        extra = "".join(f"{p.name}\n" for p in out if p.name not in listed)
        manifest.write_text(have + extra)
    return out


@dataclass
class FirmwareBuild:
    """A linked firmware image.

    Attributes
    ----------
    elf : Path
    board : Board
    objects : dict
        ``source name -> (text, data, bss)`` bytes of each object (``arm-none-eabi-size``).
    image : (int, int, int)
        ``(text, data, bss)`` of the linked image (harness and newlib included).
    warnings : dict
        Compiler stderr per source name.
    seconds : dict
        Compile seconds per source name.
    gen : GeneratedCode or None
    opt : str
    """

    elf: Path
    board: Board
    objects: dict[str, tuple[int, int, int]]
    image: tuple[int, int, int]
    warnings: dict[str, str]
    seconds: dict[str, float]
    gen: GeneratedCode | None
    opt: str

    def export_size(self) -> tuple[int, int, int]:
        """``(text, data, bss)`` of the export's two objects (wrapper + CasADi file): the
        controller's flash (text + data) and its static work arrays (bss)."""
        names = [p.name for p in self.gen.sources()]
        return tuple(sum(self.objects[n][i] for n in names) for i in range(3))  # type: ignore[return-value]


def _size(paths: Sequence[Path], tool: str = "arm-none-eabi-size") -> list[tuple[int, int, int]]:
    r = subprocess.run([tool, *map(str, paths)], capture_output=True, text=True)
    if r.returncode != 0:
        raise FirmwareError(f"{tool} failed: {r.stderr.strip()[:400]}")
    rows = []
    for line in r.stdout.splitlines()[1:]:
        text, data, bss = (int(v) for v in line.split()[:3])
        rows.append((text, data, bss))
    return rows


def build_firmware(gen: GeneratedCode, board_name: str = "mps2-an386", opt: str = "-O2",
                   cflags: Sequence[str] = (), cc: str = "arm-none-eabi-gcc", timeout: float = 1800.0) -> FirmwareBuild:
    """Compile and link the harness and the export for ``board_name``.

    Every source is compiled with ``-std=c99 -Wall -ffunction-sections -fdata-sections``,
    ``opt``, the board's CPU flags and ``cflags``; linked with the board's linker script,
    newlib with semihosting (``--specs=rdimon.specs``) and ``--gc-sections``.
    :func:`write_firmware` must have written the harness.

    Raises
    ------
    ToolMissing
        No ARM compiler or newlib.
    FirmwareError
        A compile or link error (the command and the compiler's last lines).
    """
    d = gen.out_dir
    main = d / "firmware_main.c"
    if not main.is_file():
        raise FirmwareError(f"no firmware harness in {d}: call write_firmware (or slipcas codegen --firmware) first")
    sources = [main, d / "fw_runtime.c", d / "fw_startup.c", *gen.sources()]
    return build_image(d, sources, board_name, opt, cflags, cc, timeout, gen)


def build_image(folder: Path, sources: Sequence[Path], board_name: str, opt: str = "-O2",
                cflags: Sequence[str] = (), cc: str = "arm-none-eabi-gcc", timeout: float = 1800.0,
                gen: GeneratedCode | None = None) -> FirmwareBuild:
    """Compile ``sources`` (the harness' ``fw_startup.c`` and ``fw_runtime.c`` among them)
    and link ``fw_<board>.elf`` in ``folder`` (see :func:`build_firmware`)."""
    b = board(board_name)
    check_tools(qemu=False, cc=cc)
    d = Path(folder)
    flags = [*BASE_CFLAGS, opt, *b.cflags, *cflags]
    objs, warns, secs = [], {}, {}
    for src in map(Path, sources):
        obj = src.with_name(src.stem + ".fw.o")
        cmd = [cc, *flags, "-I", str(d), "-c", str(src), "-o", str(obj)]
        t0 = time.perf_counter()
        try:
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)
        except subprocess.TimeoutExpired:
            raise FirmwareError(f"compiling {src.name} took more than {timeout:.0f} s") from None
        secs[src.name] = time.perf_counter() - t0
        if r.returncode != 0:
            raise FirmwareError(f"{' '.join(cmd)} failed:\n{r.stderr[-3000:]}")
        warns[src.name] = r.stderr
        objs.append(obj)
    elf = d / f"fw_{b.name}.elf"
    cmd = [cc, *b.cflags, "-T", str(d / f"fw_{b.name}.ld"), "--specs=rdimon.specs", "-nostartfiles",
           "-Wl,--gc-sections", *map(str, objs), "-lm", "-o", str(elf)]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise FirmwareError(f"linking {elf.name} failed:\n{r.stderr[-3000:]}")
    sizes = _size([*objs, elf], cc.replace("gcc", "size"))
    objects = {Path(src).name: sz for src, sz in zip(sources, sizes[:-1])}
    return FirmwareBuild(elf, b, objects, sizes[-1], warns, secs, gen, opt)


def write_rk8_bench(model, folder: str | os.PathLike, board_name: str = "mps2-an386",
                    precision: str = "double") -> list[Path]:
    """Write the RK8 benchmark firmware into ``folder``: CasADi's generated code of the
    stance RK8 step the exported exact map loops over
    (:func:`slipcas.maps.exact.rk8_step_function`, same code generator options as the
    export) and the hand-written C step of the same equations
    (:func:`slipcas.codegen.firmware_c.rk8_hand_c`), each timed on the board from a
    mid-stance state of the model's example stride. Returns the C sources to build."""
    b = board(board_name)
    single = precision == "single"
    d = Path(folder)
    d.mkdir(parents=True, exist_ok=True)
    name = f"fw_casadi_rk8_{model.name}"
    f = rk8_step_function(model)
    ins = f.sx_in()
    f = ca.Function(name, ins, f.call(ins), f.name_in(), f.name_out())
    opts = dict(CODEGEN_OPTIONS)
    if single:
        opts["casadi_real"] = "float"
    cg = ca.CodeGenerator(f"{name}.c", opts)
    cg.add(f)
    cg.generate(str(d) + os.sep)
    # the export's own rewrite of CasADi's text (float math and literals in single)
    src = d / f"{name}.c"
    text = strict_c(src.read_text())
    src.write_text(single_c(text) if single else text)
    ex = default_loop_inputs(model)
    u, p = ex["u"], ex["p"]
    # a compressed leg in mid-stance: 10 % compression, theta near vertical, sinking; a step of
    # 1/8 of a 0.1 s stance (the map's 8 steps per segment)
    x = [-0.1, 2.0, 0.9 * model.rho0, -0.5, 0.0, 0.0]
    h = 0.1 / 8
    texts = {
        "firmware_main.c": C.rk8_main(b, name, model, x, 0.01, h, u, p, 1.0, single=single),
        "fw_runtime.c": C.runtime_c(b), "fw_runtime.h": C.runtime_h(), "fw_startup.c": C.startup_c(b),
        f"fw_{b.name}.ld": C.linker_script(b), "fw_rk8.c": C.rk8_hand_c(single), "fw_rk8.h": C.rk8_hand_h(single),
    }
    for n_, text in texts.items():
        (d / n_).write_text(text)
    return [d / "firmware_main.c", d / "fw_runtime.c", d / "fw_startup.c", d / "fw_rk8.c", d / f"{name}.c"]


def default_loop_inputs(model) -> dict:
    """A typical control and parameters of ``model`` for the RK8 benchmark (SI): ``u``
    (the model's ``example_control()``) and ``p`` (the export example's plant)."""
    return {"u": list(model.example_control()), "p": example_defaults(model)["p_true"]}


@dataclass
class FirmwareRun:
    """What the firmware printed, parsed (:func:`parse_output`).

    Attributes
    ----------
    begin : dict
        The ``FW begin`` fields (board, model, controller, precision, ...).
    strides : list of dict
        One ``FW stride`` line each: arrays as numpy arrays, ``st.<fn>`` statuses,
        ``t.<fn>`` SysTick ticks and ``sp.<fn>`` stack bytes as ints.
    end : dict
        The ``FW end`` fields (``reason``: ``done`` or ``plant_failed``).
    calib : dict
        Ticks and stack of an empty measured region.
    loop : dict
        The loop's constant inputs: ``X0``, ``p_true``, ``p_hat0``, ``bounds``.
    text : str
        Everything QEMU printed.
    seconds : float
        Wall time of the QEMU run.
    instructions_per_tick : float
        ``1e9 / systick_hz / 2**shift`` (40 at shift 0).
    """

    begin: dict
    strides: list[dict]
    end: dict
    calib: dict
    text: str
    seconds: float = 0.0
    instructions_per_tick: float = 40.0
    loop: dict = field(default_factory=dict)

    def functions(self) -> list[str]:
        """The measured functions (``t.<fn>`` keys of the strides)."""
        return [k[2:] for k in self.strides[0] if k.startswith("t.")] if self.strides else []

    def instructions(self, fn: str, strides: slice | None = None) -> np.ndarray:
        """Instructions per call of ``fn`` over the strides (a lower bound of cycles; one
        tick's resolution: +-40 instructions)."""
        rows = self.strides[strides] if strides is not None else self.strides
        return np.array([r[f"t.{fn}"] * self.instructions_per_tick for r in rows], dtype=float)

    def stack(self, fn: str) -> int:
        """Largest stack use of ``fn`` over the run (bytes, from the painted stack)."""
        return max(int(r[f"sp.{fn}"]) for r in self.strides)


def _value(text: str):
    """A field's value: int, numpy array (comma-separated or one float) or str."""
    try:
        return int(text)
    except ValueError:
        pass
    if _is_number_list(text):
        return np.array([float(v) for v in text.split(",")])
    return text


def _is_number_list(text: str) -> bool:
    try:
        [float(v) for v in text.split(",")]
    except ValueError:
        return False
    return True


def parse_output(text: str, instructions_per_tick: float = 40.0) -> FirmwareRun:
    """Parse the ``FW ...`` lines of a firmware run (other lines are ignored).

    Raises
    ------
    FirmwareError
        The firmware faulted, never began, or stopped before its ``FW end`` line (the
        last lines printed are quoted).
    """
    lines = {"begin": None, "end": None, "calib": {}, "loop": {}}
    strides = []
    for line in text.splitlines():
        parsed = _parse_line(line)
        if parsed is None:
            continue
        kind, fields = parsed
        if kind == "fault":
            raise FirmwareError("the firmware faulted on the board (HardFault / UsageFault / ...): "
                                + _tail(text))
        if kind == "stride":
            strides.append(fields)
        elif kind in lines:
            lines[kind] = fields
    if lines["begin"] is None:
        raise FirmwareError("the firmware printed no 'FW begin' line: " + _tail(text))
    if lines["end"] is None:
        raise FirmwareError(f"the firmware stopped after {len(strides)} strides without its 'FW end' line: "
                            + _tail(text))
    return FirmwareRun(lines["begin"], strides, lines["end"], lines["calib"], text,
                       instructions_per_tick=instructions_per_tick, loop=lines["loop"])


def _parse_line(line: str) -> tuple[str, dict] | None:
    """``(kind, fields)`` of one ``FW <kind> key=value ...`` line (None for any other line);
    the arrays of ``stride`` and ``loop`` lines as float arrays."""
    parts = line.split()
    if not parts or parts[0] != LINE_TAG or len(parts) < 2:
        return None
    kind = parts[1]
    fields = {}
    for tok in parts[2:]:
        if "=" not in tok:
            raise FirmwareError(f"firmware output: bad field {tok!r} in line {line!r}")
        k, v = tok.split("=", 1)
        fields[k] = _value(v)
    if kind in ("stride", "loop"):
        _as_arrays(fields, line)
    return kind, fields


def _as_arrays(fields: dict, line: str) -> None:
    """The numbers of a ``stride`` / ``loop`` line as 1-d float arrays (one element: no
    comma), in place; the counters ``k``, ``st.*``, ``t.*``, ``sp.*`` stay ints."""
    for k, v in fields.items():
        if k != "k" and not k.startswith(("st.", "t.", "sp.")):
            try:
                fields[k] = np.atleast_1d(np.asarray(v, dtype=float))
            except (TypeError, ValueError):
                raise FirmwareError(f"firmware output: {k}={v!r} is not numbers in line {line!r}") from None


def _tail(text: str, n: int = 5) -> str:
    lines = [ln for ln in text.strip().splitlines() if ln.strip()]
    return " | ".join(lines[-n:]) if lines else "(nothing printed)"


def run_firmware(build: FirmwareBuild | Path, board_name: str | None = None, timeout: float = 300.0,
                 qemu: str = "qemu-system-arm") -> FirmwareRun:
    """Run a firmware image on QEMU (``-icount shift=0``, semihosting) and parse its output.

    Parameters
    ----------
    build : FirmwareBuild or path of an ELF
    board_name : str, optional
        The board (required with a path).
    timeout : float
        Wall seconds before QEMU is killed (a hang never stalls the caller).

    Raises
    ------
    ToolMissing
        No ``qemu-system-arm``.
    FirmwareError
        QEMU failed, timed out, the firmware faulted or its output is incomplete.
    """
    if isinstance(build, FirmwareBuild):
        elf, b = build.elf, build.board
    else:
        elf = Path(build)
        if board_name is None:
            raise ValueError("board_name is required with an ELF path")
        b = board(board_name)
    if shutil.which(qemu) is None:
        raise ToolMissing(f"{qemu} not found (Debian: apt-get install qemu-system-arm)")
    if not elf.is_file():
        raise FirmwareError(f"no firmware image {elf}")
    cmd = [qemu, "-M", b.name, "-nographic", "-monitor", "none", "-serial", "none",
           "-semihosting-config", "enable=on,target=native", "-icount", f"shift={ICOUNT_SHIFT}",
           "-kernel", str(elf)]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL,
                            text=True, start_new_session=True)
    try:
        out, err = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        raise FirmwareError(f"QEMU {b.name} did not finish within {timeout:g} s (killed): {_tail(out or '')}") from None
    seconds = time.perf_counter() - t0
    if f"{LINE_TAG} fault" in (err or "") + (out or ""):  # the fault handler writes by SYS_WRITE0 (stderr)
        raise FirmwareError("the firmware faulted on the board (HardFault / UsageFault / ...) after: "
                            + _tail(out or ""))
    if proc.returncode != 0 and f"{LINE_TAG} end" not in (out or ""):
        raise FirmwareError(f"QEMU {b.name} exited with {proc.returncode}: {(err or '').strip()[:400]} "
                            f"{_tail(out or '')}")
    ipt = 1e9 / b.systick_hz / 2**ICOUNT_SHIFT
    run = parse_output(out, ipt)
    run.seconds = seconds
    return run


def replay_on_host(run: FirmwareRun, native) -> list[dict]:
    """The firmware's strides recomputed on the host: each stride's calls made with the
    inputs the board used (its ``X``, ``goal``, ``p_hat``, ... as printed), through
    ``native`` (a :class:`slipcas.codegen.native.NativeExport` of the same export built for
    the host), the loop's rule for a failed deadbeat included (keep the last control
    computed with status 0).

    Returns
    -------
    list of dict
        Per stride, the keys of the board's line that the calls output (arrays) and the
        ``st.<fn>`` statuses.
    """
    lp = run.loop
    p_true, bounds = lp["p_true"], lp["bounds"]
    ctl = run.begin.get("controller")
    out, u_good, have_good = [], np.zeros(3), False
    for row in run.strides:
        X, goal, p_hat = row["X"], row["goal"], row["p_hat"]
        host: dict = {}
        if ctl == "aas":
            (u,), s = native.call("deadbeat", X, goal, p_hat)
            head = "deadbeat"
        else:
            (u, p_new, upd, v), s = native.call("exact_step", X, goal, row["X_last"], row["u_last"], p_hat,
                                               bounds, row["v_prev"])
            host.update({"p_new": p_new, "v": v, "st.update": int(upd[0])})
            head = "exact_step"
        host[f"st.{head}"] = s
        if s == 0:
            u_good, have_good = u.copy(), True
        elif have_good:
            u = u_good.copy()
        host["u"] = u
        ua = row["u"]  # the control the board applied: the plant's input there
        (Xn, ts), host["st.exact_map"] = native.call("exact_map", X, ua, p_true)
        host["X_next"], host["t_stride"] = Xn, ts
        if ctl == "aas":
            if "X_pred" in row:
                (Xp, _t), host["st.approx_map"] = native.call("approx_map", X, ua, p_hat)
                host["X_pred"] = Xp
            outs, host["st.adaptive_update"] = native.call("adaptive_update", X, ua, row["X_next"], p_hat, bounds)
            names = [p.name for p in native.exports["adaptive_update"].outputs]
            res = dict(zip(names, outs))
            host["p_new"], host["e"] = res["p_new"], res["e"]
        out.append(host)
    return out

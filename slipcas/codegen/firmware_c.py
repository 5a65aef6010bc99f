"""C text of the firmware harness written by ``slipcas codegen --firmware BOARD``
(:mod:`slipcas.codegen.firmware` builds and runs it): startup code, linker script, the
board runtime (SysTick instruction counting, stack painting, semihosting), the
closed-loop ``firmware_main.c``, a hand-written RK8 stance step (the floor of the RK8
benchmark) and ``firmware.mk``. Pure string building.

Every file is plain C99 and builds with ``-std=c99 -Wall -Wextra -Werror -pedantic``
(and ``-Wdouble-promotion``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from slipcas.maps.tableau import N_STAGES, A, B, C

__all__ = ["Board", "BOARDS", "startup_c", "linker_script", "runtime_h", "runtime_c", "firmware_main",
           "rk8_hand_c", "rk8_hand_h", "rk8_main", "firmware_mk", "c_literal", "LINE_TAG"]

#: first token of every machine-readable line the firmware prints
LINE_TAG = "FW"


@dataclass(frozen=True)
class Board:
    """A QEMU board the harness targets.

    Attributes
    ----------
    name : str
        QEMU machine (``-M``).
    cpu : str
        What it models.
    cflags : tuple of str
        Code generation flags of arm-none-eabi-gcc for its CPU and FPU.
    code, ram : (int, int)
        Origin and length (bytes) of the code memory (ZBT SSRAM1, where the image is
        loaded) and of the data memory (ZBT SSRAM2/3) in QEMU's model of the board.
    systick_hz : float
        Clock of SysTick with CLKSOURCE = processor (the board's 25 MHz SYSCLK in QEMU).
    real_mhz : float
        Core clock of a real part of this class, to convert instructions to ms (a lower
        bound of the time: instructions are a lower bound of cycles).
    real_part : str
        Which part ``real_mhz`` is of.
    """

    name: str
    cpu: str
    cflags: tuple[str, ...]
    code: tuple[int, int]
    ram: tuple[int, int]
    systick_hz: float
    real_mhz: float
    real_part: str
    fpu: str


#: the boards (QEMU's ``mps2-an386``: Cortex-M4F, ``mps2-an500``: Cortex-M7 with a double FPU);
#: memory map from QEMU's hw/arm/mps2.c: ZBT SSRAM1 4 MB at 0x0, ZBT SSRAM2/3 4 MB at 0x20000000
BOARDS: dict[str, Board] = {
    "mps2-an386": Board("mps2-an386", "Cortex-M4F (FPv4-SP: single-precision FPU, double in software)",
                        ("-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"),
                        (0x00000000, 0x00400000), (0x20000000, 0x00400000), 25e6, 168.0,
                        "STM32F4 at 168 MHz", "FPv4-SP-D16"),
    "mps2-an500": Board("mps2-an500", "Cortex-M7 (FPv5-D16: double-precision FPU)",
                        ("-mcpu=cortex-m7", "-mthumb", "-mfpu=fpv5-d16", "-mfloat-abi=hard"),
                        (0x00000000, 0x00400000), (0x20000000, 0x00400000), 25e6, 216.0,
                        "STM32F7 at 216 MHz", "FPv5-D16"),
}

#: bytes of the stack region at the top of RAM (painted to measure its high-water mark)
STACK_BYTES = 0x10000


def c_literal(v: float, single: bool = False) -> str:
    """C literal of ``v`` (round-trip precision; ``f`` suffix in single precision)."""
    if math.isnan(v):
        return "NAN"
    if math.isinf(v):
        return "INFINITY" if v > 0 else "-INFINITY"
    text = repr(float(v))
    if "e" not in text and "." not in text:
        text += ".0"
    return text + ("f" if single else "")


def _init(values: Sequence[float], single: bool) -> str:
    return ", ".join(c_literal(v, single) for v in values)


def startup_c(board: Board) -> str:
    """``fw_startup.c``: the vector table (the initial stack pointer is its first word,
    put there by the linker script) and the reset handler: copy ``.data`` from flash,
    zero ``.bss``, enable the FPU (CPACR: CP10 and CP11 full access -- any float
    instruction before that faults), then ``exit(main())``. Faults print a line by
    semihosting and stop QEMU with a failure."""
    return f"""/* fw_startup.c -- startup code of the slipcas firmware harness for QEMU {board.name}
 * ({board.cpu}). Replace it by your part's startup file (vendor CMSIS) on a real board:
 * keep the FPU enable before any float instruction. */
#include <stdint.h>
#include <stdlib.h>

extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss;
extern int main(void);
extern void SysTick_Handler(void);
void Reset_Handler(void);
void fw_fault_handler(void);

typedef void (*fw_vector)(void);

/* exceptions 1..15 (entry 0, the initial stack pointer, is written by the linker script) */
__attribute__((section(".isr_vector"), used)) const fw_vector fw_vectors[15] = {{
  Reset_Handler,    /* 1 reset */
  fw_fault_handler, /* 2 NMI */
  fw_fault_handler, /* 3 HardFault */
  fw_fault_handler, /* 4 MemManage */
  fw_fault_handler, /* 5 BusFault */
  fw_fault_handler, /* 6 UsageFault (e.g. a float instruction with the FPU off) */
  0, 0, 0, 0,
  fw_fault_handler, /* 11 SVCall */
  fw_fault_handler, /* 12 DebugMonitor */
  0,
  fw_fault_handler, /* 14 PendSV */
  SysTick_Handler   /* 15 SysTick: counts the 24-bit counter's wraps */
}};

static void fw_semihost(uint32_t op, uint32_t arg) {{
  register uint32_t r0 __asm__("r0") = op;
  register uint32_t r1 __asm__("r1") = arg;
  __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
}}

void fw_fault_handler(void) {{
  static const char msg[] = "{LINE_TAG} fault\\n";
  fw_semihost(0x04u, (uint32_t) (uintptr_t) msg);  /* SYS_WRITE0 */
  fw_semihost(0x18u, 0x20023u);                    /* SYS_EXIT, ADP_Stopped_RunTimeErrorUnknown */
  for (;;) {{
  }}
}}

/* newlib's exit() runs the .fini_array through _fini (crti.o is not linked: -nostartfiles) */
void _init(void);
void _fini(void);
void _init(void) {{}}
void _fini(void) {{}}

void Reset_Handler(void) {{
  uint32_t *src = &_sidata, *dst = &_sdata;
  while (dst < &_edata) *dst++ = *src++;
  for (dst = &_sbss; dst < &_ebss;) *dst++ = 0u;
  /* SCB->CPACR: full access to CP10 and CP11 (the FPU) */
  *(volatile uint32_t *) 0xE000ED88u |= (0xFu << 20);
  __asm__ volatile("dsb\\n\\tisb" ::: "memory");
  exit(main());
}}
"""


def linker_script(board: Board) -> str:
    """``fw_<board>.ld``: code in ZBT SSRAM1 (standing in for flash), data, bss, heap
    and a stack of :data:`STACK_BYTES` at the top of ZBT SSRAM2/3."""
    (co, cl), (ro, rl) = board.code, board.ram
    return f"""/* fw_{board.name}.ld -- memory map of QEMU {board.name} ({board.cpu}):
 * ZBT SSRAM1 (code, standing in for flash) and ZBT SSRAM2/3 (data). On a real part use the
 * flash and SRAM of its datasheet. */
MEMORY
{{
  CODE (rx)  : ORIGIN = 0x{co:08X}, LENGTH = 0x{cl:08X}
  RAM  (rwx) : ORIGIN = 0x{ro:08X}, LENGTH = 0x{rl:08X}
}}

_stack_size = 0x{STACK_BYTES:X};
_estack = ORIGIN(RAM) + LENGTH(RAM);
_sstack = _estack - _stack_size;
ENTRY(Reset_Handler)

SECTIONS
{{
  .isr_vector :
  {{
    LONG(_estack)
    KEEP(*(.isr_vector))
  }} > CODE

  .text :
  {{
    *(.text*)
    *(.rodata*)
    KEEP(*(.init))
    KEEP(*(.fini))
    . = ALIGN(4);
  }} > CODE

  .ARM.extab : {{ *(.ARM.extab* .gnu.linkonce.armextab.*) }} > CODE
  .ARM.exidx :
  {{
    __exidx_start = .;
    *(.ARM.exidx* .gnu.linkonce.armexidx.*)
    __exidx_end = .;
  }} > CODE

  .preinit_array : {{ PROVIDE_HIDDEN(__preinit_array_start = .); KEEP(*(.preinit_array*)) PROVIDE_HIDDEN(__preinit_array_end = .); }} > CODE
  .init_array : {{ PROVIDE_HIDDEN(__init_array_start = .); KEEP(*(SORT(.init_array.*))) KEEP(*(.init_array*)) PROVIDE_HIDDEN(__init_array_end = .); }} > CODE
  .fini_array : {{ PROVIDE_HIDDEN(__fini_array_start = .); KEEP(*(SORT(.fini_array.*))) KEEP(*(.fini_array*)) PROVIDE_HIDDEN(__fini_array_end = .); }} > CODE

  _sidata = LOADADDR(.data);
  .data :
  {{
    . = ALIGN(4);
    _sdata = .;
    *(.data*)
    . = ALIGN(4);
    _edata = .;
  }} > RAM AT > CODE

  .bss (NOLOAD) :
  {{
    . = ALIGN(4);
    _sbss = .;
    *(.bss*)
    *(COMMON)
    . = ALIGN(4);
    _ebss = .;
  }} > RAM

  . = ALIGN(8);
  PROVIDE(end = .);
  PROVIDE(_end = .);
  ASSERT(. + 0x10000 <= _sstack, "RAM: no room left for the heap below the stack")
}}
"""


def runtime_h() -> str:
    """``fw_runtime.h``: the board services the loop uses."""
    return """/* fw_runtime.h -- board services of the slipcas firmware harness: instruction counting
 * with SysTick, stack high-water marks by painting, semihosting output. On a real board
 * replace fw_runtime.c: a cycle counter (DWT->CYCCNT on Cortex-M4/M7) instead of SysTick,
 * your UART or RTT instead of semihosting. */
#ifndef FW_RUNTIME_H
#define FW_RUNTIME_H

#include <stdint.h>

/* start SysTick (processor clock, reload 2^24 - 1, wrap interrupt) and the semihosted stdout */
void fw_init(void);
/* SysTick ticks since fw_init, wraps included (64 bit) */
uint64_t fw_ticks(void);
/* paint the stack below the caller's frame; returns the stack pointer it painted below */
uint32_t fw_stack_paint(void);
/* bytes of stack used below `sp` since fw_stack_paint returned it */
uint32_t fw_stack_used(uint32_t sp);
/* bytes of the stack region (linker script) */
uint32_t fw_stack_size(void);

/* one measured call: its SysTick ticks and stack bytes */
#define FW_MEASURE(TICKS, STACK, CALL)      \\
  do {                                     \\
    uint32_t fw_sp_ = fw_stack_paint();    \\
    uint64_t fw_t0_ = fw_ticks();          \\
    CALL;                                  \\
    (TICKS) = fw_ticks() - fw_t0_;         \\
    (STACK) = fw_stack_used(fw_sp_);       \\
  } while (0)

#endif /* FW_RUNTIME_H */
"""


def runtime_c(board: Board) -> str:
    """``fw_runtime.c``: SysTick, stack painting, newlib's semihosting (rdimon) stdout."""
    return f"""/* fw_runtime.c -- board services of the slipcas firmware harness for QEMU {board.name}.
 * Instructions are counted on QEMU's virtual clock: with `-icount shift=0` every instruction
 * takes 1 ns of virtual time and SysTick, clocked at the board's {board.systick_hz / 1e6:g} MHz, counts one tick
 * per {1e9 / board.systick_hz:g} instructions. Instructions are a lower bound of the cycles of a real core. */
#include "fw_runtime.h"

#define FW_SYST_CSR (*(volatile uint32_t *) 0xE000E010u)
#define FW_SYST_RVR (*(volatile uint32_t *) 0xE000E014u)
#define FW_SYST_CVR (*(volatile uint32_t *) 0xE000E018u)
#define FW_RELOAD 0x00FFFFFFu
#define FW_PAINT 0xC5C5C5C5u

extern uint32_t _sstack, _estack;
extern void initialise_monitor_handles(void);
void SysTick_Handler(void);

static volatile uint32_t fw_wraps;

void SysTick_Handler(void) {{ fw_wraps = fw_wraps + 1u; }}

void fw_init(void) {{
  initialise_monitor_handles();
  FW_SYST_CSR = 0u;
  FW_SYST_RVR = FW_RELOAD;
  FW_SYST_CVR = 0u;
  FW_SYST_CSR = 7u; /* ENABLE | TICKINT | CLKSOURCE = processor */
}}

uint64_t fw_ticks(void) {{
  uint32_t w, v;
  do {{
    w = fw_wraps;
    v = FW_SYST_CVR;
  }} while (w != fw_wraps);
  return (uint64_t) w * (uint64_t) (FW_RELOAD + 1u) + (uint64_t) (FW_RELOAD - v);
}}

static uint32_t fw_sp(void) {{
  uint32_t sp;
  __asm__ volatile("mov %0, sp" : "=r"(sp));
  return sp;
}}

uint32_t fw_stack_paint(void) {{
  uint32_t sp = fw_sp() - 64u; /* keep clear of this frame */
  volatile uint32_t *w = &_sstack;
  while ((uint32_t) (uintptr_t) w < sp) *w++ = FW_PAINT;
  return sp;
}}

uint32_t fw_stack_used(uint32_t sp) {{
  const volatile uint32_t *w = &_sstack;
  while ((uint32_t) (uintptr_t) w < sp && *w == FW_PAINT) ++w;
  return sp - (uint32_t) (uintptr_t) w;
}}

uint32_t fw_stack_size(void) {{ return (uint32_t) ((uintptr_t) &_estack - (uintptr_t) &_sstack); }}
"""


def _print_array(name: str, var: str, n: int) -> list[str]:
    """C lines printing `` name=v0,v1,...`` (17 significant digits)."""
    fmt = ",".join(["%.17g"] * n)
    vals = ", ".join(f"(double) {var}[{i}]" for i in range(n))
    return [f'  printf(" {name}={fmt}", {vals});']


def firmware_main(gen, board: Board, controller: str, loop: dict, single: bool = False) -> str:
    """``firmware_main.c``: the closed loop on the board.

    ``controller="aas"``: per stride ``u = deadbeat(X, goal, p_hat)``, the prediction
    ``approx_map(X, u, p_hat)`` (when exported), the plant ``X_next = exact_map(X, u,
    p_true)``, ``p_new = adaptive_update(X, u, X_next, p_hat, bounds)``.
    ``controller="exact"``: per stride ``exact_step(X, goal, X_last, u_last, p_hat, bounds,
    v_prev)`` (the update from the last stride, then the exact deadbeat; on the first
    stride ``X_last``, ``u_last`` and ``v_prev`` are NaN: no update, cold deadbeat), then the
    plant ``exact_map(X, u, p_true)``. From the second stride on the same step is also
    measured cold (``v_prev`` NaN, ``exact_step_cold``, not applied): the cost of a first
    stride that has a last stride to update from.

    With a non-zero deadbeat status the loop keeps the last control computed with status 0
    (the fallback on the first stride), as docs/firmware.rst tells a firmware to; a plant
    failure ends the run. ``loop`` holds ``X0``, ``goals`` (list of [z, ydot]),
    ``p_true``, ``p_hat0``, ``bounds`` (column-major).

    Output, one line each (``FW`` first, then ``key=value`` fields, arrays comma
    separated, 17 significant digits): ``FW begin``, ``FW calib`` (ticks of an empty
    measured region), one ``FW stride`` per stride (inputs, outputs, ``st.<fn>`` statuses,
    ``t.<fn>`` SysTick ticks and ``sp.<fn>`` stack bytes of each call), ``FW end``.
    """
    keys = {e.key for e in gen.exports}
    _check_loop_functions(controller, keys)
    n = len(loop["goals"])
    if controller == "aas":
        locs, body = _aas_locals(gen), _aas_loop(gen)
    else:
        locs, body = _exact_locals(gen), _exact_loop(gen)
    return (_fw_head(gen, board, controller, n) + "\n\n" + _fw_declarations(loop, single) + "\n\n"
            + _fw_main(gen, board, controller, single, locs, body))


#: what each closed loop of :func:`firmware_main` calls
_LOOP_NEEDS = {"aas": {"deadbeat", "adaptive_update", "exact_map"}, "exact": {"exact_step", "exact_map"}}
#: the C type of every array of the harness
_REAL = "casadi_real"


def _check_loop_functions(controller: str, keys: set[str]) -> None:
    """ValueError unless ``controller`` is a known loop and the export has its functions."""
    if controller not in _LOOP_NEEDS:
        raise ValueError(f"controller must be 'aas' or 'exact', got {controller!r}")
    missing = sorted(_LOOP_NEEDS[controller] - keys)
    if missing:
        raise ValueError(f"the {controller} firmware loop needs {', '.join(missing)} in the export")


def _fw_head(gen, board: Board, controller: str, n: int) -> str:
    """The file's comment and includes, through ``#define FW_STRIDES``."""
    funcs = ", ".join(sorted(e.key for e in gen.exports))
    return f"""/* firmware_main.c -- the slipcas {gen.model_name} {controller.upper()} controller in a closed loop on
 * QEMU {board.name} ({board.cpu}), the exported exact map as the plant, {n} strides.
 * Written by `slipcas codegen --firmware {board.name}`; functions of this export: {funcs}.
 * Each call is measured in SysTick ticks (with `qemu-system-arm -icount shift=0`:
 * {1e9 / board.systick_hz:g} instructions per tick, a lower bound of the cycles of a real core) and in stack bytes.
 * Output: machine-readable lines "{LINE_TAG} <kind> key=value ...", parsed by slipcas.codegen.firmware.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>

#include "fw_runtime.h"
#include "{gen.prefix}.h"

#define FW_STRIDES {n}"""


def _fw_declarations(loop: dict, single: bool) -> str:
    """The loop's constant inputs as static arrays (goals, X0, p_true, p_hat0, bounds)."""
    goal_init = ",\n  ".join("{" + _init(g, single) + "}" for g in loop["goals"])
    return "\n".join([
        f"static const {_REAL} fw_goals[FW_STRIDES][2] = {{\n  {goal_init}\n}};",
        f"static const {_REAL} fw_X0[2] = {{{_init(loop['X0'], single)}}};",
        f"static const {_REAL} fw_p_true[2] = {{{_init(loop['p_true'], single)}}};",
        f"static const {_REAL} fw_p_hat0[2] = {{{_init(loop['p_hat0'], single)}}};",
        f"static const {_REAL} fw_bounds[4] = {{{_init(loop['bounds'], single)}}};",
    ])


def _fw_main(gen, board: Board, controller: str, single: bool, locs: list[str], body: list[str]) -> str:
    """``main``: the locals, the ``begin`` / ``loop`` / ``calib`` lines, the loop, ``end``."""
    prec = "single" if single else "double"
    loop_print = "\n".join(_print_array("X0", "fw_X0", 2) + _print_array("p_true", "fw_p_true", 2)
                           + _print_array("p_hat0", "fw_p_hat0", 2) + _print_array("bounds", "fw_bounds", 4))
    return f"""int main(void) {{
{chr(10).join(locs)}
  int i, k, have_good;
  const char *end = "done";
  uint64_t t_empty;
  uint32_t sp_empty;
  fw_init();
  FW_MEASURE(t_empty, sp_empty, (void) 0);
  printf("{LINE_TAG} begin board={board.name} model={gen.model_name} controller={controller} precision={prec} "
         "casadi_real_bytes=%u strides=%d systick_hz={board.systick_hz:.0f} stack_region=%lu\\n",
         (unsigned) sizeof(casadi_real), FW_STRIDES, (unsigned long) fw_stack_size());
  printf("{LINE_TAG} loop");
{loop_print}
  printf("\\n");
  printf("{LINE_TAG} calib t.empty=%lu sp.empty=%lu\\n", (unsigned long) t_empty, (unsigned long) sp_empty);
{chr(10).join(body)}
  printf("{LINE_TAG} end reason=%s strides=%d\\n", end, k);
  return 0;
}}
"""


def _update_outputs(gen) -> list:
    """The ``adaptive_update`` export's output ports."""
    return next(e for e in gen.exports if e.key == "adaptive_update").outputs


def _aas_locals(gen) -> list[str]:
    """The AAS loop's arrays (the update's outputs as ``o_<name>``)."""
    outs = _update_outputs(gen)
    locs = [f"  {_REAL} X[2], u[3], u_good[3], p_hat[2], X_next[2], t_stride[1], goal[2];"]
    locs += [f"  {_REAL} o_{p.name}[{p.size}];" for p in outs]
    if "approx_map" in {e.key for e in gen.exports}:
        locs.append(f"  {_REAL} X_pred[2], t_pred_s[1];")
    return locs


def _aas_loop(gen) -> list[str]:
    """The AAS loop: deadbeat (the last good control on a failure), the prediction when
    ``approx_map`` is exported, the plant, the update, the stride's line."""
    prefix = gen.prefix
    pred = "approx_map" in {e.key for e in gen.exports}
    upd_outs = [f"o_{p.name}" for p in _update_outputs(gen)]
    body = ["  for (i = 0; i < 2; ++i) { X[i] = fw_X0[i]; p_hat[i] = fw_p_hat0[i]; }",
            "  for (i = 0; i < 3; ++i) u_good[i] = 0;",
            "  have_good = 0;",
            "  for (k = 0; k < FW_STRIDES; ++k) {",
            "    int s_db, s_map, s_upd, s_pred = 0;",
            "    uint64_t t_db, t_map, t_upd, t_pred = 0;",
            "    uint32_t sp_db, sp_map, sp_upd, sp_pred = 0;",
            "    goal[0] = fw_goals[k][0]; goal[1] = fw_goals[k][1];",
            f"    FW_MEASURE(t_db, sp_db, s_db = {prefix}_deadbeat_eval(X, goal, p_hat, u));",
            "    if (s_db == 0) { for (i = 0; i < 3; ++i) u_good[i] = u[i]; have_good = 1; }",
            "    else if (have_good) { for (i = 0; i < 3; ++i) u[i] = u_good[i]; }"]
    if pred:
        body.append(f"    FW_MEASURE(t_pred, sp_pred, s_pred = {prefix}_approx_map_eval(X, u, p_hat, X_pred, t_pred_s));")
    body += [f"    FW_MEASURE(t_map, sp_map, s_map = {prefix}_exact_map_eval(X, u, fw_p_true, X_next, t_stride));",
             f"    FW_MEASURE(t_upd, sp_upd, s_upd = {prefix}_adaptive_update_eval(X, u, X_next, p_hat, fw_bounds, "
             f"{', '.join(upd_outs)}));",
             f'    printf("{LINE_TAG} stride k=%d", k);']
    return body + _aas_stride_line(pred) + [
        '    printf("\\n");',
        "    if (s_map != 0) { end = \"plant_failed\"; ++k; break; }",
        "    for (i = 0; i < 2; ++i) { p_hat[i] = o_p_new[i]; X[i] = X_next[i]; }",
        "  }"]


def _aas_stride_line(pred: bool) -> list[str]:
    """The fields of an AAS stride's line: arrays, statuses, ticks, stack bytes."""
    body = []
    for nm, var, sz in (("X", "X", 2), ("goal", "goal", 2), ("p_hat", "p_hat", 2), ("u", "u", 3),
                        ("X_next", "X_next", 2), ("t_stride", "t_stride", 1), ("p_new", "o_p_new", 2),
                        ("e", "o_e", 2)):
        body += ["  " + s for s in _print_array(nm, var, sz)]
    if pred:
        body += ["  " + s for s in _print_array("X_pred", "X_pred", 2)]
    body.append('    printf(" st.deadbeat=%d st.exact_map=%d st.adaptive_update=%d", s_db, s_map, s_upd);')
    body.append('    printf(" t.deadbeat=%lu t.exact_map=%lu t.adaptive_update=%lu", (unsigned long) t_db, '
                '(unsigned long) t_map, (unsigned long) t_upd);')
    body.append('    printf(" sp.deadbeat=%lu sp.exact_map=%lu sp.adaptive_update=%lu", (unsigned long) sp_db, '
                '(unsigned long) sp_map, (unsigned long) sp_upd);')
    if pred:
        body.append('    printf(" st.approx_map=%d t.approx_map=%lu sp.approx_map=%lu", s_pred, '
                    '(unsigned long) t_pred, (unsigned long) sp_pred);')
    else:
        body.append("    (void) s_pred; (void) t_pred; (void) sp_pred;")
    return body


def _exact_unknowns(gen) -> int:
    """Size of ``exact_step``'s ``v_prev`` (the exact deadbeat's unknowns)."""
    st = next(e for e in gen.exports if e.key == "exact_step")
    return next(p.size for p in st.inputs if p.name == "v_prev")


def _exact_locals(gen) -> list[str]:
    """The exact loop's arrays (``*_cold``: the step measured without a warm start)."""
    nv = _exact_unknowns(gen)
    return [f"  {_REAL} X[2], X_last[2], u_last[3], u[3], u_good[3], p_hat[2], p_new[2], upd_st[1], "
            f"X_next[2], t_stride[1], goal[2], v_prev[{nv}], v[{nv}];",
            f"  {_REAL} v_nan[{nv}], u_cold[3], p_cold[2], upd_cold[1], v_cold[{nv}];"]


def _exact_loop(gen) -> list[str]:
    """The exact loop: ``exact_step`` (the last good control on a failure), the same step
    cold from the second stride on (measured, not applied), the plant, the stride's line."""
    prefix, nv = gen.prefix, _exact_unknowns(gen)
    body = ["  for (i = 0; i < 2; ++i) { X[i] = fw_X0[i]; p_hat[i] = fw_p_hat0[i]; X_last[i] = NAN; }",
            "  for (i = 0; i < 3; ++i) { u_last[i] = NAN; u_good[i] = 0; }",
            f"  for (i = 0; i < {nv}; ++i) {{ v_prev[i] = NAN; v_nan[i] = NAN; }}",
            "  have_good = 0;",
            "  for (k = 0; k < FW_STRIDES; ++k) {",
            "    int s_step, s_map, s_cold = 0;",
            "    uint64_t t_step, t_map, t_cold = 0;",
            "    uint32_t sp_step, sp_map, sp_cold = 0;",
            "    goal[0] = fw_goals[k][0]; goal[1] = fw_goals[k][1];",
            f"    FW_MEASURE(t_step, sp_step, s_step = {prefix}_exact_step_eval(X, goal, X_last, u_last, p_hat, "
            "fw_bounds, v_prev, u, p_new, upd_st, v));",
            "    if (s_step == 0) { for (i = 0; i < 3; ++i) u_good[i] = u[i]; have_good = 1; }",
            "    else if (have_good) { for (i = 0; i < 3; ++i) u[i] = u_good[i]; }",
            "    /* the first stride's cost with a last stride: the same step cold (v_prev NaN), not applied */",
            "    if (k > 0) {",
            f"      FW_MEASURE(t_cold, sp_cold, s_cold = {prefix}_exact_step_eval(X, goal, X_last, u_last, p_hat, "
            "fw_bounds, v_nan, u_cold, p_cold, upd_cold, v_cold));",
            "    }",
            f"    FW_MEASURE(t_map, sp_map, s_map = {prefix}_exact_map_eval(X, u, fw_p_true, X_next, t_stride));",
            f'    printf("{LINE_TAG} stride k=%d", k);']
    for nm, var, sz in (("X", "X", 2), ("goal", "goal", 2), ("X_last", "X_last", 2), ("u_last", "u_last", 3),
                        ("p_hat", "p_hat", 2), ("v_prev", "v_prev", nv), ("u", "u", 3), ("p_new", "p_new", 2),
                        ("v", "v", nv), ("X_next", "X_next", 2), ("t_stride", "t_stride", 1)):
        body += ["  " + s for s in _print_array(nm, var, sz)]
    return body + [
        '    printf(" st.exact_step=%d st.update=%d st.exact_map=%d", s_step, (int) upd_st[0], s_map);',
        '    printf(" t.exact_step=%lu t.exact_map=%lu", (unsigned long) t_step, (unsigned long) t_map);',
        '    printf(" sp.exact_step=%lu sp.exact_map=%lu", (unsigned long) sp_step, (unsigned long) sp_map);',
        '    if (k > 0) printf(" st.exact_step_cold=%d t.exact_step_cold=%lu sp.exact_step_cold=%lu", s_cold, '
        '(unsigned long) t_cold, (unsigned long) sp_cold);',
        '    printf("\\n");',
        "    if (s_map != 0) { end = \"plant_failed\"; ++k; break; }",
        "    for (i = 0; i < 2; ++i) { X_last[i] = X[i]; p_hat[i] = p_new[i]; X[i] = X_next[i]; }",
        "    for (i = 0; i < 3; ++i) u_last[i] = u[i];",
        f"    for (i = 0; i < {nv}; ++i) v_prev[i] = v[i];",
        "  }"]


def rk8_hand_c(single: bool = False) -> str:
    """``fw_rk8.c``: a minimal hand-written RK8 (DOP853 tableau, 12 stages) step of the
    stance of CONVENTIONS.md -- state [theta, theta_d, rho, rho_d, E_d, W_tau] as the
    exported map's, hip torque ``tau0 (1 - t/t_f)`` switched by ``on`` -- the floor the
    benchmark compares the exported RK8 step with."""
    real = "float" if single else "double"
    sfx = "f" if single else ""
    sin, cos = ("sinf", "cosf") if single else ("sin", "cos")
    rows = []
    for i in range(N_STAGES):
        terms = [f"{c_literal(a, single)} * kk[{j}][n]" for j, a in enumerate(A[i]) if a != 0.0]
        rows.append(terms)
    stage_code = []  # unrolled by hand (no loops, no zero coefficients): straight-line code as CasADi's
    for i in range(N_STAGES):
        if rows[i]:
            for m in range(6):
                comb = " + ".join(rows[i]).replace("[n]", f"[{m}]")
                stage_code.append(f"  xi[{m}] = x[{m}] + h * ({comb});")
            arg = "xi"
        else:
            arg = "x"
        stage_code.append(f"  fw_stance_rhs(t + {c_literal(C[i], single)} * h, {arg}, c, kk[{i}]);")
    final = [" + ".join(f"{c_literal(b, single)} * kk[{i}][{m}]" for i, b in enumerate(B) if b != 0.0)
             for m in range(6)]
    final_code = "\n".join(f"  x_next[{m}] = x[{m}] + h * ({final[m]});" for m in range(6))
    return f"""/* fw_rk8.c -- a minimal hand-written RK8 step (DOP853 tableau, 12 stages) of the stance
 * equations of CONVENTIONS.md, in {real}: the floor of the benchmark's "instructions per RK8 stage".
 *   rho_dd   = rho*theta_d^2 - g*cos(theta) + (k*(rho0 - rho) - d*rho_d)/m
 *   theta_dd = (g*sin(theta) - 2*rho_d*theta_d)/rho + tau/(m*rho^2),  tau = on*tau0*(1 - t/t_f)
 * State x = [theta, theta_d, rho, rho_d, E_d, W_tau] (E_d' = d*rho_d^2, W_tau' = tau*theta_d), as the
 * exported map's stance_rk8_step. Constants hoisted out of the step: c = [k, d, tau(0), slope, 1/m, g, rho0]
 * with the hip torque tau(t) = tau(0) - slope*t (TD-SLIP: on*tau0*(1 - t/t_f)); one division per stage. */
#include <math.h>

#include "fw_rk8.h"

static void fw_stance_rhs({real} t, const {real} *x, const {real} *c, {real} *dx) {{
  const {real} th = x[0], thd = x[1], rho = x[2], rhod = x[3];
  const {real} inv_rho = 1.0{sfx} / rho, tau = c[2] - c[3] * t, inv_m = c[4];
  dx[0] = thd;
  dx[1] = (c[5] * {sin}(th) - 2.0{sfx} * rhod * thd + tau * inv_m * inv_rho) * inv_rho;
  dx[2] = rhod;
  dx[3] = rho * thd * thd - c[5] * {cos}(th) + (c[0] * (c[6] - rho) - c[1] * rhod) * inv_m;
  dx[4] = c[1] * rhod * rhod;
  dx[5] = tau * thd;
}}

void fw_rk8_step(const {real} *x, {real} t, {real} h, const {real} *c, {real} *x_next) {{
  {real} kk[12][6], xi[6];
{chr(10).join(stage_code)}
{final_code}
}}
"""


def rk8_hand_h(single: bool = False) -> str:
    real = "float" if single else "double"
    return f"""/* fw_rk8.h -- the hand-written RK8 stance step (fw_rk8.c) */
#ifndef FW_RK8_H
#define FW_RK8_H
void fw_rk8_step(const {real} *x, {real} t, {real} h, const {real} *c, {real} *x_next);
#endif
"""


def firmware_mk(gen, board: Board, opt: str = "-O2") -> str:
    """``firmware.mk`` (included by the export's Makefile): ``make firmware`` builds
    ``fw.elf`` for the board, ``make firmware-run`` runs it on QEMU."""
    prefix = gen.prefix
    flags = " ".join(board.cflags)
    return f"""# firmware.mk -- the firmware harness for QEMU {board.name} ({board.cpu}), included by Makefile.
#   make firmware       fw.elf (arm-none-eabi-gcc, newlib with semihosting: --specs=rdimon.specs)
#   make firmware-run   run it: qemu-system-arm -M {board.name} ... -icount shift=0 (instructions = 1 ns each,
#                       {1e9 / board.systick_hz:g} instructions per SysTick tick; a lower bound of the cycles)
FW_CC ?= arm-none-eabi-gcc
FW_SIZE ?= arm-none-eabi-size
FW_QEMU ?= qemu-system-arm
FW_OPT ?= {opt}
FW_CPU = {flags}
FW_CFLAGS ?= -std=c99 $(FW_OPT) -Wall -Wextra -pedantic -ffunction-sections -fdata-sections $(FW_CPU)
FW_LDFLAGS = $(FW_CPU) -T fw_{board.name}.ld --specs=rdimon.specs -nostartfiles -Wl,--gc-sections
FW_SRCS = firmware_main.c fw_runtime.c fw_startup.c {prefix}.c {prefix}_casadi.c
FW_OBJS = $(FW_SRCS:.c=.fw.o)

%.fw.o: %.c
\t$(FW_CC) $(FW_CFLAGS) -c $< -o $@

fw.elf: $(FW_OBJS) fw_{board.name}.ld
\t$(FW_CC) $(FW_LDFLAGS) $(FW_OBJS) -lm -o $@
\t$(FW_SIZE) $@

firmware: fw.elf

firmware-run: fw.elf
\t$(FW_QEMU) -M {board.name} -nographic -semihosting-config enable=on,target=native -icount shift=0 -kernel fw.elf

firmware-clean:
\trm -f $(FW_OBJS) fw.elf

.PHONY: firmware firmware-run firmware-clean
"""


def rk8_main(board: Board, fname: str, model, x: Sequence[float], t: float, h: float, u: Sequence[float],
             p: Sequence[float], on: float, reps: int = 5, single: bool = False) -> str:
    """``firmware_main.c`` of the RK8 benchmark: one stance RK8 step by CasADi's generated
    ``fname`` (``(x, t, h, u, p, on) -> x_next``, the step the exported exact map loops over)
    and by the hand-written :func:`rk8_hand_c`, ``reps`` times each, ticks and results
    printed (``FW rk8 ...`` lines)."""
    real = "casadi_real"
    # the model's hip torque, linear in t over the step (TD-SLIP's ramp on*tau0*(1 - t/t_f), a
    # constant, or none): tau(t) = tau(0) - slope*t
    tau0 = float(model.torque(0.0, u, on))
    slope = tau0 - float(model.torque(1.0, u, on))
    c = [p[0], p[1], tau0, slope, 1.0 / model.m, model.g, model.rho0]
    hr = "float" if single else "double"
    return f"""/* firmware_main.c -- instructions of one RK8 stance step on QEMU {board.name}: CasADi's generated
 * {fname} (the step the exported exact map loops over) against a hand-written C step of the same
 * equations (fw_rk8.c). {1e9 / board.systick_hz:g} instructions per SysTick tick with -icount shift=0. */
#include <stdint.h>
#include <stdio.h>

#include "fw_runtime.h"
#include "fw_rk8.h"
#include "{fname}.h"

int main(void) {{
  static const {real} x[6] = {{{_init(x, single)}}};
  static const {real} t[1] = {{{_init([t], single)}}}, h[1] = {{{_init([h], single)}}};
  static const {real} u[3] = {{{_init(u, single)}}}, p[2] = {{{_init(p, single)}}};
  static const {real} on[1] = {{{_init([on], single)}}};
  static const {hr} xh[6] = {{{_init(x, single)}}};
  static const {hr} ch[7] = {{{_init(c, single)}}};
  static {real} x_next[6], w[{fname}_SZ_W > 0 ? {fname}_SZ_W : 1];
  static {hr} xh_next[6];
  static casadi_int iw[{fname}_SZ_IW > 0 ? {fname}_SZ_IW : 1];
  const {real} *arg[{fname}_SZ_ARG];
  {real} *res[{fname}_SZ_RES];
  uint64_t t_c, t_h;
  uint32_t sp_c, sp_h;
  int r, i, s = 0;
  fw_init();
  arg[0] = x; arg[1] = t; arg[2] = h; arg[3] = u; arg[4] = p; arg[5] = on;
  res[0] = x_next;
  printf("{LINE_TAG} begin board={board.name} model={model.name} bench=rk8 casadi_real_bytes=%u\\n",
         (unsigned) sizeof(casadi_real));
  for (r = 0; r < {reps}; ++r) {{
    FW_MEASURE(t_c, sp_c, s = {fname}(arg, res, iw, w, 0));
    FW_MEASURE(t_h, sp_h, fw_rk8_step(xh, ({hr}) t[0], ({hr}) h[0], ch, xh_next));
    printf("{LINE_TAG} stride k=%d st.casadi=%d t.casadi_rk8=%lu t.hand_rk8=%lu sp.casadi_rk8=%lu sp.hand_rk8=%lu", r, s,
           (unsigned long) t_c, (unsigned long) t_h, (unsigned long) sp_c, (unsigned long) sp_h);
    printf(" x_casadi=");
    for (i = 0; i < 6; ++i) printf(i ? ",%.17g" : "%.17g", (double) x_next[i]);
    printf(" x_hand=");
    for (i = 0; i < 6; ++i) printf(i ? ",%.17g" : "%.17g", (double) xh_next[i]);
    printf("\\n");
  }}
  printf("{LINE_TAG} end reason=done strides=%d\\n", r);
  return 0;
}}
"""

"""A C fuzz test of an export: ``fuzz_main.c`` calls every exported function with random
and extreme inputs and checks the promise of :mod:`slipcas.codegen.finite_guard`: a
status of 0 comes with finite outputs, and ``u``, ``p_new``, ``P_new`` are finite on
every status.

Inputs per call, one of three kinds in turn: every entry near the export's own example
input (one factor in [0.8, 1.2] per input, a jitter of 1e-3 per entry); the same with one
entry replaced by an extreme value; the same with every entry extreme with probability
0.3. The extreme values: NaN, +-inf, 0, -1, +-the largest finite
``casadi_real`` (1.8e308 or 3.4e38) and a tenth of it, +-1e300 in double, and denormal
numbers (the smallest normal number / 1024, and the smallest denormal). Built on the host
with ``-fsanitize=address,undefined`` by the tests, it also catches out-of-bounds work
array accesses and undefined arithmetic in the generated code.

``fuzz_main`` prints one line per function, ``fuzz <key> calls <n> ok <n_ok> bad <n_bad>``
(``ok``: status 0), the first offending call of each function on stderr, and exits 1 when
any call broke the promise.
"""
from __future__ import annotations

import math
import subprocess
from pathlib import Path
from typing import Sequence

from slipcas.codegen.spec import GeneratedCode

__all__ = ["ALWAYS_FINITE", "SANITIZE", "fuzz_source", "write_fuzz", "run_fuzz"]

#: the sanitizers of the host build of fuzz_main
SANITIZE = ("-fsanitize=address,undefined", "-fno-sanitize-recover=all")

#: outputs that must be finite on every status
ALWAYS_FINITE = ("u", "p_new", "P_new")


def _typical(ex: dict, port: str, size: int) -> list[float]:
    """The example input of a port by name (:func:`slipcas.codegen.example_inputs`)."""
    names = {"X": "X", "X_goal": "X_goal", "p": "p_true", "p_hat": "p_hat", "u": "u0", "X_next": "X_next0",
             "bounds": "bounds", "h": "h", "theta": "theta", "c": "c", "X_last": "X", "u_last": "u0",
             "t": "t_win", "y": "y_win", "z": "z_win", "n": "n_win", "R": "R_cov", "R_X": "R_X", "P": "P_cov",
             "Q": "Q_cov", "v_prev": "v_exact"}
    key = names.get(port)
    vals = ex.get(key) if key else None
    if vals is None and port == "v_prev":
        vals = ex.get("v_warm")
    if vals is None or len(vals) != size:
        vals = [1.0] * size
    return [float(v) if math.isfinite(v) else 1.0 for v in vals]


def _c_array(name: str, values: Sequence[float]) -> str:
    return f"static const double {name}[{len(values)}] = {{{', '.join(repr(v) for v in values)}}};"


def fuzz_source(gen: GeneratedCode, calls: int = 10000, seed: int = 1) -> str:
    """The text of ``fuzz_main.c`` for ``gen`` (every export, ``calls`` calls each)."""
    ex = gen.example or {}
    blocks, tables = [], []
    for e in gen.exports:
        names = []
        for j, p in enumerate(e.inputs):
            names.append(f"typ_{e.key}_{j}")
            tables.append(_c_array(names[-1], _typical(ex, p.name, p.size)))
        blocks.append(_fuzz_block(gen.prefix, e, names))
    return _fuzz_support(gen.prefix, calls, seed) + "\n" + _fuzz_main(calls, tables, blocks)


def _fuzz_block(prefix: str, e, typical: list[str]) -> str:
    """``main``'s block of one export: ``calls`` calls on inputs filled from the tables
    ``typical`` (one per input), each output checked, the count line printed."""
    arrays = list(zip(e.inputs, typical))
    decl_in = "\n".join(f"    casadi_real in{j}[{p.size}];" for j, (p, _) in enumerate(arrays))
    fill = "\n".join(f"    fill(in{j}, {t}, {p.size}, mode, pick - {sum(q.size for q, _ in arrays[:j])});"
                     for j, (p, t) in enumerate(arrays))
    total = sum(p.size for p, _ in arrays)
    decl_out = "\n".join(f"    casadi_real out{j}[{p.size}];" for j, p in enumerate(e.outputs))
    args = ", ".join([f"in{j}" for j in range(len(arrays))] + [f"out{j}" for j in range(len(e.outputs))])
    checks = []
    for j, p in enumerate(e.outputs):
        must = "1" if p.name in ALWAYS_FINITE else "(s == 0)"
        checks.append(f"    if ({must} && !all_finite(out{j}, {p.size})) {{ bad_out = \"{p.name}\"; }}")
    return f"""  {{
    long n_ok = 0, n_bad = 0, i;
    for (i = 0; i < calls; ++i) {{
{decl_in}
{decl_out}
    int mode = (int) (i % 3), pick = (int) (rnd() * {total}), s;
    const char* bad_out = 0;
{fill}
    s = {prefix}_{e.key}_eval({args});
    if (s == 0) ++n_ok;
{chr(10).join(checks)}
    if (bad_out) {{
      if (n_bad == 0) {{
        fprintf(stderr, "fuzz {e.key}: call %ld (mode %d) status %d: %s not finite\\n", i, mode, s, bad_out);
      }}
      ++n_bad;
    }}
    }}
    printf("fuzz {e.key} calls %ld ok %ld bad %ld\\n", calls, n_ok, n_bad);
    if (n_bad) failed = 1;
  }}"""


def _fuzz_support(prefix: str, calls: int, seed: int) -> str:
    """The file's comment, includes and helpers: the xorshift generator ``rnd``, the
    ``extreme`` values, ``fill`` (an input near its example) and ``all_finite``."""
    return f"""/* fuzz_main.c -- random and extreme inputs for every function of this export
 * (slipcas.codegen.fuzz): status 0 must come with finite outputs; u, p_new, P_new must be
 * finite on every status. Usage: fuzz_main [calls per function]  (default {calls})
 */
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>

#include "{prefix}.h"

static unsigned long long rng_state = {int(seed) * 2654435761 + 88172645463325252};

static double rnd(void) {{  /* xorshift64*, uniform in [0, 1) */
  rng_state ^= rng_state >> 12;
  rng_state ^= rng_state << 25;
  rng_state ^= rng_state >> 27;
  return (double) ((rng_state * 2685821657736338717ULL) >> 11) / 9007199254740992.0;
}}

static casadi_real extreme(void) {{
  const int single = sizeof(casadi_real) == sizeof(float);
  const double big = single ? (double) FLT_MAX : DBL_MAX;
  const double small = single ? (double) FLT_MIN : DBL_MIN;
  const double tiny = ldexp(small, single ? -23 : -52);  /* the smallest denormal */
  switch ((int) (rnd() * 13)) {{
    case 0: return (casadi_real) NAN;
    case 1: return (casadi_real) INFINITY;
    case 2: return (casadi_real) -INFINITY;
    case 3: return 0;
    case 4: return -1;
    case 5: return (casadi_real) big;
    case 6: return (casadi_real) -big;
    case 7: return (casadi_real) (big / 10);
    case 8: return (casadi_real) (single ? -big / 10 : -1e300);
    case 9: return (casadi_real) (single ? big / 10 : 1e300);
    case 10: return (casadi_real) (small / 1024);
    case 11: return (casadi_real) tiny;
    default: return (casadi_real) -(small / 1024);
  }}
}}

/* near the example: one factor in [0.8, 1.2] for the whole input (an ordered time window
 * stays ordered) times a jitter of 1e-3 per entry; then mode 1: entry `pick` extreme;
 * mode 2: each entry extreme with probability 0.3 */
static void fill(casadi_real* x, const double* typ, int n, int mode, int pick) {{
  int j;
  double f = 0.8 + 0.4 * rnd();
  for (j = 0; j < n; ++j) {{
    x[j] = (casadi_real) (typ[j] * f * (1 + 1e-3 * (rnd() - 0.5)));
    if ((mode == 1 && j == pick) || (mode == 2 && rnd() < 0.3)) x[j] = extreme();
  }}
}}

static int all_finite(const casadi_real* x, int n) {{
  int j;
  for (j = 0; j < n; ++j) if (!isfinite(x[j])) return 0;
  return 1;
}}
"""


def _fuzz_main(calls: int, tables: list[str], blocks: list[str]) -> str:
    """The example tables and ``main``: every function's block in turn."""
    return f"""{chr(10).join(tables)}

int main(int argc, char** argv) {{
  long calls = argc > 1 ? strtol(argv[1], NULL, 10) : {calls};
  int failed = 0;
{chr(10).join(blocks)}
  return failed;
}}
"""



def write_fuzz(gen: GeneratedCode, calls: int = 10000, seed: int = 1) -> Path:
    """Write ``fuzz_main.c`` into the export's folder; return its path."""
    path = Path(gen.out_dir) / "fuzz_main.c"
    path.write_text(fuzz_source(gen, calls, seed))
    return path


def run_fuzz(gen: GeneratedCode, work: str | Path, calls: int = 10000, opt: str = "-O0",
             cc: str = "gcc", timeout: float = 900.0) -> tuple[subprocess.CompletedProcess, dict]:
    """Write, build (``cc -std=c99 opt -g`` with :data:`SANITIZE`) and run ``fuzz_main``.

    Returns
    -------
    run : subprocess.CompletedProcess
        The run (``returncode`` 1 when a call broke the promise; the sanitizers' reports
        and the first offending call of each function on ``stderr``).
    counts : dict
        ``key -> {"calls", "ok", "bad"}`` per function.

    Raises
    ------
    RuntimeError
        The build failed (its compiler output in the message).
    """
    src = write_fuzz(gen, calls=calls)
    exe = Path(work) / f"fuzz_{gen.prefix}_{getattr(gen, 'precision', 'double')}"
    d = Path(gen.out_dir)
    cmd = [cc, "-std=c99", opt, "-g", *SANITIZE, "-o", str(exe), str(src), str(d / f"{gen.prefix}.c"),
           str(d / f"{gen.prefix}_casadi.c"), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stderr[-3000:]}")
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=timeout)
    counts = {}
    for line in run.stdout.splitlines():
        f = line.split()
        if len(f) == 8 and f[0] == "fuzz":
            counts[f[1]] = {"calls": int(f[3]), "ok": int(f[5]), "bad": int(f[7])}
    return run, counts

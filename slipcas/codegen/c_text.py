"""Rewrites of generated C text that CasADi's code generator does not do itself: the
strict-warning fixes every build needs, and the single-precision form of a file.

CasADi writes its functions with the parameters ``arg, res, iw, w, mem`` whether a
function uses them or not, and its real literals and math calls in double. Firmware is
commonly built with ``-std=c99 -Wall -Wextra -Werror -pedantic`` (and, for a
single-precision FPU, ``-Wdouble-promotion``); :func:`strict_c` and :func:`single_c` make
the generated files build under those flags without changing what they compute in double.

Only code is rewritten: comments, string and character literals and preprocessor lines
are left as they are.
"""
from __future__ import annotations

import re
import struct

__all__ = ["MATH_FUNCTIONS", "FLT_MAX", "FLT_MIN", "strict_c", "single_c", "float_literal"]

#: the libm functions that have a float form with an ``f`` suffix (C99 7.12)
MATH_FUNCTIONS = ("acos", "acosh", "asin", "asinh", "atan", "atan2", "atanh", "cbrt", "ceil", "copysign", "cos",
                  "cosh", "erf", "erfc", "exp", "exp2", "expm1", "fabs", "fdim", "floor", "fma", "fmax", "fmin",
                  "fmod", "hypot", "ldexp", "lgamma", "log", "log10", "log1p", "log2", "nearbyint", "pow",
                  "remainder", "rint", "round", "sin", "sinh", "sqrt", "tan", "tanh", "tgamma", "trunc")
#: the largest finite float and the smallest normal float
FLT_MAX = struct.unpack("<f", struct.pack("<I", 0x7F7FFFFF))[0]
FLT_MIN = struct.unpack("<f", struct.pack("<I", 0x00800000))[0]

# comments, strings, character literals and preprocessor lines (kept), or code (rewritten)
_TOKENS = re.compile(r'/\*.*?\*/|//[^\n]*|"(?:\\.|[^"\\\n])*"|\'(?:\\.|[^\'\\\n])*\'|^[ \t]*#[^\n]*',
                     re.S | re.M)
_MATH_CALL = re.compile(r"\b(" + "|".join(MATH_FUNCTIONS) + r")\s*\(")
# a decimal floating literal not already suffixed, not part of an identifier or hex number
_FLOAT_LITERAL = re.compile(r"(?<![\w.])((?:\d+\.\d*|\.\d+)(?:[eE][+-]?\d+)?|\d+[eE][+-]?\d+)(?![\w.])")
# a function definition of the generated file: 'type name(params) {' on one line
_DEFINITION = re.compile(r"^((?:static\s+)?(?:const\s+)?[A-Za-z_][\w \t\*]*?\b([A-Za-z_]\w*)\(([^()]*)\)\s*\{)[ \t]*$",
                         re.M)


def _map_code(text: str, fn) -> str:
    """``text`` with ``fn`` applied to its code only (not comments, strings, directives)."""
    out, pos = [], 0
    for m in _TOKENS.finditer(text):
        out.append(fn(text[pos:m.start()]))
        out.append(m.group(0))
        pos = m.end()
    out.append(fn(text[pos:]))
    return "".join(out)


def _param_names(params: str) -> list[str]:
    names = []
    for p in params.split(","):
        p = p.strip()
        if not p or p == "void" or p == "...":
            continue
        m = re.search(r"([A-Za-z_]\w*)\s*(?:\[[^\]]*\])?$", p)
        if m and m.group(1) not in ("void",):
            names.append(m.group(1))
    return names


def strict_c(text: str) -> str:
    """``text`` with every parameter of every function definition marked used
    (``(void)name;`` first in the body), so that ``-Wextra``'s unused-parameter warning
    does not fire on CasADi's fixed signatures. Nothing computed changes."""
    def add_voids(m: re.Match) -> str:
        names = _param_names(m.group(3))
        if not names:
            return m.group(1)
        return m.group(1) + "\n  " + " ".join(f"(void){n};" for n in names)
    return _DEFINITION.sub(add_voids, text)


def float_literal(text: str) -> str:
    """The float form of one decimal literal: the same digits with an ``f`` suffix, or,
    for a value outside float's range, the nearest normal float of the same sign
    (``FLT_MAX``; ``FLT_MIN`` for a non-zero value below it: a guard such as 1e-300,
    which is 0 in float, stays a positive guard)."""
    v = float(text)
    if v != 0 and abs(v) < FLT_MIN:
        return "1.17549435e-38f"
    if abs(v) > FLT_MAX:
        return "3.40282347e+38f"
    return text + "f"


def single_c(text: str) -> str:
    """``text`` for single precision: libm calls in their float form (``sinf``, ...),
    decimal literals float (:func:`float_literal`). ``casadi_real`` itself is set by the
    code generator's option (``float``); together nothing is promoted to double
    (``-Wdouble-promotion`` clean)."""
    def code(seg: str) -> str:
        seg = _MATH_CALL.sub(lambda m: m.group(1) + "f(", seg)
        return _FLOAT_LITERAL.sub(lambda m: float_literal(m.group(1)), seg)
    return _map_code(text, code)

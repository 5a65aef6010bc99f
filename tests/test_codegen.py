"""The C export (slipcas.codegen): generated, compiled with gcc -std=c99 -Wall, loaded back
through ctypes and compared with the Python Functions (CasADi VM) on random inputs from the
Table 3.1 / 3.3 ranges, including failing inputs; example_main; no malloc, only libm; the
Cortex-M4 build when arm-none-eabi-gcc is present; the CLI."""
from __future__ import annotations

import math
import re
import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

import slipcas
from slipcas.codegen import AAS_FUNCTIONS, default_fallback_control, example_defaults, generate
from slipcas.codegen.native import CASADI_FLAGS, build_native, compile_objects
from slipcas.models.sampling import random_stride

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")

N = 240  # random inputs per function and model (some random strides fail: counted apart)
AAS_TOL = 1e-12
EXACT_TOL = 1e-10
#: math functions (libm) and what gcc itself may emit in freestanding code
ALLOWED_UNDEFINED = {
    "acos", "asin", "atan", "atan2", "cos", "sin", "sincos", "tan", "exp", "expm1", "log", "log1p", "pow",
    "sqrt", "fabs", "fmax", "fmin", "floor", "ceil", "fmod", "tanh", "sinh", "cosh", "erf", "copysign",
    "memset", "memcpy", "memmove",
}

MODELS = {"slip": slipcas.Slip, "tdslip": slipcas.TdSlip}


def _model(name):
    return MODELS[name]()


def _map_options(model):
    from slipcas.control.adaptive.controller import DEFAULT_MAP_OPTIONS

    return DEFAULT_MAP_OPTIONS[model.name]


def _maxdiff(a, b) -> float:
    """Max abs difference, non-finite entries must agree exactly (NaN == NaN)."""
    a, b = np.ravel(np.asarray(a, dtype=float)), np.ravel(np.asarray(b, dtype=float))
    fa, fb = np.isfinite(a), np.isfinite(b)
    assert np.array_equal(fa, fb), (a, b)
    nf = ~fa
    assert np.array_equal(np.isnan(a[nf]), np.isnan(b[nf])) and np.array_equal(a[nf & ~np.isnan(a)], b[nf & ~np.isnan(b)])
    return float(np.max(np.abs(a[fa] - b[fa]), initial=0.0))


def _vm(f, *args):
    out = f(*args)
    out = [out] if f.n_out() == 1 else out
    return [np.asarray(o.full(), dtype=float).ravel(order="F") for o in out]


def _failing_strides(model, rng, n=30):
    """Inputs on which the maps must fail (and report why)."""
    out = []
    for i in range(n):
        X, u, p = random_stride(model, rng)
        kind = i % 6
        if kind == 0:
            X[0] = 0.3 * model.rho0  # apex below touchdown
        elif kind == 1:
            p[0] = -p[0]  # k <= 0
        elif kind == 2:
            X[1] = math.nan
        elif kind == 3:
            p[1] = 5 * math.sqrt(model.m * p[0])  # overdamped
        elif kind == 4:
            u[0] = 1.4  # leg angle far forward of the hip on the wrong side
        else:
            X[0] = math.inf
        out.append((X, u, p))
    return out


# ---------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module", params=["slip", "tdslip"])
def aas(request, tmp_path_factory):
    """AAS pieces + vertical-hop model, -O2, loaded back."""
    model = _model(request.param)
    out = tmp_path_factory.mktemp(f"cg_{model.name}")
    gen = generate(model, out, functions=AAS_FUNCTIONS + ("hop_stride", "hop_jac_theta"))
    native, warns = build_native(gen)
    return model, gen, native, warns


@pytest.fixture(scope="module", params=[pytest.param("slip", marks=pytest.mark.slow), "tdslip"])
def exact(request, tmp_path_factory):
    """Exact map + Jacobian. CasADi's part at -O0 to keep the tests fast (1.6 MB / 4 MB of C;
    -O2 takes 30 s / 60 s, see the slow test); our wrapper at -O2 -Werror as always."""
    model = _model(request.param)
    out = tmp_path_factory.mktemp(f"cg_exact_{model.name}")
    gen = generate(model, out, functions=("exact_map", "exact_jac_p"), example=False)
    native, warns = build_native(gen, casadi_flags=("-std=c99", "-O0", "-Wall"))
    return model, gen, native, warns


# ---------------------------------------------------------------------------- build hygiene
def test_compiles_without_warnings(aas):
    _, gen, _, warns = aas
    wrapper, casadi = (p.name for p in gen.sources())
    assert warns[wrapper] == ""  # -Wall -Wextra -Werror on our code
    assert warns[casadi] == ""  # -Wall on CasADi's part: none either


def test_no_dynamic_memory_only_libm(aas):
    _, gen, _, _ = aas
    for src in gen.out_dir.glob("slipcas_*.[ch]"):
        text = src.read_text()
        assert not re.search(r"\b(malloc|calloc|realloc|free|printf|fopen|exit)\s*\(", text), src.name
        includes = set(re.findall(r"#include\s*[<\"]([^>\"]+)[>\"]", text))
        assert includes <= {"math.h", f"{gen.prefix}.h", f"{gen.prefix}_casadi.h"}, (src.name, includes)
    objs = sorted(gen.out_dir.glob("slipcas_*.o"))
    assert objs
    r = subprocess.run(["nm", "-u", *map(str, objs)], capture_output=True, text=True, check=True)
    undefined = {ln.split()[-1] for ln in r.stdout.splitlines() if ln.strip().startswith("U")}
    own = {s for s in undefined if s.startswith(gen.prefix)}
    assert undefined - own <= ALLOWED_UNDEFINED, undefined - own - ALLOWED_UNDEFINED


# ---------------------------------------------------------------------------- AAS pieces
def test_approx_map_and_jacobian_match_python(aas):
    from slipcas.control.adaptive.controller import predictor_function

    model, _, native, _ = aas
    f = model.approx_map(**_map_options(model))
    pred = predictor_function(model, "approx", **_map_options(model))
    rng = np.random.default_rng(1)
    cases = [random_stride(model, rng) for _ in range(N)] + _failing_strides(model, rng)
    worst, n_ok, fail_codes = 0.0, 0, set()
    for X, u, p in cases:
        ref = f(X=X, u=u, p=p)
        status = int(ref["status"])
        (Xn, ts), s = native.call("approx_map", X, u, p)
        (Xn2, J), s2 = native.call("approx_jac_p", X, u, p)
        assert s == status and s2 == status, (X, u, p, s, s2, status)
        if status == 0:
            n_ok += 1
            Xp, Jr, valid = _vm(pred, X, u, p)
            assert valid[0] == 1
            worst = max(worst, _maxdiff(Xn, ref["X_next"].full()), _maxdiff(ts, ref["t_stride"].full()),
                        _maxdiff(Xn2, Xp), _maxdiff(J, Jr))
        else:
            fail_codes.add(status)
    assert n_ok >= 200
    assert len(fail_codes) >= 3  # several distinct failure reasons were exercised
    assert worst <= AAS_TOL


def _deadbeat_cases(model, rng, n):
    r = model.ranges
    cases = []
    for _ in range(n):
        X = [rng.uniform(*r["z"]), rng.uniform(*r["ydot"])]
        Xg = [rng.uniform(*r["z"]), rng.uniform(*r["ydot"])]
        p = [rng.uniform(*r["k"]), rng.uniform(*r["d"])]
        cases.append((X, Xg, p))
    z0 = r["z"][0]
    cases += [
        ([z0, 1.5], [8 * z0, 1.5], [r["k"][0], 5.0]),  # far too high: limits / residual
        ([z0, 1.5], [z0, 30.0], [r["k"][0], 5.0]),  # far too fast
        ([math.nan, 1.5], [z0, 1.5], [r["k"][0], 5.0]),
        ([z0, 1.5], [z0, 1.5], [-1.0, 5.0]),
        ([z0, 1.5], [-z0, 1.5], [r["k"][0], 5.0]),
        ([z0, 1.5], [z0, math.inf], [r["k"][0], 5.0]),
        ([z0, 1.5], [z0, 1.5], [r["k"][0], -1.0]),
    ]
    return cases


def test_deadbeat_matches_python_and_never_outputs_nan(aas):
    from slipcas.control.deadbeat.solver import Deadbeat

    model, _, native, _ = aas
    f = Deadbeat(model, map="approx", map_options=_map_options(model)).function()
    fb = np.array(default_fallback_control(model))
    rng = np.random.default_rng(2)
    worst, n_ok, codes = 0.0, 0, set()
    for X, Xg, p in _deadbeat_cases(model, rng, N + 40):
        u_ref, s_ref = _vm(f, X, Xg, p)
        (u,), s = native.call("deadbeat", X, Xg, p)
        assert s == int(s_ref[0]), (X, Xg, p, s, s_ref)
        assert np.all(np.isfinite(u))
        if s == 0:
            n_ok += 1
            worst = max(worst, _maxdiff(u, u_ref))
        else:
            codes.add(s)
            np.testing.assert_array_equal(u, fb)
    assert n_ok >= 200
    assert {1, 4, 5} & codes and 1 in codes  # invalid input and a residual/limit failure seen
    assert worst <= AAS_TOL


def _update_cases(model, rng, n):
    from slipcas.control.adaptive.update_law import default_bounds

    f = model.approx_map(**_map_options(model))
    cases = []
    while len(cases) < n:
        X, u, p_true = random_stride(model, rng)
        out = f(X=X, u=u, p=p_true)
        if int(out["status"]) != 0:
            continue
        Xn = np.asarray(out["X_next"].full()).ravel()
        p_hat = p_true * rng.uniform(0.7, 1.3, 2)
        cases.append((X, u, Xn, p_hat, default_bounds(p_hat)))
    X, u, Xn, p_hat, b = cases[0]
    cases += [
        (X, u, np.array([math.nan, Xn[1]]), p_hat, b),  # SKIP_MEASUREMENT
        (np.array([0.1 * model.rho0, X[1]]), u, Xn, p_hat, b),  # prediction fails
        (X, np.array([u[0], math.nan, u[2]]), Xn, p_hat, b),  # u not finite
        (X, u, Xn + np.array([0.5, -0.5]) * model.rho0, p_hat, b),  # large error: capped step
        (X, u, Xn, np.array([b[0, 1] * 0.99, p_hat[1]]), b),  # near the bound: clipped
    ]
    return cases


def test_adaptive_update_matches_update_law_and_observe(aas):
    from slipcas.control import AdaptiveController
    from slipcas.control.adaptive.update_law import update_function

    model, _, native, _ = aas
    f = update_function(model, predictor="approx", approx_options=_map_options(model))
    names = [n for n in f.name_out() if n != "status"]
    rng = np.random.default_rng(3)
    cases = _update_cases(model, rng, N)
    worst, codes = 0.0, set()
    for i, (X, u, Xn, p_hat, b) in enumerate(cases):
        ref = dict(zip(f.name_out(), _vm(f, X, u, Xn, p_hat, b)))
        outs, s = native.call("adaptive_update", X, u, Xn, p_hat, b)
        assert s == int(ref["status"][0])
        codes.add(s)
        for name, val in zip(names, outs):
            assert np.all(np.isfinite(outs[0]))  # p_new never NaN
            d = _maxdiff(val, ref[name])
            if name == "cond":  # up to 1e6 and more: compare relatively
                d /= max(1.0, float(np.max(np.abs(ref[name][np.isfinite(ref[name])]), initial=1.0)))
            worst = max(worst, d)
        if i % 10 == 0 or i >= len(cases) - 5:  # independent check: the Python controller
            ctl = AdaptiveController(model, p_hat, predictor="approx", compiled=False)
            info = ctl.observe(X, u, Xn)
            np.testing.assert_allclose(outs[0], info.p_after, rtol=1e-9, atol=1e-12)
    assert {0, 3, 4} <= codes
    assert worst <= AAS_TOL


def _hop_cases(model, rng, n):
    r = model.ranges
    rho0 = model.rho0
    cases = []
    for _ in range(n):
        h = rng.uniform(1.05, 1.6) * rho0
        th = [rng.uniform(*r["k"]), rng.uniform(*r["d"]), model.m * rng.uniform(0.8, 1.2)]
        c = [rho0, rng.uniform(0, 0.2) * model.m, model.g]
        cases.append((h, th, c))
    h, th, c = cases[0]
    cases += [(0.9 * rho0, th, c), (h, [th[0], 3 * math.sqrt(4 * th[2] * th[0]), th[2]], c),
              (h, [-th[0], th[1], th[2]], c)]
    return cases


def test_hop_model_matches_python(aas):
    from slipcas.identification.hop_model import stride_function

    model, _, native, _ = aas
    f = stride_function("stopper")
    th_s = ca.SX.sym("theta", 3)
    h_s, c_s = ca.SX.sym("h"), ca.SX.sym("c", 3)
    zb, hn, *_ = f(h_s, th_s, c_s)
    jac = ca.Function("j", [h_s, th_s, c_s], [ca.densify(ca.jacobian(ca.vertcat(zb, hn), th_s))])
    rng = np.random.default_rng(4)
    worst, bad = 0.0, 0
    for h, th, c in _hop_cases(model, rng, N):
        z_b, h_next, valid, t_b, t_s = (float(v) for v in f(h, th, c))
        outs, s = native.call("hop_stride", h, th, c)
        (y, J), s2 = native.call("hop_jac_theta", h, th, c)
        assert s == s2 == (0 if valid == 1 else 1)
        if s == 0:
            worst = max(worst, _maxdiff(np.concatenate(outs), [z_b, h_next, t_b, t_s]), _maxdiff(y, [z_b, h_next]),
                        _maxdiff(J, _vm(jac, h, th, c)[0]))
        else:
            bad += 1
    assert bad >= 3
    assert worst <= AAS_TOL


# ---------------------------------------------------------------------------- exact map
def test_exact_map_and_jacobian_match_python(exact):
    from slipcas.control.adaptive.controller import predictor_function

    model, gen, native, warns = exact
    assert all(w == "" for w in warns.values())
    f = model.exact_map()
    pred = predictor_function(model, "exact")
    rng = np.random.default_rng(5)
    cases = [random_stride(model, rng) for _ in range(N)] + _failing_strides(model, rng, 12)
    worst, n_ok = 0.0, 0
    for X, u, p in cases:
        ref = f(X=X, u=u, p=p)
        status = int(ref["status"])
        (Xn, ts), s = native.call("exact_map", X, u, p)
        (Xn2, J), s2 = native.call("exact_jac_p", X, u, p)
        assert s == s2 == status, (X, u, p, s, s2, status)
        if status == 0:
            n_ok += 1
            Xp, Jr, _ = _vm(pred, X, u, p)
            worst = max(worst, _maxdiff(Xn, ref["X_next"].full()), _maxdiff(ts, ref["t_stride"].full()),
                        _maxdiff(Xn2, Xp), _maxdiff(J, Jr))
    assert n_ok >= 200
    assert worst <= EXACT_TOL


@pytest.mark.slow
def test_exact_map_at_O2(tmp_path):
    """The exact map and its Jacobian compiled as shipped (-O2) agree too (about 30 s of
    compilation for SLIP)."""
    model = slipcas.Slip()
    gen = generate(model, tmp_path, functions=("exact_map", "exact_jac_p"), example=False)
    native, warns = build_native(gen, casadi_flags=CASADI_FLAGS)
    f = model.exact_map()
    rng = np.random.default_rng(6)
    for X, u, p in [random_stride(model, rng) for _ in range(50)]:
        ref = f(X=X, u=u, p=p)
        (Xn, _), s = native.call("exact_map", X, u, p)
        assert s == int(ref["status"])
        if s == 0:
            assert _maxdiff(Xn, ref["X_next"].full()) <= EXACT_TOL


# ---------------------------------------------------------------------------- example_main
def _parse(text: str) -> dict[str, list[str]]:
    return {ln.split()[0]: ln.split()[1:] for ln in text.splitlines() if ln.strip()}


def test_example_main_builds_and_matches_python(aas):
    from slipcas.control import AdaptiveController
    from slipcas.control.adaptive.update_law import default_bounds, update_function
    from slipcas.control.deadbeat.solver import Deadbeat

    model, gen, _, _ = aas
    r = subprocess.run(["make", "-C", str(gen.out_dir), "example_main"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "warning" not in r.stderr
    run = subprocess.run([str(gen.out_dir / "example_main")], capture_output=True, text=True, check=True)
    got = _parse(run.stdout)
    d = example_defaults(model)
    opts = _map_options(model)
    u, s_db = _vm(Deadbeat(model, map="approx", map_options=opts).function(), d["X"], d["X_goal"], d["p_hat"])
    assert int(got["deadbeat_status"][0]) == int(s_db[0]) == 0
    assert got["plant"] == ["approx_map"]
    Xn = model.approx_map(**opts)(X=d["X"], u=u, p=d["p_true"])["X_next"].full().ravel()
    upd = dict(zip(*[update_function(model, approx_options=opts).name_out(),
                     _vm(update_function(model, approx_options=opts), d["X"], u, Xn, d["p_hat"],
                         default_bounds(d["p_hat"]))]))
    num = lambda k: np.array([float(v) for v in got[k]])  # noqa: E731
    assert _maxdiff(num("u"), u) <= AAS_TOL
    assert _maxdiff(num("X_next"), Xn) <= AAS_TOL
    assert int(got["update_status"][0]) == int(upd["status"][0])
    assert _maxdiff(num("e"), upd["e"]) <= AAS_TOL
    assert _maxdiff(num("J"), upd["J"]) <= AAS_TOL
    assert _maxdiff(num("p_new"), upd["p_new"]) <= 1e-9
    # and the Python controller itself, from the same stride
    ctl = AdaptiveController(model, d["p_hat"], predictor="approx", compiled=False)
    np.testing.assert_allclose(ctl.control(d["X"], d["X_goal"]), num("u"), rtol=0, atol=1e-10)
    info = ctl.observe(d["X"], num("u"), num("X_next"))
    np.testing.assert_allclose(num("p_new"), info.p_after, rtol=1e-9)
    assert not np.allclose(num("p_new"), d["p_hat"])  # it did adapt


# ---------------------------------------------------------------------------- Cortex-M4
# slow: a cross-compile of the whole export (10 s), only where the GNU Arm toolchain is
# installed (benchmarks/flash_size.py measures the same objects' flash)
@pytest.mark.slow
@pytest.mark.skipif(shutil.which("arm-none-eabi-gcc") is None, reason="needs arm-none-eabi-gcc")
def test_compiles_for_cortex_m4_without_libc(aas):
    _, gen, _, _ = aas
    flags = ("-std=c99", "-O2", "-Wall", "-mcpu=cortex-m4", "-mthumb", "-mfloat-abi=hard",
             "-mfpu=fpv4-sp-d16", "-ffreestanding")
    objs, warns = compile_objects(gen, cc="arm-none-eabi-gcc", casadi_flags=flags,
                                  wrapper_flags=flags + ("-Wextra", "-Werror"), pic=False, suffix=".arm.o")
    assert all(w == "" for w in warns.values()), warns
    nm = shutil.which("arm-none-eabi-nm") or "nm"
    r = subprocess.run([nm, "-u", *map(str, objs)], capture_output=True, text=True, check=True)
    undefined = {ln.split()[-1] for ln in r.stdout.splitlines() if ln.strip().startswith("U")}
    other = {s for s in undefined if not s.startswith(gen.prefix) and not s.startswith("__aeabi_")}
    assert other <= ALLOWED_UNDEFINED, other - ALLOWED_UNDEFINED


# ---------------------------------------------------------------------------- CLI
def test_cli_writes_and_refuses(tmp_path, capsys):
    from slipcas.cli import main

    out = tmp_path / "c"
    assert main(["codegen", "--model", "slip", "--out", str(out), "--functions", "approx_map,hop_stride"]) == 0
    assert (out / "slipcas_slip.h").exists() and (out / "slipcas_slip_casadi.c").exists()
    assert (out / "Makefile").exists() and (out / "README.md").exists()
    assert (out / "example_main.c").exists()  # every export has its example
    header = (out / "slipcas_slip.h").read_text()
    assert "slipcas_slip_approx_map_eval" in header and "N s/m" in header and "SLIPCAS_MAP_NO_LIFTOFF" in header
    assert main(["codegen", "--model", "slip", "--out", str(tmp_path / "x"), "--functions", "nope"]) == 2
    assert "unknown" in capsys.readouterr().err
    assert main(["codegen", "--model", "tdslip", "--out", str(tmp_path / "y"), "--gain", "3"]) == 2


# ---------------------------------------------------------------------------- the checks in C
def test_c_flags_absurd_approx_stride_and_bad_bounds(aas):
    """The AAS self-checks and the update's bounds checks are in the Function, so in C."""
    from slipcas.control.adaptive.update_law import UpdateStatus, default_bounds
    from slipcas.errors import Status

    model, _, native, _ = aas
    if model.name == "tdslip":  # tau0 = 1000 N m: before, valid with a 2,500 J energy gain
        X, u, p = [0.3, 1.5], [-0.3, 1000.0, 0.1], [4800.0, 9.0]
    else:  # before, valid with apex [0.563 m, -3.83 m/s]; the exact map: no next apex
        X, u, p = [1.732, 0.794], [-0.713, 0.898, 0.893], [771.0, 11.0]
    _, s = native.call("approx_map", X, u, p)
    assert s == Status.OUTSIDE_APPROXIMATION
    X, u, p_true = random_stride(model, np.random.default_rng(1))
    f = model.approx_map(**_map_options(model))
    while int(f(X, u, p_true)[9]) != 0:
        X, u, p_true = random_stride(model, np.random.default_rng(int(X[0] * 1e6)))
    Xn = np.asarray(f(X, u, p_true)[0]).ravel()
    b = default_bounds(p_true)
    bad = b.copy()
    bad[0, 1] = -1.0  # k_max < 0: before, status 0 and k_new = -1
    outs, s = native.call("adaptive_update", X, u, Xn, p_true, bad)
    assert s == UpdateStatus.INVALID_BOUNDS
    np.testing.assert_array_equal(outs[0], p_true)
    bad = b.copy()
    bad[1, 1] = -1.0
    assert native.call("adaptive_update", X, u, Xn, p_true, bad)[1] == UpdateStatus.INVALID_BOUNDS
    outs, s = native.call("adaptive_update", X, u, Xn, p_true * [-1, 1], b)
    assert s == UpdateStatus.INVALID_ESTIMATE

"""The C export in both precisions, built on the host: strict warnings on every file (the
CasADi part included), the single-precision text (float math and literals, nothing
promoted to double), the Python deadbeat equal to the exported C (one default map per
model), single-precision accuracy against the double Python maps, and the finite promise
under a fuzz test built with AddressSanitizer and UBSan."""
from __future__ import annotations

import math
import re
import shutil
import subprocess

import numpy as np
import pytest

import slipcas
from slipcas.codegen import generate
from slipcas.codegen.c_text import FLT_MAX, FLT_MIN, float_literal, single_c, strict_c
from slipcas.codegen.fuzz import run_fuzz
from slipcas.codegen.native import build_native
from slipcas.control import Deadbeat

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")

STRICT = ("-std=c99", "-O0", "-Wall", "-Wextra", "-Werror", "-pedantic")  # -O0: the same front-end warnings, 4x faster
AAS = ("approx_map", "approx_jac_p", "deadbeat", "deadbeat_warm", "adaptive_update", "hop_stride", "hop_jac_theta")
MODELS = {"slip": slipcas.Slip(), "tdslip": slipcas.TdSlip()}


@pytest.fixture(scope="module", params=[("slip", "double"), ("tdslip", "double"), ("tdslip", "single"),
                                        pytest.param(("slip", "single"), marks=pytest.mark.slow)],
                ids=lambda mp: f"{mp[0]}-{mp[1]}")
def export(request, tmp_path_factory):
    name, precision = request.param
    model = MODELS[name]
    gen = generate(model, tmp_path_factory.mktemp(f"cg_{name}_{precision}"), functions=AAS, precision=precision)
    flags = STRICT + (("-Wdouble-promotion",) if precision == "single" else ())
    native, warns = build_native(gen, casadi_flags=flags)
    return model, precision, gen, native, warns


def test_every_file_builds_with_strict_warnings(export):
    """-std=c99 -Wall -Wextra -Werror -pedantic (plus -Wdouble-promotion in single) on the
    CasADi file, the wrapper and both example programs."""
    model, precision, gen, native, warns = export
    assert all(w == "" for w in warns.values()), warns
    flags = list(STRICT) + (["-Wdouble-promotion"] if precision == "single" else [])
    for name in ("example_main.c", "bench_main.c"):
        r = subprocess.run(["gcc", *flags, "-I", str(gen.out_dir), "-c", str(gen.out_dir / name), "-o", "/dev/null"],
                           capture_output=True, text=True)
        assert r.returncode == 0 and r.stderr == "", r.stderr


def test_single_is_float_throughout(export):
    model, precision, gen, native, warns = export
    text = (gen.out_dir / f"{gen.prefix}_casadi.c").read_text()
    assert "#define casadi_real " + ("float" if precision == "single" else "double") in text
    code = re.sub(r"/\*.*?\*/", "", text, flags=re.S)
    if precision == "single":
        assert not re.search(r"\b(sin|cos|sqrt|exp|fabs|fmax|fmin|atan2|acos|expm1)\(", code)
        assert re.search(r"\bsinf\(", code) or re.search(r"\bsqrtf\(", code)
        # every decimal literal of the code is a float literal
        bare = re.findall(r"(?<![\w.])\d+\.\d*(?:[eE][+-]?\d+)?(?![\w.])", code)
        assert not bare, bare[:5]
    assert native.dtype == (np.float32 if precision == "single" else np.float64)


def test_python_deadbeat_is_the_exported_c(export):
    """One default map per model: Deadbeat(model, map='approx') and the export's deadbeat
    (the model's default AAS options, e.g. TD-SLIP's 'end' variant) agree to 1e-12 in
    double; the case that differed (theta_td -0.473 against -0.445 rad) included."""
    model, precision, gen, native, warns = export
    db = Deadbeat(model, map="approx")
    cases = [(gen.example["X"], gen.example["X_goal"], gen.example["p_hat"])]
    if model.name == "tdslip":
        cases.append(([0.3, 1.5], [0.31, 1.56], [3840.0, 11.25]))
    rng = np.random.default_rng(4)
    r = model.ranges
    for _ in range(6):
        X = [rng.uniform(*r["z"]), rng.uniform(*r["ydot"])]
        G = [X[0] * rng.uniform(0.97, 1.03), X[1] * rng.uniform(0.97, 1.03)]
        cases.append((X, G, [rng.uniform(*r["k"]), rng.uniform(*r["d"])]))
    compared = 0
    for X, G, p in cases:
        try:
            u_py = db(X, G, p)
        except slipcas.control.InfeasibleGoal:
            continue
        (u_c,), status = native.call("deadbeat", X, G, p)
        if precision == "double":
            assert status == 0
            np.testing.assert_allclose(u_c, u_py, rtol=1e-12, atol=1e-12)
        elif status == 0:  # single: the documented goal miss on the double Python map
            miss = np.linalg.norm(model.step(X, u_c, p, approx=True) - np.array(G)) / np.linalg.norm(G)
            assert miss <= 1e-4
        compared += 1
    assert compared >= 5
    if model.name == "tdslip":
        (u_c,), _ = native.call("deadbeat", [0.3, 1.5], [0.31, 1.56], [3840.0, 11.25])
        assert u_c[0] == pytest.approx(-0.4448, abs=1e-3) and u_c[1] == pytest.approx(8.479, abs=1e-2)


@pytest.mark.parametrize("name", ["tdslip", pytest.param("slip", marks=pytest.mark.slow)])
def test_single_maps_match_double_python(name, tmp_path):
    """The float exact and AAS maps against the double Python maps on random strides of
    the reference ranges (inputs rounded to float first): the same status on every stride,
    X_next within 2e-5 relative in norm (float's roundoff through a stride; measured up to
    5e-6)."""
    model = MODELS[name]
    gen = generate(model, tmp_path / "c", functions=["approx_map", "exact_map"], precision="single")
    native, _ = build_native(gen, casadi_flags=("-std=c99", "-O1"))
    rng = np.random.default_rng(11)
    r = model.ranges
    u0 = np.array(gen.example["u0"])
    n_ok = 0
    for _ in range(60):
        X = [rng.uniform(*r["z"]), rng.uniform(*r["ydot"])]
        p = [rng.uniform(*r["k"]), rng.uniform(*r["d"])]
        u = u0 * (1 + 0.1 * rng.standard_normal(3))
        if model.name == "slip":
            u[1:] = np.minimum(u[1:], model.rho0)
        for key, kind in (("exact_map", "exact"), ("approx_map", "approx")):
            (Xn, _t), status = native.call(key, X, u, p)
            Xf = np.asarray(X, dtype=np.float32).astype(float)  # the inputs the float code saw
            uf, pf = np.float32(u).astype(float), np.float32(p).astype(float)
            out = (model.exact_map() if kind == "exact" else model.approx_map())(Xf, uf, pf)
            assert status == int(out[-1]), (key, X, u, p)
            if status == 0:
                ref = np.asarray(out[0]).ravel()
                assert np.linalg.norm(Xn - ref) / np.linalg.norm(ref) <= 2e-5
                n_ok += 1
    assert n_ok >= 40


def test_precision_is_checked():
    model = slipcas.TdSlip()
    for bad in ("half", "float", None, 1):
        with pytest.raises(ValueError, match="precision"):
            generate(model, "/nonexistent-never-written", functions=["approx_map"], precision=bad)
    with pytest.raises(ValueError, match="precision"):
        model.exact_map(precision="quad")
    with pytest.raises(ValueError, match="precision"):
        model.approx_map(precision="quad")


def test_float_literals_keep_range():
    """Literals outside float's range become the nearest normal float of their sign (a
    1e-300 guard stays a positive guard, not 0); comments and strings are not touched."""
    assert float_literal("2.5") == "2.5f"
    assert float(float_literal("1e-300").rstrip("f")) == pytest.approx(FLT_MIN, rel=1e-6)
    assert float(float_literal("1e300").rstrip("f")) == pytest.approx(FLT_MAX, rel=1e-6)
    text = '/* 3.8.2 and 1.5 */ x = sqrt(1.5) + y1.z; s = "2.0"; a = fmax(b, 1e-14);\n#define V 2.0\n'
    out = single_c(text)
    assert out.startswith("/* 3.8.2 and 1.5 */ x = sqrtf(1.5f) + y1.z; s = \"2.0\"; a = fmaxf(b, 1e-14f);")
    assert out.endswith("#define V 2.0\n")
    assert "casadi_fmax(" in single_c("casadi_fmax(x, y)")
    fn = "static int f(const double** arg, double** res, int* iw, double* w, int mem) {\n  return 0;\n}\n"
    assert "(void)arg; (void)res; (void)iw; (void)w; (void)mem;" in strict_c(fn)


def _run_fuzz(gen, tmp_path, calls=10000, opt="-O0"):
    return run_fuzz(gen, tmp_path, calls=calls, opt=opt)


SLOW = pytest.mark.slow
FUZZ_CASES = [
    pytest.param("tdslip", "single", AAS, id="tdslip-single-aas"),
    pytest.param("slip", "double", AAS, id="slip-double-aas"),
    pytest.param("tdslip", "double", AAS, marks=SLOW, id="tdslip-double-aas"),
    pytest.param("slip", "single", AAS, marks=SLOW, id="slip-single-aas"),
] + [pytest.param(m, p, ("exact_map", "exact_jac_p", "apex_estimate"), marks=SLOW, id=f"{m}-{p}-exact")
     for m in MODELS for p in ("double", "single")] + [
    pytest.param(m, p, ("exact_deadbeat", "exact_update", "exact_step", "rls_update", "ekf_update"), marks=SLOW,
                 id=f"{m}-{p}-robot") for m in MODELS for p in ("double", "single")]


@pytest.mark.parametrize("name, precision, functions", FUZZ_CASES)
def test_fuzz_finite_on_every_status(name, precision, functions, tmp_path):
    """>= 10,000 random and extreme calls per function (NaN, +-inf, 0, -1, the largest
    finite number, 1e300, denormals), ASan + UBSan: no offending call, no sanitizer report;
    the extreme cases (k = 1e300, g or m 1e300 or denormal, NaN / inf p_hat) among
    them by construction. The AAS set of two model/precision pairs in the default set (a
    few seconds each), the rest slow (the exact pieces take minutes to build with ASan)."""
    gen = generate(MODELS[name], tmp_path / "c", functions=functions, precision=precision)
    run, counts = _run_fuzz(gen, tmp_path, opt="-O0" if functions == AAS else "-O1")
    assert run.returncode == 0, run.stderr[-3000:]
    assert "runtime error" not in run.stderr and "AddressSanitizer" not in run.stderr
    assert set(counts) == {e.key for e in gen.exports}
    for key, c in counts.items():
        assert c["calls"] >= 10000 and c["bad"] == 0, (key, c)
        assert c["ok"] >= 300, (key, c)  # the valid region is exercised too


@pytest.mark.parametrize("precision", ["double", "single"])
def test_issue_cases_are_finite(precision, tmp_path):
    """The cases that gave non-finite outputs with status 0 before the guard."""
    model = slipcas.TdSlip()
    gen = generate(model, tmp_path / "c", functions=["approx_jac_p", "hop_stride", "hop_jac_theta", "adaptive_update"],
                   precision=precision, example=False)
    native, _ = build_native(gen, casadi_flags=("-std=c99", "-O1"))
    big = 1e300 if precision == "double" else 3e38
    tiny = 1e-310 if precision == "double" else 1e-40
    outs, s = native.call("approx_jac_p", [0.3, 1.5], [-0.3, 3.0, 0.09], [big, 9.0])
    assert s != 0 or all(np.all(np.isfinite(o)) for o in outs)
    for theta, c in (([4800, 9, 4], [0.225, 0, big]), ([4800, 9, 4], [0.225, 0, tiny]),
                     ([4800, 9, big], [0.225, 0, 9.81]), ([4800, 9, tiny], [0.225, 0, 9.81])):
        for key in ("hop_stride", "hop_jac_theta"):
            outs, s = native.call(key, [0.3], theta, c)
            assert s != 0 or all(np.all(np.isfinite(o)) for o in outs), (key, theta, c)
    B = [10.0, 0.0, 1e5, 100.0]
    for p_hat in ([math.nan, 9.0], [math.inf, 9.0], [4800.0, -math.inf]):
        outs, s = native.call("adaptive_update", [0.3, 1.5], [-0.3, 3.0, 0.09], [0.3, 1.5], p_hat, B)
        assert s != 0 and np.all(np.isfinite(outs[0]))  # p_new finite on every status


def test_fuzz_catches_a_broken_function(tmp_path):
    """The fuzz harness itself: a function that returns NaN with status 0 is reported."""
    import casadi as ca

    from slipcas.codegen import templates as T
    from slipcas.codegen.spec import Export, GeneratedCode, Port

    x = ca.SX.sym("X", 2)
    bad = ca.Function("slipcas_slip_approx_map", [x], [ca.sqrt(x[0] - 10), ca.SX(0)], ["X"], ["y", "status"])
    e = Export("approx_map", bad, "broken on purpose", [Port("X", (2, 1), "x")], [Port("y", (1, 1), "y")], "MAP")
    work = {"approx_map": (bad.sz_arg(), bad.sz_res(), bad.sz_iw(), bad.sz_w())}
    gen_c = ca.CodeGenerator("slipcas_slip_casadi.c", {"with_header": True, "casadi_int": "int"})
    gen_c.add(bad)
    gen_c.generate(str(tmp_path) + "/")
    model = slipcas.Slip()
    (tmp_path / "slipcas_slip.h").write_text(T.wrapper_header(model, [e], work))
    (tmp_path / "slipcas_slip.c").write_text(T.wrapper_source(model, [e], work))
    gen = GeneratedCode(tmp_path, [], [e], work, "slip", {"X": [1.0, 1.0]})
    run, counts = _run_fuzz(gen, tmp_path, calls=300)
    assert run.returncode == 1 and counts["approx_map"]["bad"] > 0
    assert "approx_map" in run.stderr and "not finite" in run.stderr


def test_exported_aas_controller_in_the_loop(export):
    """The exported AAS controller (deadbeat + adaptive_update, host build of the same C)
    driven by simulate() against the robot plant from a 20 % wrong estimate: status 0 on
    every call, and the estimate and tracking close to the Python double controller's
    (benchmarks/single_precision_loop.py measures 10 runs x 60 strides)."""
    from slipcas.codegen.host_controller import ExportedController
    from slipcas.control import AdaptiveController, simulate
    from slipcas.control.plants import RobotPlant

    model, precision, gen, native, warns = export
    r = model.ranges
    X0 = [0.5 * sum(r["z"]), 0.5 * sum(r["ydot"])]
    goal = [X0[0] + 0.1 * (r["z"][1] - r["z"][0]), X0[1]]
    p_true = [0.5 * sum(r["k"]), 0.5 * sum(r["d"])]
    p0 = [1.2 * v for v in p_true]
    ctl = ExportedController(native, model, p0, kind="aas")
    res = simulate(ctl, RobotPlant(model, p_true, seed=3), X0, goal, 25)
    ref = simulate(AdaptiveController.from_config("aas", model, p0), RobotPlant(model, p_true, seed=3), X0, goal, 25)
    assert res.n_strides == ref.n_strides == 25
    assert all(s["status"] == 0 for s in ctl.statuses if s["function"] == "deadbeat")
    assert {s["status"] for s in ctl.statuses if s["function"] == "adaptive_update"} <= {0, 1}  # updated, damped
    tol = 1e-9 if precision == "double" else 0.05
    np.testing.assert_allclose(res.p_hat[-1], ref.p_hat[-1], rtol=tol)
    assert np.mean(res.tracking_error()[10:]) <= 2 * np.mean(ref.tracking_error()[10:]) + 0.05
    with pytest.raises(ValueError, match="exact_step"):
        ExportedController(native, model, p0, kind="exact")

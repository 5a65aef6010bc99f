"""Benchmark: the generated C functions (slipcas.codegen) against the Python call of the same
CasADi Functions (CasADi VM), same run, same machine.

For each model it generates the export, compiles it with ``gcc -std=c99 -O2 -Wall``
(reporting the compile time), then prints for every function

* ``C ns``: ns per call timed in C itself (``bench_main.c``, best of 5 loops, no Python overhead),
* ``VM ns``: median ns per Python call of the ``casadi.Function`` (VM, includes the Python
  call overhead of a few microseconds),
* the ratio,

for the same inputs (``slipcas.codegen.example_defaults``), plus one apex-time controller
step ``controller_step`` = deadbeat + adaptive_update (which evaluates the AAS prediction
and its Jacobian), and ``controller_step_with_jac`` with a separate approx_jac_p call on top;
the Python reference for the step is ``AdaptiveController.control`` + ``observe``. Target:
controller step under 20 microseconds compiled; ``exact_step`` (the whole 'exact' controller step:
exact-map update, exact deadbeat) under 0.5 ms (SLIP) / 1 ms (TD-SLIP). It also prints the spread of the deadbeat's
C time over 200 random goals (through ctypes, about 1 us of call overhead included) because
the Newton iteration count varies.

Run: ``python benchmarks/codegen.py [--model slip|tdslip|both] [--no-exact] [--min-time 0.2]``.
"""
from __future__ import annotations

import argparse
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from slipcas.codegen import AAS_FUNCTIONS, FUNCTIONS, generate
from slipcas.codegen.native import NativeExport, link_shared
from slipcas.models.registry import model_from_name, model_names


def median_ns(fn, repeat: int) -> float:
    """Median ns of ``fn()`` over ``repeat`` calls after a warm-up."""
    fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter_ns()
        fn()
        ts.append(time.perf_counter_ns() - t0)
    return float(statistics.median(ts))


def bench_inputs(model, gen) -> dict:
    """The inputs bench_main.c uses, by port name (u and X_next computed as in C)."""
    from slipcas.codegen.templates import _bench_inputs

    vals = {k: np.array(v, dtype=float) for k, v in _bench_inputs(model, gen.example).items()}
    fns = {e.key: e.function for e in gen.exports}
    if "deadbeat" in fns:
        vals["u"] = np.asarray(fns["deadbeat"](vals["X"], vals["X_goal"], vals["p_hat"])[0].full()).ravel()
    if "approx_map" in fns:
        vals["X_next"] = np.asarray(fns["approx_map"](vals["X"], vals["u"], vals["p"])[0].full()).ravel()
    vals["bounds"] = vals["bounds"].reshape(2, 2, order="F")
    ex = gen.example  # the robot loop's inputs, as bench_main.c names them
    for port, key in (("t", "t_win"), ("y", "y_win"), ("z", "z_win"), ("n", "n_win"), ("R", "R_cov"),
                      ("R_X", "R_X"), ("P", "P_cov"), ("Q", "Q_cov")):
        v = np.array(ex[key], dtype=float)
        vals[port] = v.reshape(2, 2, order="F") if v.size == 4 else v
    if "exact_deadbeat" in fns and "deadbeat" not in fns:
        vals["u"] = np.asarray(fns["exact_deadbeat"](vals["X"], vals["X_goal"], vals["p_hat"],
                                                     vals["v_none"])[0].full()).ravel()
    vals["X_last"], vals["u_last"] = vals["X"], vals["u"]
    return vals


def run_model(name: str, exact: bool, min_time: float, repeat: int, workdir: Path, loop_runs: int = 10,
              loop_strides: int = 30) -> None:
    from slipcas.control import AdaptiveController

    model = model_from_name(name)
    functions = FUNCTIONS if exact else AAS_FUNCTIONS + ("hop_stride", "hop_jac_theta")
    out = workdir / name
    t0 = time.perf_counter()
    gen = generate(model, out, functions=functions)
    t_gen = time.perf_counter() - t0
    size = (out / f"slipcas_{name}_casadi.c").stat().st_size
    t0 = time.perf_counter()
    subprocess.run(["make", "-C", str(out), "bench_main", "lib"], check=True, capture_output=True)
    t_cc = time.perf_counter() - t0
    print(f"\n== {name}: generated {size / 1e6:.2f} MB of C in {t_gen:.1f} s; "
          f"make bench_main lib (gcc -std=c99 -O2 -Wall, objects compiled twice: plain and -fPIC) {t_cc:.1f} s")
    r = subprocess.run([str(out / "bench_main"), str(min_time)], capture_output=True, text=True, check=True)
    c_ns = {}
    for ln in r.stdout.splitlines():
        if ln.startswith("bench "):
            _, key, ns, _ = ln.split()
            c_ns[key] = float(ns)

    vals = bench_inputs(model, gen)
    vm_ns = {}
    for e in gen.exports:
        # the deadbeat in bench_main runs on the estimate p_hat, like the controller
        args = [vals["p_hat"] if (e.key in ("deadbeat", "exact_deadbeat") and p.name == "p")
                else vals["X_goal"] if (e.key == "exact_step" and p.name == "X")
                else vals["v_exact"] if (e.key in ("exact_deadbeat", "exact_step") and p.name == "v_prev")
                else vals[p.name] for p in e.inputs]
        f = e.function
        vm_ns[e.key] = median_ns(lambda f=f, args=args: f(*args), repeat if "exact" not in e.key else max(20, repeat // 10))
    ctl = AdaptiveController(model, vals["p_hat"], predictor="approx")
    X, Xg, Xn = vals["X"], vals["X_goal"], vals["X_next"]

    def py_step():
        ctl.p = vals["p_hat"]
        u = ctl.control(X, Xg)
        ctl.observe(X, u, Xn)

    vm_ns["controller_step"] = median_ns(py_step, repeat)
    if "exact_step" in c_ns:  # the 'exact' controller in Python: exact-map update, then exact deadbeat
        ctl_x = AdaptiveController(model, vals["p_hat"], predictor="exact", deadbeat="exact",
                                   exact_options={"looped": True})
        u0 = vals["u"]

        def py_exact_step():
            ctl_x.p = vals["p_hat"]
            ctl_x.observe(X, u0, Xg)
            ctl_x.control(Xg, Xg)

        vm_ns["exact_step"] = median_ns(py_exact_step, max(10, repeat // 30))
    print(f"{'function':<26}{'C ns/call':>12}{'Python ns/call':>16}{'ratio':>9}")
    for key, ns in c_ns.items():
        ref = vm_ns.get(key)
        ref_s = f"{ref:16.0f}{ref / ns:9.1f}" if ref else f"{'':16}{'':9}"
        print(f"{key:<26}{ns:12.0f}{ref_s}")
    print("  (Python for controller_step: AdaptiveController.control + observe, backend "
          f"{ctl.backend}; for exact_step the 'exact' AdaptiveController's observe + control; for the others "
          "the casadi.Function VM call)")
    if "exact_step" in c_ns:
        target = {"slip": 0.5, "tdslip": 1.0}.get(name)
        print(f"exact controller step (exact_step, C): {c_ns['exact_step'] / 1e6:.3f} ms per step"
              + (f" (target <= {target} ms)" if target else ""))

    # deadbeat time spread over random goals (ctypes, ~1 us overhead included)
    lib = link_shared(gen, [out / f"slipcas_{name}.pic.o", out / f"slipcas_{name}_casadi.pic.o"])
    native = NativeExport(gen, lib)
    if "exact_step" in c_ns:
        closed_loop_timing(model, native, runs=loop_runs, strides=loop_strides)
    fn, ptrs, ins, _ = native.raw("deadbeat")
    rng = np.random.default_rng(0)
    r_ = model.ranges
    times, ok = [], 0
    for _ in range(200):
        ins[0][:] = [rng.uniform(*r_["z"]), rng.uniform(*r_["ydot"])]
        ins[1][:] = [rng.uniform(*r_["z"]), rng.uniform(*r_["ydot"])]
        ins[2][:] = [rng.uniform(*r_["k"]), rng.uniform(*r_["d"])]
        best = None
        for _ in range(5):  # best of 5 per input: the machine may be shared
            t0 = time.perf_counter_ns()
            s = fn(*ptrs)
            dt = time.perf_counter_ns() - t0
            best = dt if best is None else min(best, dt)
        times.append(best)
        ok += s == 0
    q = np.percentile(times, [50, 90, 100])
    print(f"deadbeat over 200 random (X, X_goal, p) in Table ranges: {ok} reached; C time "
          f"median {q[0] / 1e3:.1f} us, p90 {q[1] / 1e3:.1f} us, max {q[2] / 1e3:.1f} us")


def closed_loop_timing(model, native: NativeExport, runs: int, strides: int, seed: int = 0) -> None:
    """The exported 'exact' controller in a closed loop, as on the robot, timed per call in C.

    Each seeded run draws a goal apex, a start apex and true ``k, d`` in the model's Table
    ranges and an initial estimate 0.8-1.2 times the truth. The first apex calls
    ``exact_deadbeat`` without a warm start (``v_prev`` NaN); every later apex calls
    ``exact_step`` (update from the last stride, then the exact deadbeat warm-started from the
    last stride's unknowns ``v``). The plant is the exact map with 16 RK8 steps per segment at
    the true parameters (not the controller's 8-step discretisation), in Python, untimed.
    Each C call is timed as the best of 3 calls on the same inputs (the work is deterministic;
    the best filters the shared machine's interruptions).
    """
    from slipcas.control.adaptive.update_law import default_bounds

    rng = np.random.default_rng(seed)
    r_ = model.ranges
    first, steps, sse = [], [], []
    n_fail = 0

    def timed(key, *inputs):
        best = None
        for _ in range(3):
            t0 = time.perf_counter_ns()
            outs, status = native.call(key, *inputs)
            dt = time.perf_counter_ns() - t0
            best = dt if best is None else min(best, dt)
        return outs, status, best

    for _ in range(runs):
        goal = np.array([rng.uniform(*r_["z"]), rng.uniform(*r_["ydot"])])
        X = np.array([rng.uniform(*r_["z"]), rng.uniform(*r_["ydot"])])
        p_true = np.array([rng.uniform(*r_["k"]), rng.uniform(*r_["d"])])
        p_hat = p_true * rng.uniform(0.8, 1.2, 2)
        bounds = default_bounds(p_hat)
        (u, v), status, dt = timed("exact_deadbeat", X, goal, p_hat, np.full(len(model.deadbeat_unknowns), np.nan))
        first.append(dt)
        for _ in range(strides):
            X_next = np.asarray(model.evaluate(X, u, p_true, steps=16).X_next, dtype=float)
            (u_new, p_hat, _ust, v), status, dt = timed("exact_step", X_next, goal, X, u, p_hat, bounds, v)
            steps.append(dt)
            n_fail += status != 0
            X, u = X_next, u_new
        sse.append(100 * np.linalg.norm(X - goal) / np.linalg.norm(goal))
    q = np.percentile(steps, [50, 90, 99, 100]) / 1e6
    print(f"closed loop in C, {runs} seeded runs x {strides} strides (plant: exact map, 16 steps, true p): "
          f"first apex (exact_deadbeat, no warm start) median {np.median(first) / 1e6:.3f} ms, "
          f"max {np.max(first) / 1e6:.3f} ms; exact_step median {q[0]:.3f} ms, p90 {q[1]:.3f} ms, "
          f"p99 {q[2]:.3f} ms, max {q[3]:.3f} ms; {n_fail} non-zero statuses; final SSE_a median "
          f"{np.median(sse):.2g} %, max {np.max(sse):.2g} %")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", choices=model_names() + ("both",), default="both")
    ap.add_argument("--no-exact", action="store_true", help="skip the exact map (its -O2 compile takes 30-60 s)")
    ap.add_argument("--min-time", type=float, default=0.2, help="seconds of C timing per function")
    ap.add_argument("--repeat", type=int, default=300, help="Python calls per function (median)")
    ap.add_argument("--loop-runs", type=int, default=10, help="seeded closed-loop runs of the exact controller in C")
    ap.add_argument("--loop-strides", type=int, default=30, help="strides per closed-loop run")
    ap.add_argument("--out", default=None, help="keep the generated folders here (default: a temp dir)")
    args = ap.parse_args()
    models = model_names() if args.model == "both" else (args.model,)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(args.out) if args.out else Path(tmp)
        for name in models:
            run_model(name, not args.no_exact, args.min_time, args.repeat, work, args.loop_runs, args.loop_strides)


if __name__ == "__main__":
    main()

"""Gait analysis (issue 14) against independent computations: fixed points by scipy
``fsolve`` on the scipy reference stride, multipliers by its central differences, the
viability kernel by a brute-force scipy grid (tests/viability_reference.py), and every
failure path with its message."""
from __future__ import annotations

import threading

import numpy as np
import pytest
from scipy.optimize import fsolve
from viability_reference import brute_force_cells, brute_force_kernel, vibly_slip_setting

import slipcas
from slipcas.analysis import (
    NoFixedPoint,
    NoViableCell,
    basin,
    continuation,
    deadbeat_multipliers,
    find_fixed_point,
    floquet,
    load_result,
    viability,
)
from slipcas.maps.reference import reference_stride

P_SLIP = np.array([1400.0, 9.0])
X_GOAL = np.array([1.5, 2.0])
#: the exact deadbeat control that makes X_GOAL periodic for P_SLIP (only a test-case generator:
#: the checks below solve the scipy reference, not the deadbeat)
U_PERIODIC = np.array([-0.05161723386, 0.9303484624, 1.0])


def ref_fixed_point(model, u, p, X0, solve=True):
    """scipy fsolve on the scipy reference stride (``solve=False``: at ``X0`` as it is, for
    the conservative SLIP's family of gaits, where fsolve's system is singular), multipliers
    by central differences."""
    f = lambda X: reference_stride(model, X, u, p).X_next - X  # noqa: E731
    X = fsolve(f, X0, xtol=1e-13) if solve else np.asarray(X0, dtype=float)
    J = np.zeros((2, 2))
    for j in range(2):
        h = 1e-5 * X[j]
        e = np.zeros(2)
        e[j] = h
        J[:, j] = (reference_stride(model, X + e, u, p).X_next - reference_stride(model, X - e, u, p).X_next) / (2 * h)
    lam = np.linalg.eigvals(J)
    return X, lam[np.argsort(-np.abs(lam))]


# ------------------------------------------------------------------ ReturnMap
def test_return_map_is_cached_and_steps_like_the_model(slip):
    r = slip.map("exact")
    assert slip.map() is r and slip.map("exact", steps=8, compiled=False) is r
    assert slip.map("approx") is not r
    u = [-0.15, 0.95, 1.0]
    np.testing.assert_array_equal(r.step(X_GOAL, u, P_SLIP), slip.step(X_GOAL, u, P_SLIP))
    assert r.function is slip.exact_map()


def test_return_map_jacobian_blocks_against_scipy_differences(slip):
    r = slip.map("exact")
    u = np.array([-0.15, 0.95, 1.0])
    out = r.jacobian_eval(X_GOAL, u, P_SLIP, ("X", "p"))
    assert set(out) == {"X_next", "J_X", "J_p", "status"} and out["status"] == 0
    f = r.jacobian(("p", "X"))  # order normalised to X, u, p
    assert f.name_out() == ["X_next", "J_X", "J_p", "valid", "status"]
    for key, arg, idx in (("J_X", "X", range(2)), ("J_p", "p", range(2))):
        J = np.zeros((2, 2))
        for j in idx:
            args = {"X": X_GOAL.copy(), "p": P_SLIP.copy()}
            h = 1e-5 * args[arg][j]
            lo, hi = {k: v.copy() for k, v in args.items()}, {k: v.copy() for k, v in args.items()}
            lo[arg][j] -= h
            hi[arg][j] += h
            J[:, j] = (reference_stride(slip, hi["X"], u, hi["p"]).X_next
                       - reference_stride(slip, lo["X"], u, lo["p"]).X_next) / (2 * h)
        np.testing.assert_allclose(out[key], J, rtol=2e-5, atol=1e-9 * np.abs(J).max())


def test_return_map_status_and_step_error(slip):
    r = slip.map("exact")
    Xn, status = r.try_step([0.5, 2.0], [-0.15, 0.95, 1.0], P_SLIP)  # apex below touchdown height
    assert status == slipcas.Status.APEX_BELOW_TOUCHDOWN
    with pytest.raises(slipcas.ApexBelowTouchdown, match="apex at or below the touchdown height"):
        r.step([0.5, 2.0], [-0.15, 0.95, 1.0], P_SLIP)


@pytest.mark.parametrize("call, message", [
    (lambda m: m.map("bogus"), "kind must be 'exact' or 'approx'"),
    (lambda m: m.map("exact", backend="gpu"), "backend must be 'vm' or 'c'"),
    (lambda m: m.map("exact", stepz=3), "unknown option"),
    (lambda m: m.map().jacobian(("q",)), "wrt must name inputs among"),
    (lambda m: m.map().jacobian(()), "at least one"),
    (lambda m: m.map().jacobian(("X", "X")), "twice"),
    (lambda m: m.map().batch(0), "n must be a positive integer"),
    (lambda m: m.map().batch(3, threads=0), "threads must be a positive integer"),
    (lambda m: m.map().batch(2)(np.zeros((2, 3)), np.zeros((3, 2)), np.zeros((2, 2))), r"X must have shape \(2, 2\)"),
    (lambda m: m.map().step([1.5, float("nan")], [-0.1, 1, 1], P_SLIP), r"X\[ydot\] must be finite"),
])
def test_return_map_bad_arguments(slip, call, message):
    with pytest.raises(slipcas.ArgumentError, match=message):
        call(slip)


def test_one_return_map_from_four_threads(slip):
    """Four threads at once on one compiled ReturnMap (the AAS map: compiles in about a
    second) and one VM ReturnMap get the single-threaded numbers."""
    rng = np.random.default_rng(3)
    cases = [(X_GOAL * rng.uniform(0.97, 1.03, 2), np.array([-0.12, 0.95, 1.0]) * [rng.uniform(0.9, 1.1), 1, 1],
              P_SLIP * rng.uniform(0.9, 1.1, 2)) for _ in range(12)]
    for rmap in (slip.map("approx", compiled=True), slip.map("exact")):
        single = [(rmap.step(*c), rmap.jacobian_eval(*c, wrt=("p",))["J_p"]) for c in cases]
        results: dict[int, list] = {}
        barrier = threading.Barrier(4)

        def work(k):
            barrier.wait()
            results[k] = [(rmap.step(*c), rmap.jacobian_eval(*c, wrt=("p",))["J_p"]) for c in cases] * 1

        threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        for k in range(4):
            for (a, Ja), (b, Jb) in zip(single, results[k]):
                np.testing.assert_array_equal(a, b)
                np.testing.assert_array_equal(Ja, Jb)


# ------------------------------------------------------------------ fixed points
def test_fixed_point_and_multipliers_against_fsolve_on_scipy(slip):
    fp = find_fixed_point(slip.map("exact"), U_PERIODIC, P_SLIP, X0=X_GOAL * [1.03, 0.97])
    X_ref, lam_ref = ref_fixed_point(slip, U_PERIODIC, P_SLIP, X_GOAL * [1.03, 0.97])
    assert np.max(np.abs(fp.X - X_ref)) < 1e-8
    assert np.max(np.abs(fp.multipliers - lam_ref)) < 1e-5
    assert fp.residual < 1e-10 and not fp.stable  # a real multiplier above 1 (about 1.19)
    assert fp.multipliers[0].real > 1


def test_conservative_slip_has_the_energy_multiplier_one(slip):
    p = [1400.0, 0.0]
    fp = find_fixed_point(slip.map("exact"), [-0.15, 1.0, 1.0], p, X0=X_GOAL, free="theta_td",
                          target={"z": 1.5, "ydot": 2.0})
    assert np.max(np.abs(fp.X - X_GOAL)) < 1e-10
    one = fp.multipliers[np.argmin(np.abs(fp.multipliers - 1))]
    assert abs(one - 1) < 1e-8
    assert np.max(np.abs(reference_stride(slip, fp.X, fp.u, p).X_next - fp.X)) < 1e-8  # periodic for scipy too
    X_ref, lam_ref = ref_fixed_point(slip, fp.u, p, fp.X, solve=False)
    assert np.max(np.abs(np.sort_complex(fp.multipliers) - np.sort_complex(lam_ref))) < 1e-5


def test_deadbeat_closed_loop_multipliers_vanish_at_the_goal(slip):
    from slipcas.control import Deadbeat

    db = Deadbeat(slip, map="approx")
    res = deadbeat_multipliers(db, X_GOAL, P_SLIP, plant=slip.map("approx"))
    assert res.spectral_radius < 1e-8 and res.stable and res.residual < 1e-10
    with pytest.raises(slipcas.ArgumentError, match="plant must be a map of the controller's model"):
        deadbeat_multipliers(db, X_GOAL, P_SLIP, plant=slipcas.Slip(m=2.0).map("approx"))
    with pytest.raises(slipcas.ArgumentError, match="plant must be a ReturnMap"):
        deadbeat_multipliers(db, X_GOAL, P_SLIP, plant=slip.approx_map())


def test_adaptive_closed_loop_multipliers_are_one_minus_the_gain(slip):
    """With the plant's own map as predictor, the estimate error contracts by (1 - K_e) per
    stride and the apex error is removed by the deadbeat: multipliers 1 - K_e (twice), 0, 0."""
    from slipcas.analysis import adaptive_multipliers
    from slipcas.control import AdaptiveController

    ctrl = AdaptiveController(slip, P_SLIP, predictor="approx", deadbeat="approx", gain=0.3, compiled=False)
    res = adaptive_multipliers(ctrl, X_GOAL, P_SLIP, plant=slip.map("approx"))
    np.testing.assert_allclose(np.sort(np.abs(res.multipliers)), [0, 0, 0.7, 0.7], atol=1e-8)
    assert res.J.shape == (4, 4) and res.stable


def test_floquet_equals_fixed_point_multipliers(slip):
    fp = find_fixed_point(slip.map("exact"), U_PERIODIC, P_SLIP, X0=X_GOAL)
    fl = floquet(slip.map("exact"), fp.X, U_PERIODIC, P_SLIP)
    np.testing.assert_allclose(fl.multipliers, fp.multipliers, rtol=1e-12)
    with pytest.raises(slipcas.ApexBelowTouchdown):
        floquet(slip.map("exact"), [0.5, 2.0], U_PERIODIC, P_SLIP)


def test_no_fixed_point_is_a_clear_error(slip):
    # touchdown far too steep for any seed: every stride falls or reverses
    with pytest.raises(NoFixedPoint, match=r"no fixed point of the slip exact map .*Newton did not converge"):
        find_fixed_point(slip.map("exact"), [-1.2, 1.0, 1.0], P_SLIP)
    assert issubclass(NoFixedPoint, slipcas.SlipcasError)


@pytest.mark.parametrize("kw, message", [
    (dict(free="rho_x", target={"z": 1.5}), "free must be one of"),
    (dict(target={"z": 1.5}), "target needs a free control"),
    (dict(free="theta_td"), "target must give the apex value"),
    (dict(free="theta_td", target={"h": 1.5}), "target must name 'z'"),
    (dict(free="theta_td", target={"z": -1.0}), "positive and finite"),
    (dict(X0=[1.5]), "X0 must have 2 entries"),
    (dict(X0=[-1.5, 2.0]), "apex height, m"),
])
def test_fixed_point_bad_arguments(slip, kw, message):
    with pytest.raises(slipcas.ArgumentError, match=message):
        find_fixed_point(slip.map("exact"), U_PERIODIC, P_SLIP, **kw)


def test_continuation_along_k_and_save_load(slip, tmp_path):
    res = continuation(slip.map("exact"), U_PERIODIC, P_SLIP, "k", [1400.0, 1420.0, 1440.0], X0=X_GOAL)
    assert res.found.all() and res.unit == "N/m"
    np.testing.assert_allclose(res.X[0], X_GOAL, atol=1e-9)
    back = load_result(res.save(tmp_path / "cont"))
    np.testing.assert_array_equal(back.multipliers, res.multipliers)
    assert back.parameter == "k"
    with pytest.raises(slipcas.ArgumentError, match="parameter must be one of"):
        continuation(slip.map("exact"), U_PERIODIC, P_SLIP, "mass", [1, 2])
    with pytest.raises(slipcas.ArgumentError, match="at least 2 finite"):
        continuation(slip.map("exact"), U_PERIODIC, P_SLIP, "k", [1400.0, float("nan")])


def test_flip_and_fold_flags_from_crossing_multipliers():
    from slipcas.analysis.continuation import _crossings

    assert _crossings(np.array([0.9, 0.1]), np.array([1.1, 0.1]), 1.0)
    assert _crossings(np.array([-0.9, 0.1]), np.array([-1.1, 0.1]), -1.0)
    assert not _crossings(np.array([0.5 + 0.5j, 0.5 - 0.5j]), np.array([0.6 + 0.5j, 0.6 - 0.5j]), 1.0)
    assert not _crossings(np.array([1.2, 0.5]), np.array([1.3, 0.4]), 1.0)  # one above, one below: no change
    assert not _crossings(np.array([1.2, 0.5]), np.array([1.3, 0.4]), -1.0)


# ------------------------------------------------------------------ viability
@pytest.fixture(scope="module")
def vibly_model():
    S = vibly_slip_setting()
    return slipcas.Slip(m=S["m"], rho0=S["rho0"], g=S["g"]), S


def test_small_viability_grid_equals_scipy_brute_force(vibly_model):
    model, S = vibly_model
    z = S["z_grid"][::15]  # 12 states, 11 actions
    th = S["theta_grid"][::16]
    res = viability(model, z, th, [S["k"], 0.0], S["energy"], compiled=False, progress=False)
    zn = brute_force_cells(model, z, th, S["k"], S["energy"])
    viable_ref, kernel_ref = brute_force_kernel(z, zn)
    np.testing.assert_array_equal(np.isnan(zn), res.failed)
    np.testing.assert_allclose(res.z_next[~res.failed], zn[~res.failed], atol=1e-7)
    assert np.mean(res.viable == viable_ref) >= 0.995
    np.testing.assert_array_equal(res.kernel, kernel_ref)
    assert res.kernel.any() and not res.kernel.all()


@pytest.mark.slow
def test_vibly_viability_kernel_equals_scipy_brute_force(vibly_model):
    """The full vibly grid (180 x 161 cells), compiled batched map against scipy cell by cell
    (about 1 minute)."""
    model, S = vibly_model
    res = viability(model, S["z_grid"], S["theta_grid"], [S["k"], 0.0], S["energy"], progress=False)
    zn = brute_force_cells(model, S["z_grid"], S["theta_grid"], S["k"], S["energy"])
    viable_ref, kernel_ref = brute_force_kernel(S["z_grid"], zn)
    assert np.mean(res.viable == viable_ref) >= 0.995
    assert np.mean(res.kernel == kernel_ref) >= 0.995


def test_grid_with_no_viable_cell(vibly_model, tmp_path):
    model, S = vibly_model
    z = np.linspace(0.3, 0.5, 3)  # below the touchdown height rho0*cos(theta) of every angle here
    th = np.linspace(-0.3, -0.1, 3)
    res = viability(model, z, th, [S["k"], 0.0], 2000.0, compiled=False, progress=False)
    assert res.failed.all() and not res.kernel.any()
    back = load_result(res.save(tmp_path / "v.npz"))
    np.testing.assert_array_equal(back.failed, res.failed)
    with pytest.raises(NoViableCell, match=r"no viable cell on the 3 x 3 grid"):
        viability(model, z, th, [S["k"], 0.0], 2000.0, compiled=False, progress=False, require=True)


@pytest.mark.parametrize("kw, message", [
    (dict(z_grid=[1.0, 0.9]), "z_grid must be strictly increasing"),
    (dict(z_grid=[1.0]), "at least 2 values"),
    (dict(z_grid=[-1.0, 1.0]), "positive apex heights"),
    (dict(action_grid=[0.0, float("nan")]), "action_grid must be finite"),
    (dict(action_grid=[-2.0, 0.0]), r"\(-pi/2, pi/2\)"),
    (dict(energy=float("inf")), "energy must be positive and finite"),
    (dict(energy=0.0), "energy must be positive and finite"),
    (dict(p=[-1.0, 0.0]), r"p\[k\] \(spring, N/m\) must be positive"),
    (dict(chunk=0), "chunk must be a positive integer"),
])
def test_viability_bad_arguments(vibly_model, kw, message):
    model, S = vibly_model
    args = dict(z_grid=[1.0, 1.2], action_grid=[-0.3, -0.2], p=[8200.0, 0.0], energy=1877.0)
    args.update(kw)
    with pytest.raises(slipcas.ArgumentError, match=message):
        viability(model, args.pop("z_grid"), args.pop("action_grid"), args.pop("p"), args.pop("energy"),
                  compiled=False, progress=False, **args)


# ------------------------------------------------------------------ basins and files
def test_deadbeat_basin_small_grid(slip, tmp_path):
    from slipcas.control import Deadbeat

    db = Deadbeat(slip, map="approx")
    res = basin(db, X_GOAL, P_SLIP, [1.45, 1.55], [1.9, 2.1], plant=slip.map("approx"), strides=3,
                progress=False)
    assert res.converged.all() and (res.strides_to_converge == 1).all()  # deadbeat on its own map
    back = load_result(res.save(tmp_path / "b.npz"))
    np.testing.assert_array_equal(back.converged, res.converged)
    with pytest.raises(slipcas.ArgumentError, match="controller must be a Deadbeat or an AdaptiveController"):
        basin(object(), X_GOAL, P_SLIP, [1.5], [2.0])
    with pytest.raises(slipcas.ArgumentError, match="strides must be a positive integer"):
        basin(db, X_GOAL, P_SLIP, [1.5], [2.0], strides=0)


def test_adaptive_parameter_basin_small_grid(slip, tmp_path):
    from slipcas.analysis import parameter_basin
    from slipcas.control import AdaptiveController

    ctrl = AdaptiveController(slip, P_SLIP, predictor="approx", deadbeat="approx", compiled=False)
    res = parameter_basin(ctrl, X_GOAL * [1.02, 0.97], X_GOAL, P_SLIP, [0.8, 1.0], [1.0, 2.0],
                          plant=slip.map("approx"), strides=12, tol=1e-3, progress=False)
    assert res.converged.all()
    assert res.strides_to_converge[1, 0] == 1  # no estimate error: the deadbeat's one stride
    assert (res.strides_to_converge[0] > 1).all()  # a 20 % stiffness error takes adaptation
    np.testing.assert_allclose(ctrl.p, P_SLIP)  # the controller's estimate is restored
    back = load_result(res.save(tmp_path / "pb"))
    np.testing.assert_array_equal(back.strides_to_converge, res.strides_to_converge)
    with pytest.raises(slipcas.ArgumentError, match="k_ratios must be positive finite values"):
        parameter_basin(ctrl, X_GOAL, X_GOAL, P_SLIP, [0.0, 1.0], [1.0])


def test_load_result_failures(tmp_path):
    with pytest.raises(slipcas.ArgumentError, match="no result file"):
        load_result(tmp_path / "missing.npz")
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(slipcas.ArgumentError, match="is not a saved analysis result"):
        load_result(bad)
    other = tmp_path / "other.npz"
    np.savez(other, a=np.zeros(2))
    with pytest.raises(slipcas.ArgumentError, match="no metadata"):
        load_result(other)


def test_results_plot_with_units(slip, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    res = continuation(slip.map("exact"), U_PERIODIC, P_SLIP, "k", [1400.0, 1450.0], X0=X_GOAL)
    axes = res.plot().axes  # no target: a new figure (issue 28 item 7: the same on every result)
    assert "N/m" in axes[0].get_xlabel() and "dimensionless" in axes[1].get_ylabel()
    levels = [ln for ln in axes[1].get_lines() if "stability boundary" in str(ln.get_label())]
    assert levels and levels[0].get_ydata()[0] == 1.0  # the unit level marked


# ------------------------------------------------------------------ command line
def test_cli_fixed_point_writes_a_reloadable_result_and_figure(tmp_path, capsys):
    from slipcas.cli import main

    png, out = tmp_path / "fp.png", tmp_path / "res"
    code = main(["analyze", "fixed-point", "--u", *map(str, U_PERIODIC), "--p", "1400", "9", "--X0", "1.5", "2",
                 "--plot", str(png), "--out", str(out), "--quiet"])
    assert code == 0, capsys.readouterr().err
    assert "multipliers" in capsys.readouterr().out and png.stat().st_size > 0
    fp = load_result(out / "fixed_point.npz")
    np.testing.assert_allclose(fp.X, X_GOAL, atol=1e-9)


def test_cli_no_fixed_point_exits_1_with_one_line(capsys):
    from slipcas.cli import main

    code = main(["analyze", "fixed-point", "--u", "-1.2", "1", "1", "--p", "1400", "9", "--quiet"])
    err = capsys.readouterr().err
    assert code == 1 and "NoFixedPoint" in err and len(err.strip().splitlines()) == 1


def test_compiled_jacobian_eval_returns_its_own_arrays(slip):
    """``jacobian_eval`` with ``compiled=True`` reads the compiled code's reused output buffers
    (``NativeFunction.raw``): what it returns must be copies, unchanged by the next call,
    and equal to the VM's numbers."""
    c_map, vm_map = slip.map("approx", compiled=True), slip.map("approx")
    u = np.array([-0.12, 0.95, 1.0])
    first = c_map.jacobian_eval(X_GOAL, u, P_SLIP, ("X", "p"))
    kept = {k: np.copy(v) for k, v in first.items()}
    c_map.jacobian_eval(X_GOAL * 1.02, u, P_SLIP * 1.1, ("X", "p"))
    for k, v in kept.items():
        np.testing.assert_array_equal(first[k], v, err_msg=k)
    ref = vm_map.jacobian_eval(X_GOAL, u, P_SLIP, ("X", "p"))
    assert first["J_p"].shape == (2, 2) and first["X_next"].shape == (2,) and first["status"] == 0
    for k in ("X_next", "J_X", "J_p"):
        np.testing.assert_allclose(first[k], ref[k], rtol=1e-13, atol=1e-15, err_msg=k)


def test_map_backend_spelling_is_deprecated_and_the_same_map(slip):
    """``model.map(backend=)`` is the former spelling of ``compiled=``: it warns, naming
    the replacement, and returns the same cached map."""
    with pytest.warns(DeprecationWarning, match="use compiled=True"):
        old = slip.map("approx", backend="c")
    assert old is slip.map("approx", compiled=True) and old.compiled is True
    with pytest.raises(slipcas.ArgumentError, match="backend must be 'vm' or 'c'"):
        slip.map("approx", backend="gpu")

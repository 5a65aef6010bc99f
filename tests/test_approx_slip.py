"""The SLIP approximate analytic map (thesis 2.2.1) against the exact map / reference."""
from __future__ import annotations

import numpy as np
import pytest

import slipcas
from slipcas.maps.approx.common import normalize_options
from slipcas.maps.approx.slip import slip_liftoff_times
from slipcas.maps.reference import reference_stride

X0, U0, P0 = [1.5, 2.0], [-0.15, 0.95, 1.0], [1400.0, 9.0]


@pytest.fixture(scope="module")
def model():
    return slipcas.Slip()


def _next(f, X, u, p):
    return np.asarray(f(X, u, p)[0]).ravel()


def test_signature_matches_exact_map(model):
    fa, fe = model.approx_map(), model.exact_map()
    assert fa.name() == "slip_approx_map"
    assert fa.name_in() == fe.name_in() == ["X", "u", "p"]
    assert fa.name_out() == fe.name_out()
    for i in range(fe.n_out()):
        assert fa.size_out(i) == fe.size_out(i)
    for i in range(fe.n_in()):
        assert fa.size_in(i) == fe.size_in(i)


def test_closed_form_sx_exportable(model, tmp_path, monkeypatch):
    f = model.approx_map()
    assert f.is_a("SXFunction")  # no integrator, no rootfinder: pure closed-form SX
    monkeypatch.chdir(tmp_path)
    f.generate("approx_slip_test.c")
    assert "slip_approx_map" in (tmp_path / "approx_slip_test.c").read_text()


def test_close_to_reference_on_a_typical_stride(model):
    ref = reference_stride(model, X0, U0, P0)
    out = model.evaluate(X0, U0, P0, kind="approx")
    assert out.status == 0
    assert abs(out.X_next[0] - ref.X_next[0]) / ref.X_next[0] < 0.01
    assert abs(out.X_next[1] - ref.X_next[1]) / ref.X_next[1] < 0.15
    assert abs(out.t_b - ref.t_b) / ref.t_b < 0.01
    assert abs(out.t_lo - ref.t_lo) / ref.t_lo < 0.01
    assert abs(out.x_lo[4] - ref.E_damp) / ref.E_damp < 0.05  # damping loss (3.12)
    assert out.x_lo[5] == 0.0
    # improved variant is much closer in ydot
    better = model.evaluate(X0, U0, P0, kind="approx", variant="gravity_end").X_next
    assert abs(better[1] - ref.X_next[1]) < 0.3 * abs(out.X_next[1] - ref.X_next[1])


@pytest.mark.parametrize("variant", ["thesis", "gravity_end"])
def test_error_falls_as_assumptions_become_exact(model, variant):
    """k grows (compression -> 0, stance -> 0) and theta_td -> 0 together."""
    fa, fe = model.approx_map(variant=variant), model.exact_map()
    X = [1.3, 2.0]
    errs = []
    for s in (1, 16, 256):
        u, p = [-0.2 / np.sqrt(s), 1.0, 1.0], [1000.0 * s, 5.0]
        e, a = _next(fe, X, u, p), _next(fa, X, u, p)
        errs.append(np.max(np.abs(a - e) / e))
    assert errs[0] > errs[1] > errs[2]
    assert errs[0] / errs[2] >= 10


def test_phi_branch_with_negative_A(model):
    """rho_td below the oscillator centre makes A < 0: arctan(-B/A) would be a branch
    off; the atan2 form must agree with the exact map."""
    X, u, p = [1.5, 1.8], [-0.12, 0.88, 1.0], [2000.0, 5.0]
    kappa = p[0] * model.rho0 / (model.m * model.g)
    fe = model.exact_map()(X=X, u=u, p=p)
    assert float(fe["valid"]) == 1
    assert u[1] / model.rho0 < (kappa - 1) / kappa  # A < 0 even before the p**2 terms
    fa = model.approx_map()(X=X, u=u, p=p)
    assert float(fa["valid"]) == 1
    assert abs(float(fa["t_b"]) - float(fe["t_b"])) / float(fe["t_b"]) < 0.02
    assert abs(float(fa["t_lo"]) - float(fe["t_lo"])) / float(fe["t_lo"]) < 0.02
    a, e = np.asarray(fa["X_next"]).ravel(), np.asarray(fe["X_next"]).ravel()
    assert abs(a[0] - e[0]) / e[0] < 0.01


@pytest.mark.parametrize("rho_td", [1.0, 0.95])
def test_liftoff_conditions_coincide_without_damping(model, rho_td):
    """d = 0 and rho_lo = rho0: force (2.36) and length (2.37) liftoff are the same
    instant, at rho = rho0."""
    f = slip_liftoff_times(model, **normalize_options(model, {}))
    t1, t2, r1, r2 = (float(v) for v in f([1.4, 1.8], [-0.15, rho_td, model.rho0], [1400.0, 0.0]))
    assert t1 == pytest.approx(t2, rel=1e-12, abs=1e-15)
    assert r1 == pytest.approx(model.rho0, rel=1e-12)
    assert r2 == pytest.approx(model.rho0, rel=1e-12)
    # with damping the force condition comes first, before the rest length
    t1, t2, r1, _ = (float(v) for v in f([1.4, 1.8], [-0.15, rho_td, model.rho0], [1400.0, 9.0]))
    assert t1 < t2 and r1 < model.rho0


def test_length_liftoff_wins_with_short_latch(model):
    X, u, p = [1.4, 1.8], [-0.15, 1.0, 0.95], [1400.0, 9.0]
    f = slip_liftoff_times(model, **normalize_options(model, {}))
    t1, t2, _, _ = (float(v) for v in f(X, u, p))
    assert t2 < t1
    out = model.evaluate(X, u, p, kind="approx")
    assert out.t_lo == pytest.approx(t2, rel=1e-12)
    ref = reference_stride(model, X, u, p)
    assert abs(out.t_lo - ref.t_lo) / ref.t_lo < 0.05  # gamma = 2 freezes too late
    # the Newton-corrected liftoff removes the frozen-exponential error
    newton = model.evaluate(X, u, p, kind="approx", variant="newton")
    assert abs(newton.t_lo - ref.t_lo) / ref.t_lo < 0.005
    assert newton.x_lo[2] == pytest.approx(u[2], rel=1e-6)  # 2 Newton steps


def test_outside_domain_latch_just_above_bottom(model):
    """rho_lo between the true bottom and the frozen-exponential bottom: the length
    condition's arccos argument is below -1, outside the approximation."""
    X, u, p = [1.4, 1.8], [-0.15, 1.0, 0.93], [1400.0, 9.0]
    assert float(model.exact_map()(X=X, u=u, p=p)["valid"]) == 1
    assert int(model.approx_map()(X=X, u=u, p=p)["status"]) == slipcas.Status.OUTSIDE_APPROXIMATION


@pytest.mark.parametrize("variant", ["thesis", "gravity_end", "newton"])
def test_ad_jacobian_matches_central_differences(model, variant):
    f = model.approx_map(variant=variant)
    jac = f.factory("j", ["X", "u", "p"], ["jac:X_next:X", "jac:X_next:u", "jac:X_next:p"])
    args = [np.array(X0), np.array(U0), np.array(P0)]
    J = [np.asarray(j) for j in jac(*args)]
    for a, Ja in enumerate(J):
        for i in range(args[a].size):
            h = 1e-5 * max(1.0, abs(args[a][i]))
            plus = [x.copy() for x in args]
            minus = [x.copy() for x in args]
            plus[a][i] += h
            minus[a][i] -= h
            fd = (_next(f, *plus) - _next(f, *minus)) / (2 * h)
            scale = max(1.0, np.max(np.abs(Ja[:, i])))
            assert np.max(np.abs(fd - Ja[:, i])) < 1e-7 * scale, (a, i, fd, Ja[:, i])


def test_outside_domain_overdamped(model):
    X, u, p = [1.5, 2.0], [-0.15, 1.0, 1.0], [900.0, 200.0]  # xi > 1
    res = model.approx_map()(X=X, u=u, p=p)
    assert float(res["valid"]) == 0
    assert int(res["status"]) == slipcas.Status.OUTSIDE_APPROXIMATION
    with pytest.raises(slipcas.OutsideApproximation):
        model.step(X, u, p, approx=True)


def test_outside_domain_no_real_liftoff_root(model):
    """Vertical hop with a tiny drop and damping: the frozen-exponential force and
    length conditions have arccos arguments above 1 (no liftoff in the AAS; the exact
    hopper does not lift off either, it settles on its spring)."""
    X, u, p = [1.0005, 0.0], [0.0, 1.0, 1.0], [1400.0, 9.0]
    # the leg stops extending before its force vanishes (the scipy reference agrees)
    assert int(model.exact_map()(X=X, u=u, p=p)["status"]) == slipcas.Status.OVERDAMPED
    res = model.approx_map()(X=X, u=u, p=p)
    assert int(res["status"]) == slipcas.Status.OUTSIDE_APPROXIMATION
    with pytest.raises(slipcas.OutsideApproximation):
        model.step(X, u, p, approx=True)


def test_apex_below_touchdown_and_invalid_arguments(model):
    f = model.approx_map()
    res = f(X=[0.9, 2.0], u=[-0.15, 1.0, 1.0], p=P0)
    assert int(res["status"]) == slipcas.Status.APEX_BELOW_TOUCHDOWN and float(res["valid"]) == 0
    with pytest.raises(slipcas.ApexBelowTouchdown):
        model.step([0.9, 2.0], [-0.15, 1.0, 1.0], P0, approx=True)
    assert int(f(X=X0, u=U0, p=[-5.0, 9.0])["status"]) == slipcas.Status.INVALID_ARGUMENT
    assert int(f(X=X0, u=[-0.15, 1.2, 1.0], p=P0)["status"]) == slipcas.Status.INVALID_ARGUMENT
    with pytest.raises(ValueError, match="k"):
        model.step(X0, U0, [-5.0, 9.0], approx=True)


def test_no_liftoff_when_latch_below_bottom(model):
    X, u, p = [1.5, 2.0], [-0.15, 1.0, 0.85], [900.0, 9.0]
    assert int(model.exact_map()(X=X, u=u, p=p)["status"]) == slipcas.Status.NO_LIFTOFF
    assert int(model.approx_map()(X=X, u=u, p=p)["status"]) == slipcas.Status.NO_LIFTOFF


def test_no_nan_outputs_in_domain(model):
    out = model.approx_map()(X=X0, u=U0, p=[1400.0, 0.0])  # d = 0: series branches
    for name in ("X_next", "x_b", "x_lo"):
        assert np.all(np.isfinite(np.asarray(out[name])))
    assert float(out["valid"]) == 1


@pytest.mark.slow
def test_improved_variant_beats_thesis_over_table_3_1():
    from slipcas.cli.accuracy import run

    errs = run("slip", 300, ["thesis", "gravity_end"], None, progress=False)
    assert np.nanmedian(errs["gravity_end"]["ydot"]) < 0.5 * np.nanmedian(errs["thesis"]["ydot"])

"""The TD-SLIP approximate analytic map (thesis 2.2.2) against the exact map / reference."""
from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import quad

import slipcas
from slipcas.maps.approx.tdslip import ramp_impulse, ramp_impulse_average
from slipcas.maps.reference import reference_stride

X0, U0, P0 = [0.3, 1.5], [-0.3, 3.0, 0.09], [4800.0, 9.0]


@pytest.fixture(scope="module")
def model():
    return slipcas.TdSlip()


def _next(f, X, u, p):
    return np.asarray(f(X, u, p)[0]).ravel()


def test_signature_matches_exact_map(model):
    fa, fe = model.approx_map(), model.exact_map()
    assert fa.name() == "tdslip_approx_map"
    assert fa.is_a("SXFunction")
    assert fa.name_in() == fe.name_in() and fa.name_out() == fe.name_out()
    assert [fa.size_out(i) for i in range(fa.n_out())] == [fe.size_out(i) for i in range(fe.n_out())]


def test_close_to_reference_on_a_typical_stride(model):
    ref = reference_stride(model, X0, U0, P0)
    out = model.evaluate(X0, U0, P0, kind="approx")
    assert out.status == 0
    rel = np.abs(out.X_next - ref.X_next) / ref.X_next
    assert rel[0] < 0.01 and rel[1] < 0.06
    assert abs(out.t_lo - ref.t_lo) / ref.t_lo < 0.02
    assert abs(out.x_lo[4] - ref.E_damp) / ref.E_damp < 0.05  # (3.20)
    assert abs(out.x_lo[5] - ref.W_hip) / ref.W_hip < 0.05  # predicted hip work


@pytest.mark.parametrize("T", [0.05, 0.09, 0.13])
def test_ramp_impulse_average_matches_quadrature(T):
    tau0, t_f = 3.0, 0.09

    def impulse(t):
        return quad(lambda s: tau0 * (1 - s / t_f) if s <= t_f else 0.0, 0, t, points=[t_f])[0]

    avg = quad(impulse, 0, T, points=[t_f])[0] / T
    assert float(ramp_impulse_average(tau0, t_f, T)) == pytest.approx(avg, rel=1e-10)
    assert float(ramp_impulse(tau0, t_f, T)) == pytest.approx(impulse(T), rel=1e-10)
    if T == t_f:  # the thesis' (2.43)
        assert float(ramp_impulse_average(tau0, t_f, T)) == pytest.approx(tau0 * T / 3, rel=1e-14)
        assert float(ramp_impulse_average(tau0, t_f, T, "thesis")) == pytest.approx(tau0 * T / 3)


def test_iterations_converge(model):
    """More momentum updates change the prediction less and less (fixed point)."""
    outs = [_next(model.approx_map(iterations=n), X0, U0, P0) for n in (1, 2, 3, 6)]
    d = [np.max(np.abs(outs[i + 1] - outs[i])) for i in range(3)]
    assert d[1] < d[0] and d[2] < 1e-3 * np.max(np.abs(outs[-1]))
    unforced = _next(model.approx_map(iterations=0), X0, U0, P0)
    assert np.max(np.abs(unforced - outs[-1])) > 10 * d[2]  # the torque matters


@pytest.mark.parametrize("variant", ["thesis", "end", "gravity_end"])
def test_error_falls_as_assumptions_become_exact(model, variant):
    fa, fe = model.approx_map(variant=variant), model.exact_map()
    X = [0.27, 1.5]
    errs = []
    for s in (1, 16, 256):
        u, p = [-0.35 / np.sqrt(s), 2.0, 0.09 / np.sqrt(s)], [4800.0 * s, 5.0]
        e, a = _next(fe, X, u, p), _next(fa, X, u, p)
        errs.append(np.max(np.abs(a - e) / e))
    assert errs[0] > errs[2] and errs[0] / errs[2] >= 10


@pytest.mark.parametrize("variant", ["thesis", "gravity_end"])
def test_ad_jacobian_matches_central_differences(model, variant):
    f = model.approx_map(variant=variant)
    jac = f.factory("j", ["X", "u", "p"], ["jac:X_next:X", "jac:X_next:u", "jac:X_next:p"])
    args = [np.array(X0), np.array(U0), np.array(P0)]
    J = [np.asarray(j) for j in jac(*args)]
    for a, Ja in enumerate(J):
        for i in range(args[a].size):
            h = 1e-5 * max(abs(args[a][i]), 0.01 if a < 2 else 1.0)
            plus = [x.copy() for x in args]
            minus = [x.copy() for x in args]
            plus[a][i] += h
            minus[a][i] -= h
            fd = (_next(f, *plus) - _next(f, *minus)) / (2 * h)
            scale = max(1.0, np.max(np.abs(Ja[:, i])))
            assert np.max(np.abs(fd - Ja[:, i])) < 1e-7 * scale, (a, i, fd, Ja[:, i])


def test_outside_domain_and_failures(model):
    f = model.approx_map()
    res = f(X=X0, u=U0, p=[4800.0, 600.0])  # xi > 1
    assert int(res["status"]) == slipcas.Status.OUTSIDE_APPROXIMATION and float(res["valid"]) == 0
    with pytest.raises(slipcas.OutsideApproximation):
        model.step(X0, U0, [4800.0, 600.0], approx=True)
    res = f(X=[0.2, 1.5], u=U0, p=P0)
    assert int(res["status"]) == slipcas.Status.APEX_BELOW_TOUCHDOWN
    with pytest.raises(slipcas.ApexBelowTouchdown):
        model.step([0.2, 1.5], U0, P0, approx=True)
    assert int(f(X=X0, u=[-0.3, 3.0, -0.1], p=P0)["status"]) == slipcas.Status.INVALID_ARGUMENT
    with pytest.raises(ValueError, match="t_f"):
        model.step(X0, [-0.3, 3.0, -0.1], P0, approx=True)


def test_no_next_apex(model):
    X, u, p = [0.2255, 0.2], [-0.02, 0.0, 0.09], [4800.0, 15.0]
    fe = model.exact_map()(X=X, u=u, p=p)
    fa = model.approx_map()(X=X, u=u, p=p)
    assert float(fe["valid"]) == 0 and float(fa["valid"]) == 0
    assert int(fa["status"]) in (slipcas.Status.NO_NEXT_APEX, slipcas.Status.OUTSIDE_APPROXIMATION)

"""identify(): recovery of known k, d, m from synthetic logs; agreement with scipy least_squares."""
import math

import numpy as np
import pytest
from scipy.optimize import least_squares

from slipcas.identification import IdentificationResult, identify, synthesize_hop_log
from slipcas.identification.fit import build_problem
from slipcas.identification.log_io import HopLog

RHO0 = 0.225
SETS = {  # name: (k N/m, d N s/m, m kg, m_leg kg)
    "table42": (2350.0, 6.09, 2.58, 0.3),
    "stiff_heavy": (4800.0, 10.0, 4.0, 0.5),
    "soft_light": (1500.0, 3.0, 1.8, 0.25),
}


def make_logs(k, d, m, m_leg, n_logs=6, seed=0, **kw):
    """In-memory logs with the default measurement chain (encoder quantisation + noise)."""
    logs = []
    for i in range(n_logs):
        s = synthesize_hop_log(k=k, d=d, m=m, m_leg=m_leg, apex0=0.35 + 0.02 * i,
                               seed=seed * 100 + i, **kw)
        logs.append(HopLog(path=f"synthetic-{seed}-{i}", t=s.t, z=s.z,
                           rows=np.arange(s.t.size) + 2))
    return logs


@pytest.fixture(scope="module", params=list(SETS))
def case(request):
    k, d, m, m_leg = SETS[request.param]
    logs = make_logs(k, d, m, m_leg, seed=7)
    return request.param, np.array([k, d, m]), m_leg, logs


def test_recovery_with_bottom(case):
    name, truth, m_leg, logs = case
    res = identify(logs, rho0=RHO0, m_leg=m_leg, use_bottom=True)
    assert res.n_strides >= 20
    assert res.solver["success"] and res.solver["all_strides_valid"]
    err = np.abs(res.theta - truth) / truth
    assert np.all(err < 0.02), (name, err)
    lo, hi = res.ci95.T
    assert np.all((lo <= truth) & (truth <= hi)), (name, res.ci95, truth)
    assert all(v == "identified" for v in res.identifiable.values())
    # ratios are consistent and well determined
    assert res.ratios["k/m"][0] == pytest.approx(truth[0] / truth[2], rel=0.01)


def test_apex_only_leaves_mass_poorly_determined(case):
    name, truth, m_leg, logs = case
    with_b = identify(logs, rho0=RHO0, m_leg=m_leg, use_bottom=True)
    apex = identify(logs, rho0=RHO0, m_leg=m_leg, use_bottom=False)
    rel_b = with_b.stderr / with_b.theta
    rel_a = apex.stderr / apex.theta
    width_b = np.diff(with_b.ci95, axis=1).ravel()
    width_a = np.diff(apex.ci95, axis=1).ravel()
    # m uncertain by several percent from apex heights alone (>= 2.5 %: the apexes from
    # parabolas of known curvature g, issue 11, are more precise than free-curvature ones)
    assert rel_a[2] > 0.025
    assert rel_b[2] < rel_a[2] / 3  # the bottom states pin it down
    assert np.all(width_a > 4 * width_b)  # every interval several times wider
    assert "m" in apex.verdict and apex.identifiable["m"] != "identified"


def test_nlp_optimum_equals_least_squares_trf(case):
    name, truth, m_leg, logs = case
    for use_bottom in (True, False):
        prob = build_problem(logs, RHO0, m_leg, use_bottom=use_bottom)
        x0 = prob.initial_guess()
        nlp = prob.solve(x0)
        ls = least_squares(prob.residuals, x0, jac=prob.jacobian, method="trf",
                           x_scale="jac", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=500)
        np.testing.assert_allclose(nlp["x"], ls.x, rtol=1e-6)


def test_trajectory_fit_equals_least_squares_and_recovers():
    k, d, m, m_leg = SETS["table42"]
    logs = make_logs(k, d, m, m_leg, n_logs=4, seed=3)
    prob = build_problem(logs, RHO0, m_leg, fit="trajectory")
    x0 = np.log([2300.0 / 2.5, 6.3 / 2.5, 2.5 / m_leg])  # phi = log(k/m, d/m, m/m_leg)
    nlp = prob.solve(x0)
    ls = least_squares(prob.residuals, x0, jac=prob.jacobian, method="trf", x_scale="jac",
                       xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=500)
    np.testing.assert_allclose(nlp["x"], ls.x, rtol=1e-6)
    res = identify(logs, rho0=RHO0, m_leg=m_leg, fit="trajectory")
    assert np.all(np.abs(res.theta - [k, d, m]) / np.array([k, d, m]) < 0.02)
    lo, hi = res.ci95.T
    assert np.all((lo <= [k, d, m]) & ([k, d, m] <= hi))


def test_jacobian_matches_finite_differences():
    k, d, m, m_leg = SETS["table42"]
    prob = build_problem(make_logs(k, d, m, m_leg, n_logs=2, seed=1), RHO0, m_leg)
    x = np.log([k / m, d / m, m / m_leg])
    J = prob.jacobian(x)
    for i in range(3):
        e = np.zeros(3)
        e[i] = 1e-6
        fd = (prob.residuals(x + e) - prob.residuals(x - e)) / (2 * e[i])
        np.testing.assert_allclose(J[:, i], fd, rtol=1e-4, atol=1e-10)


def test_covariance_is_gauss_newton():
    """The covariance of k, d, m equals s^2 (J^T J)^-1 with J = d r / d(k, d, m) taken by
    finite differences in the physical parameters (the log-reparametrisation is exact to
    first order, so the Gauss-Newton covariance must not depend on it)."""
    k, d, m, m_leg = SETS["table42"]
    logs = make_logs(k, d, m, m_leg, n_logs=3, seed=2)
    res = identify(logs, rho0=RHO0, m_leg=m_leg)
    prob = build_problem(logs, RHO0, m_leg)
    prob.weights[:] = res.solver["weights_apex_bottom"]

    def r_nat(th):
        return prob.residuals(np.log([th[0] / th[2], th[1] / th[2], th[2] / m_leg]))

    th = res.theta
    J = np.empty((prob.n_residuals, 3))
    for i in range(3):
        e = np.zeros(3)
        e[i] = 1e-6 * th[i]
        J[:, i] = (r_nat(th + e) - r_nat(th - e)) / (2 * e[i])
    r = r_nat(th)
    s2 = r @ r / (r.size - 3)
    cov = s2 * np.linalg.inv(J.T @ J)
    np.testing.assert_allclose(res.cov, cov, rtol=1e-4)
    np.testing.assert_allclose(res.stderr, np.sqrt(np.diag(cov)), rtol=1e-4)
    np.testing.assert_allclose(np.diag(res.corr), 1.0)


def test_no_leg_mass_gives_ratios_only():
    k, d, m = 2350.0, 6.09, 2.58
    logs = make_logs(k, d, m, 0.0, n_logs=3, seed=4)
    res = identify(logs, rho0=RHO0, m_leg=0.0)
    assert math.isnan(res.k) and math.isnan(res.d) and math.isnan(res.m)
    assert np.all(np.isnan(res.stderr))
    assert "not separately identifiable" in res.verdict and "k/m" in res.verdict
    assert res.ratios["k/m"][0] == pytest.approx(k / m, rel=0.01)
    assert res.ratios["d/m"][0] == pytest.approx(d / m, rel=0.03)
    assert "not identifiable" in res.summary()
    # with the mass given, k and d are identifiable
    res_m = identify(logs, rho0=RHO0, m_leg=0.0, m=m)
    assert res_m.k == pytest.approx(k, rel=0.02) and res_m.d == pytest.approx(d, rel=0.03)
    assert res_m.identifiable["m"] == "given" and res_m.stderr[2] == 0


@pytest.mark.slow  # kept out of the fast suite's 3 minutes; python -m pytest -m slow runs it
def test_force_liftoff_model():
    k, d, m, m_leg = SETS["table42"]
    logs = make_logs(k, d, m, m_leg, n_logs=5, seed=5, liftoff="force")
    res = identify(logs, rho0=RHO0, m_leg=m_leg, liftoff="force")
    assert np.all(np.abs(res.theta - [k, d, m]) / np.array([k, d, m]) < 0.02)


def test_json_roundtrip_summary_and_plot(tmp_path):
    k, d, m, m_leg = SETS["table42"]
    paths = [synthesize_hop_log(tmp_path / f"l{i}.csv", m_leg=m_leg, seed=i, apex0=0.38).path
             for i in range(2)]
    res = identify(paths, rho0=RHO0, m_leg=m_leg)
    back = IdentificationResult.from_json(res.to_json())
    np.testing.assert_allclose(back.theta, res.theta)
    np.testing.assert_allclose(back.ci95, res.ci95)
    np.testing.assert_allclose(back.corr, res.corr)
    assert back.summary() == res.summary()
    assert back.residuals.shape == (res.n_strides, 2)
    text = res.summary()
    for word in ("N/m", "N s/m", "kg", "95 %", "verdict"):
        assert word in text
    out = back.plot(tmp_path / "fit.png", stride=1)[0]  # from JSON: re-reads the logs
    data = open(out, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20000


def test_invalid_arguments():
    logs = make_logs(2350.0, 6.09, 2.58, 0.3, n_logs=1, seed=9)
    with pytest.raises(ValueError, match="rho0"):
        identify(logs, rho0=-1, m_leg=0.3)
    with pytest.raises(ValueError, match="m_leg"):
        identify(logs, rho0=RHO0, m_leg=float("nan"))
    with pytest.raises(ValueError, match="fit"):
        identify(logs, rho0=RHO0, m_leg=0.3, fit="apex")


def test_compiled_and_vm_identify_alike_and_the_old_flag_warns(monkeypatch):
    """``compiled=`` is the one word: the VM and compiled C give the same estimate; the
    module flag ``COMPILE`` still counts, with a deprecation naming ``compiled=``."""
    import slipcas.identification.fit as fit
    from slipcas import ArgumentError

    logs = make_logs(2350.0, 6.09, 2.58, 0.3, n_logs=1)
    vm = identify(logs, rho0=0.225, m_leg=0.3, compiled=False)
    c = identify(logs, rho0=0.225, m_leg=0.3, compiled=True)
    np.testing.assert_allclose(c.theta, vm.theta, rtol=1e-9)
    with pytest.raises(ArgumentError, match="compiled must be True, False or 'auto'"):
        identify(logs, rho0=0.225, m_leg=0.3, compiled="yes")
    monkeypatch.setitem(vars(fit), "COMPILE", False)  # undone by deleting it again
    with pytest.warns(DeprecationWarning, match="compiled="):
        old = identify(logs, rho0=0.225, m_leg=0.3)
    np.testing.assert_allclose(old.theta, vm.theta, rtol=1e-9)


def test_a_given_mass_is_reported_as_given_exactly(tmp_path):
    """A given body mass comes back as the number given (not 3.0000000000000004), in the
    result, its JSON and its summary."""
    import json

    logs = make_logs(2350.0, 6.09, 3.0, 0.3, n_logs=1)
    r = identify(logs, rho0=0.225, m=3.0)
    assert r.m == 3.0 and list(r.ci95[2]) == [3.0, 3.0] and r.identifiable["m"] == "given"
    d = json.loads(r.to_json(tmp_path / "r.json"))
    assert d["m"] == 3.0 and d["ci95"][2] == [3.0, 3.0]
    assert "3.0000000000000004" not in r.summary() and "(given)" in r.summary()

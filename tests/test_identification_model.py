"""The CasADi vertical-hop stride model against scipy solve_ivp of the vertical ODE (4.1)."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from slipcas.identification import hop_model

G = 9.81
CASES = [  # k, d, m, rho0, m_leg, h
    (2350.0, 6.09, 2.58, 0.225, 0.3, 0.35),
    (4800.0, 10.0, 4.0, 0.225, 0.5, 0.30),
    (1500.0, 3.0, 1.8, 0.225, 0.0, 0.27),
    (900.0, 25.0, 1.0, 0.5, 0.2, 0.9),
]


def ivp_stride(k, d, m, rho0, m_leg, h, liftoff="stopper"):
    """Reference stride by numerical integration with events (independent of the closed form)."""
    zd_td = -np.sqrt(2 * G * (h - rho0))
    rhs = lambda t, y: [y[1], (k * (rho0 - y[0]) - d * y[1]) / m - G]  # noqa: E731
    if liftoff == "stopper":
        lo = lambda t, y: y[0] - rho0  # noqa: E731
        lo.direction = 1
    else:
        lo = lambda t, y: k * (rho0 - y[0]) - d * y[1]  # noqa: E731
        lo.direction = -1
    lo.terminal = True
    bottom = lambda t, y: y[1]  # noqa: E731
    bottom.direction = 1
    sol = solve_ivp(rhs, [0, 2.0], [rho0, zd_td], events=[lo, bottom], rtol=1e-12, atol=1e-14,
                    dense_output=True)
    t_lo = sol.t_events[0][0]
    z_lo, v_lo = sol.y_events[0][0]
    v_c = np.sqrt(v_lo**2 - 2 * G * (rho0 - z_lo))
    s_c = (v_lo - v_c) / G
    v_plus = v_c * m / (m + m_leg)
    t_fall = np.sqrt(2 * (h - rho0) / G)
    return {
        "z_bottom": sol.y_events[1][0][0], "t_bottom": sol.t_events[1][0],
        "h_next": rho0 + v_plus**2 / (2 * G), "t_stride": t_fall + t_lo + s_c + v_plus / G,
        "sol": sol, "t_fall": t_fall, "t_lo": t_lo, "z_lo": z_lo, "v_lo": v_lo, "s_c": s_c,
        "v_plus": v_plus,
    }


@pytest.mark.parametrize("liftoff", ["stopper", "force"])
@pytest.mark.parametrize("case", CASES)
def test_stride_matches_ode(case, liftoff):
    k, d, m, rho0, m_leg, h = case
    ref = ivp_stride(k, d, m, rho0, m_leg, h, liftoff)
    got = hop_model.stride(h, k, d, m, rho0, m_leg, G, liftoff=liftoff)
    assert got["valid"]
    for key in ("z_bottom", "h_next", "t_bottom", "t_stride"):
        assert got[key] == pytest.approx(ref[key], abs=1e-9), key


def test_force_liftoff_is_earlier_and_differs():
    k, d, m, rho0, m_leg, h = CASES[0]
    a = hop_model.stride(h, k, d, m, rho0, m_leg, G, liftoff="stopper")
    b = hop_model.stride(h, k, d, m, rho0, m_leg, G, liftoff="force")
    ref = ivp_stride(k, d, m, rho0, m_leg, h, "force")
    assert ref["z_lo"] < rho0 - 1e-5  # force vanishes below rho0 when d > 0
    assert b["h_next"] != pytest.approx(a["h_next"], abs=1e-6)


@pytest.mark.parametrize("liftoff", ["stopper", "force"])
def test_dense_sampler_matches_ode(liftoff):
    k, d, m, rho0, m_leg, h = CASES[1]
    ref = ivp_stride(k, d, m, rho0, m_leg, h, liftoff)
    tau = np.linspace(0, ref["t_stride"], 400)
    z = hop_model.sample_stride(tau, h, [k, d, m], [rho0, m_leg, G], liftoff)
    s = tau - ref["t_fall"]
    r = s - ref["t_lo"]
    q = r - ref["s_c"]
    expect = np.where(
        s < 0, h - 0.5 * G * tau**2,
        np.where(r < 0, ref["sol"].sol(np.clip(s, 0, None))[0],
                 np.where(q < 0, ref["z_lo"] + ref["v_lo"] * r - 0.5 * G * r**2,
                          rho0 + ref["v_plus"] * q - 0.5 * G * q**2)))
    np.testing.assert_allclose(z, expect, atol=1e-9)


@pytest.mark.parametrize("liftoff", ["stopper", "force"])
def test_ad_jacobian_matches_finite_differences(liftoff):
    k, d, m, rho0, m_leg, h = CASES[0]
    f = hop_model.stride_function(liftoff)
    jac = f.factory("stride_jac", ["h", "theta", "c"],
                    ["jac:z_bottom:theta", "jac:h_next:theta", "jac:h_next:h"])
    Jz, Jh, Jhh = (np.asarray(v).ravel() for v in jac(h, [k, d, m], [rho0, m_leg, G]))
    th = np.array([k, d, m])
    for i in range(3):
        e = np.zeros(3)
        e[i] = 1e-5 * th[i]
        up = hop_model.stride(h, *(th + e), rho0, m_leg, G, liftoff=liftoff)
        dn = hop_model.stride(h, *(th - e), rho0, m_leg, G, liftoff=liftoff)
        fd_z = (up["z_bottom"] - dn["z_bottom"]) / (2 * e[i])
        fd_h = (up["h_next"] - dn["h_next"]) / (2 * e[i])
        assert Jz[i] == pytest.approx(fd_z, rel=1e-5, abs=1e-12)
        assert Jh[i] == pytest.approx(fd_h, rel=1e-5, abs=1e-12)
    eh = 1e-6
    fd = (hop_model.stride(h + eh, k, d, m, rho0, m_leg, G, liftoff=liftoff)["h_next"]
          - hop_model.stride(h - eh, k, d, m, rho0, m_leg, G, liftoff=liftoff)["h_next"]) / (2 * eh)
    assert Jhh[0] == pytest.approx(fd, rel=1e-5)


def test_bottom_closed_form_is_zero_velocity():
    """(4.4) vanishes at the closed-form bottom time and the height is a minimum."""
    k, d, m, rho0, m_leg, h = CASES[3]
    ref = ivp_stride(k, d, m, rho0, m_leg, h)
    got = hop_model.stride(h, k, d, m, rho0, m_leg, G)
    v = ref["sol"].sol(got["t_bottom"])[1]
    assert abs(v) < 1e-9


def test_validity_flags():
    f = hop_model.stride(0.2, 2350, 6.09, 2.58, 0.225, 0.3, G)  # apex below rho0
    assert not f["valid"]
    f = hop_model.stride(0.3, 100.0, 40.0, 2.58, 0.225, 0.3, G)  # overdamped: 4mk < d^2
    assert not f["valid"]
    # heavily damped, tiny drop: the rebound never gets back to rho0 (checked by ODE)
    k, d, m, rho0, h = 2350.0, 60.0, 2.58, 0.225, 0.2255
    f = hop_model.stride(h, k, d, m, rho0, 0.3, G)
    rhs = lambda t, y: [y[1], (k * (rho0 - y[0]) - d * y[1]) / m - G]  # noqa: E731
    sol = solve_ivp(rhs, [0, 1.0], [rho0, -np.sqrt(2 * G * (h - rho0))], rtol=1e-10,
                    atol=1e-12, max_step=1e-3)
    assert sol.y[0, 5:].max() < rho0
    assert not f["valid"]
    assert np.isfinite(f["h_next"])  # failure is a flag, not NaN


def test_only_ratios_matter_without_leg_mass():
    """m_leg = 0: scaling k, d, m together leaves the stride unchanged (non-identifiability)."""
    a = hop_model.stride(0.33, 2350, 6.09, 2.58, 0.225, 0.0, G)
    b = hop_model.stride(0.33, 2 * 2350, 2 * 6.09, 2 * 2.58, 0.225, 0.0, G)
    assert a["h_next"] == pytest.approx(b["h_next"], abs=1e-13)
    assert a["z_bottom"] == pytest.approx(b["z_bottom"], abs=1e-13)


def test_functions_are_cached_and_named():
    assert hop_model.stride_function() is hop_model.stride_function("stopper")
    f = hop_model.stride_function()
    assert f.name_in() == ["h", "theta", "c"]
    assert f.name_out()[:3] == ["z_bottom", "h_next", "valid"]
    with pytest.raises(ValueError, match="liftoff"):
        hop_model.stride_function("bogus")

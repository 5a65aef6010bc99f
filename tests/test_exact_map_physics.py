"""Physics checks of the exact map: energy, symmetry, energy injection and loss."""
import numpy as np
import pytest
from scipy.optimize import brentq

import slipcas
from slipcas.maps.reference import reference_stride


def energy(model, X):
    return model.m * model.g * X[0] + model.m * X[1] ** 2 / 2


@pytest.mark.parametrize(
    "model,X,u,k",
    [
        (slipcas.Slip(), [1.5, 2.0], [-0.25, 1.0, 1.0], 1500.0),
        (slipcas.Slip(), [1.3, 2.6], [-0.35, 1.0, 1.0], 900.0),
        (slipcas.TdSlip(), [0.3, 1.5], [-0.3, 0.0, 0.1], 5000.0),
    ],
    ids=["slip", "slip-soft", "tdslip"],
)
def test_energy_conserved_without_damping_or_actuation(model, X, u, k):
    Xn = model.step(X, u, [k, 0.0])
    assert abs(energy(model, Xn) - energy(model, X)) / energy(model, X) <= 1e-10


@pytest.mark.parametrize("model,X,k", [(slipcas.Slip(), [1.5, 2.0], 1500.0), (slipcas.TdSlip(), [0.3, 1.5], 5000.0)],
                         ids=["slip", "tdslip"])
def test_symmetric_stride_lifts_off_at_mirror_angle(model, X, k):
    """Conservative case: the touchdown angle that returns the same apex gives a
    stance symmetric in time, so theta_lo = -theta_td."""
    f = model.exact_map()
    u_of = (lambda th: [th, model.rho0, model.rho0]) if model.name == "slip" else (lambda th: [th, 0.0, 1.0])

    def speed_change(th):
        return float(f(X=X, u=u_of(th), p=[k, 0.0])["X_next"][1]) - X[1]

    th = brentq(speed_change, -0.6, -0.05, xtol=1e-15)
    r = f(X=X, u=u_of(th), p=[k, 0.0])
    np.testing.assert_allclose(np.asarray(r["X_next"]).ravel(), X, rtol=1e-10)
    np.testing.assert_allclose(float(r["x_lo"][0]), -th, rtol=1e-9)
    # and the bottom is at the vertical: theta_b = 0, half the stance time
    np.testing.assert_allclose(float(r["x_b"][0]), 0.0, atol=1e-9)
    np.testing.assert_allclose(float(r["t_b"]), float(r["t_lo"]) / 2, rtol=1e-9)


def test_slip_leg_preload_injects_its_spring_energy_minus_losses(slip):
    """rho_td < rho0 injects k(rho0-rho_td)^2/2; the leg keeps k(rho0-rho_lo)^2/2 of
    the liftoff compression; the damper takes the integral of d*rho_d^2 (scipy)."""
    X, p = [1.5, 2.0], [1500.0, 8.0]
    k, rho0 = p[0], slip.rho0
    for rho_td, rho_lo in [(0.95, 1.0), (0.97, 0.99), (1.0, 0.96)]:
        u = [-0.22, rho_td, rho_lo]
        r = slip.evaluate(X, u, p)
        ref = reference_stride(slip, X, u, p)
        rho_lo_actual = r.x_lo[2]
        dE = energy(slip, r.X_next) - energy(slip, X)
        expected = k * (rho0 - rho_td) ** 2 / 2 - k * (rho0 - rho_lo_actual) ** 2 / 2 - ref.E_damp
        assert abs(dE - expected) <= 1e-9 * energy(slip, X)
    # the length condition decides when the latch is below the force-liftoff length
    r = slip.evaluate(X, [-0.22, 1.0, 0.96], p)
    np.testing.assert_allclose(r.x_lo[2], 0.96, rtol=1e-12)


def test_tdslip_hip_work_balances_energy(tdslip):
    X, u, p = [0.3, 1.5], [-0.3, 5.0, 0.07], [5000.0, 10.0]
    r = tdslip.evaluate(X, u, p)
    ref = reference_stride(tdslip, X, u, p)
    left_in_leg = p[0] * (tdslip.rho0 - r.x_lo[2]) ** 2 / 2
    dE = energy(tdslip, r.X_next) - energy(tdslip, X)
    assert abs(dE - (ref.W_hip - ref.E_damp - left_in_leg)) <= 1e-9 * energy(tdslip, X)
    assert ref.W_hip > 0


def test_time_reversal_symmetry_of_conservative_stance(slip):
    """Reversing the liftoff velocity and mirroring the angle retraces the stance:
    the map from the mirrored apex returns the original speed."""
    X, u, p = [1.5, 2.0], [-0.3, 1.0, 1.0], [1500.0, 0.0]
    r = slip.evaluate(X, u, p)
    theta_lo = r.x_lo[0]
    back = slip.step(r.X_next, [-theta_lo, 1.0, 1.0], p)
    np.testing.assert_allclose(back, X, rtol=1e-10)


def test_control_semantics_that_the_reference_takes_from_the_model():
    """The scipy reference takes the controls' meaning (touchdown length, latch length, the
    torque ramp (2.40)) from the model's hooks; check those hooks against the conventions
    written out here, so the reference stays an independent check of the maps."""
    import casadi as ca

    import slipcas

    td, sl = slipcas.TdSlip(), slipcas.Slip()
    u_td = [-0.3, 3.0, 0.09]
    for t in (0.0, 0.03, 0.09):
        assert float(ca.DM(td.torque(t, u_td))) == pytest.approx(3.0 * (1 - t / 0.09), abs=1e-15)
    assert float(ca.DM(td.torque_end_time(u_td))) == 0.09
    assert float(ca.DM(td.touchdown_length(u_td))) == td.rho0
    assert td.latch_length(u_td) is None
    u_sl = [-0.2, 0.97, 0.99]
    assert float(ca.DM(sl.touchdown_length(u_sl))) == 0.97
    assert float(ca.DM(sl.latch_length(u_sl))) == 0.99
    assert float(ca.DM(sl.torque(0.01, u_sl))) == 0.0

"""Leg mass: the stopper collision (4.3) at liftoff in the exact and the AAS maps.

Checked against the scipy reference (its collision written in Cartesian form, apart from
the maps' polar one), against momentum and energy bookkeeping done here by hand, and
against the vertical-hop form of (4.3), ``zdot+ = zdot- m/(m + m_leg)``.
"""
from __future__ import annotations

import math
import pickle

import numpy as np
import pytest

import slipcas
from slipcas.maps.reference import reference_stride

CASES = [
    (slipcas.Slip, [1.5, 2.0], [-0.25, 0.97, 1.0], [1400.0, 8.0]),
    (slipcas.Slip, [1.4, 1.6], [-0.2, 1.0, 0.98], [1000.0, 4.0]),
    (slipcas.TdSlip, [0.3, 1.5], [-0.3, 3.0, 0.09], [4800.0, 8.0]),
    (slipcas.TdSlip, [0.28, 1.3], [-0.25, 1.0, 0.07], [4400.0, 12.0]),
]


@pytest.fixture(scope="module")
def models():
    return {cls: cls(m_leg=0.15 * cls().m) for cls in (slipcas.Slip, slipcas.TdSlip)}


@pytest.fixture(scope="module")
def light(slip, tdslip):
    return {slipcas.Slip: slip, slipcas.TdSlip: tdslip}


@pytest.mark.parametrize("cls, X, u, p", CASES[::2])
def test_exact_map_matches_reference_with_leg_mass(models, light, cls, X, u, p):
    model = models[cls]
    got = model.step(X, u, p)
    ref = reference_stride(model, X, u, p).X_next
    assert np.allclose(got, ref, rtol=0, atol=1e-8), (got, ref)
    # and the leg mass matters: the stride without it is clearly different
    assert np.max(np.abs(light[cls].step(X, u, p) - got)) > 1e-3


@pytest.mark.parametrize("cls, X, u, p", CASES)
def test_momentum_and_energy_bookkeeping_by_hand(models, cls, X, u, p):
    model = models[cls]
    m, m_leg, g, rho0 = model.m, model.m_leg, model.g, model.rho0
    res = model.evaluate(X, u, p)
    th, thd, rho, rhod = (float(v) for v in res.x_lo[:4])
    # body velocity before the collision, and its components along / across the leg
    e = np.array([math.sin(th), math.cos(th)])
    n = np.array([math.cos(th), -math.sin(th)])
    v_minus = rhod * e + rho * thd * n
    # apex from the map, back to the post-collision velocity by ballistic flight
    z_lo = rho * math.cos(th)
    z_next, ydot_next = res.X_next
    zdot_plus = math.sqrt(2 * g * (z_next - z_lo))
    v_plus = np.array([ydot_next, zdot_plus])
    # momentum along the leg: m v-.e = (m + m_leg) v+.e; across the leg unchanged
    assert m * (v_minus @ e) == pytest.approx((m + m_leg) * (v_plus @ e), rel=1e-9)
    assert v_minus @ n == pytest.approx(v_plus @ n, rel=1e-9, abs=1e-12)
    # energy: the body's loss is m m_leg/(m+m_leg)**2 ... written out as 1/2 m (v_r-^2 - v_r+^2)
    loss = 0.5 * m * rhod**2 * (1 - (m / (m + m_leg)) ** 2)
    E_lo_minus = m * g * z_lo + 0.5 * m * (v_minus @ v_minus)
    E_next = m * g * z_next + 0.5 * m * ydot_next**2
    assert E_next == pytest.approx(E_lo_minus - loss, rel=1e-10)
    assert float(model.stopper_loss(res.x_lo)) == pytest.approx(loss, rel=1e-12)
    # the whole stride: apex energy change = hip work - damping - collision - spring energy changes
    rho_td = float(model.touchdown_length(u))
    E0 = m * g * X[0] + 0.5 * m * X[1] ** 2
    spring_in = 0.5 * p[0] * (rho0 - rho_td) ** 2  # SLIP's released pre-load (0 for TD-SLIP)
    spring_left = 0.5 * p[0] * (rho0 - rho) ** 2
    W_hip, E_damp = float(res.x_lo[5]), float(res.x_lo[4])
    assert E_next - E0 == pytest.approx(spring_in + W_hip - E_damp - loss - spring_left, abs=1e-6 * E0)


def test_vertical_hop_is_thesis_4_3(slip):
    """A vertical hop (theta_td = 0, ydot = 0): zdot+ = zdot- m/(m + m_leg) (4.3), so the rise
    above the liftoff height shrinks by the square of the ratio; the stance is unchanged."""
    m_leg = 0.3
    light, heavy = slip, slipcas.Slip(m_leg=m_leg)
    X, u, p = [1.5, 0.0], [0.0, 0.95, 1.0], [1500.0, 6.0]
    a, b = light.evaluate(X, u, p), heavy.evaluate(X, u, p)
    assert np.allclose(a.x_lo, b.x_lo, atol=1e-12)
    z_lo = float(a.x_lo[2])
    r = light.m / (light.m + m_leg)
    assert b.X_next[0] - z_lo == pytest.approx(r**2 * (a.X_next[0] - z_lo), rel=1e-10)
    assert b.t_stride - b.t_td - b.t_lo == pytest.approx(r * (a.t_stride - a.t_td - a.t_lo), rel=1e-10)
    assert heavy.liftoff_ratio == pytest.approx(r)


@pytest.mark.parametrize("cls, X, u, p", CASES[::2])
def test_approx_map_takes_the_same_collision(models, light, cls, X, u, p):
    model = models[cls]
    res = model.evaluate(X, u, p, kind="approx")
    assert int(res.status) == 0  # its energy self-check counts the collision loss
    th, thd, rho, rhod = (float(v) for v in res.x_lo[:4])
    rhod *= model.m / (model.m + model.m_leg)
    ydot = rhod * math.sin(th) + rho * thd * math.cos(th)
    zdot = rhod * math.cos(th) - rho * thd * math.sin(th)
    assert res.X_next[1] == pytest.approx(ydot, rel=1e-12)
    assert res.X_next[0] == pytest.approx(rho * math.cos(th) + zdot**2 / (2 * model.g), rel=1e-12)
    # as close to the reference as the AAS is without leg mass
    err = np.abs(res.X_next - reference_stride(model, X, u, p).X_next)
    lm = light[cls]
    err0 = np.abs(lm.step(X, u, p, kind="approx") - reference_stride(lm, X, u, p).X_next)
    assert np.all(err <= 1.5 * err0 + 1e-3), (err, err0)


@pytest.mark.slow  # kept out of the fast suite's 3 minutes; python -m pytest -m slow runs it
def test_trajectory_flight_after_the_collision(models):
    model = models[slipcas.Slip]
    X, u, p = CASES[0][1:]
    tr = model.trajectory(X, u, p, samples=80)
    assert tr["z"][-1] == pytest.approx(tr["X_next"][0], rel=1e-9)
    assert tr["ydot"][-1] == pytest.approx(tr["X_next"][1], rel=1e-9)


def test_zero_leg_mass_builds_the_same_map(slip):
    assert slipcas.Slip(m_leg=0.0).approx_map().serialize() == slip.approx_map().serialize()
    assert slipcas.Slip(m_leg=0.0).stopper_collision("x") == "x"


@pytest.mark.parametrize("bad, msg", [(-0.1, "m_leg must be non-negative"), (math.nan, "m_leg must be finite"),
                                      (math.inf, "m_leg must be finite"), ("heavy", "m_leg must be a real number")])
def test_bad_leg_mass(bad, msg):
    with pytest.raises(ValueError, match=msg):
        slipcas.Slip(m_leg=bad)
    with pytest.raises(slipcas.SlipcasError, match=msg):
        slipcas.TdSlip(m_leg=bad)


def test_leg_mass_is_a_constant(models):
    model = models[slipcas.Slip]
    with pytest.raises(AttributeError, match="m_leg is fixed at construction"):
        model.m_leg = 0.2
    assert "m_leg=0.15" in repr(model) and "m_leg=0.6" in repr(models[slipcas.TdSlip])
    assert "m_leg" not in repr(slipcas.TdSlip())
    back = pickle.loads(pickle.dumps(model))
    assert back.m_leg == model.m_leg
    assert np.allclose(back.step(*CASES[0][1:], kind="approx"), model.step(*CASES[0][1:], kind="approx"))

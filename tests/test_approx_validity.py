"""The approximate maps check themselves: energy bookkeeping and the momentum fixed point.

Independent reference: the exact map (tested against scipy ``solve_ivp`` in
``test_exact_map_accuracy.py``). Where the AAS says ``valid``, it must be close to the
exact map; strides far outside the thesis' operating range must be flagged
``OUTSIDE_APPROXIMATION``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import slipcas
from slipcas.errors import OutsideApproximation, Status
from slipcas.maps.reference import reference_stride

TD = slipcas.TdSlip()
SL = slipcas.Slip()

#: the error the TD-SLIP AAS may carry where it says valid (m, m/s): measured 0.021 m /
#: 0.40 m/s (thesis variant) and 0.047 m / 0.33 m/s ("end") on this sweep; on its own
#: normal range (deadbeat strides of Table 3.3) it reaches 0.024 m and 0.31 m/s.
TD_DZ, TD_DYDOT = 0.05, 0.5


def test_tdslip_absurd_torque_is_outside_approximation():
    # tau0 = 1000 N m: before, valid with apex [4.32 m, 34.7 m/s] (energy gain 2,500 J
    # against a predicted hip work of 46 J). The stride itself completes (the hip swings
    # the leg through in 12 ms): the exact map and the scipy reference both give an apex
    # of about [0.233 m, 14.6 m/s] (a196c83's exact map had called it a leg-angle failure,
    # a missed root), nothing like the AAS' answer.
    X, u, p = [0.3, 1.5], [-0.3, 1000.0, 0.1], [4800.0, 9.0]
    out = TD.approx_map()(X, u, p)
    assert int(out[9]) == Status.OUTSIDE_APPROXIMATION and int(out[8]) == 0
    exact = TD.exact_map()(X, u, p)
    ref = reference_stride(TD, X, u, p)
    assert int(exact[9]) == Status.OK
    np.testing.assert_allclose(np.array(exact[0]).ravel(), ref.X_next, rtol=1e-6)
    with pytest.raises(OutsideApproximation):
        TD.step(X, u, p, approx=True)
    # with the checks switched off the old, absurd answer comes back
    loose = TD.approx_map(variant="thesis", energy_tolerance=math.inf, momentum_tolerance=math.inf)(X, u, p)
    assert int(loose[9]) == 0 and float(loose[0][1]) > 20
    assert abs(float(loose[0][1]) - ref.X_next[1]) > 5.0  # m/s: the absurd answer is wrong


def _tau_sweep(variant: str, full: bool):
    f, fe = TD.approx_map(variant=variant), TD.exact_map()
    taus = np.linspace(0.0, 1000.0, 41)
    states = ([0.25, 1.2], [0.3, 1.5], [0.35, 1.8]) if full else ([0.25, 1.2], [0.35, 1.8])
    params = ([4200.0, 3.0], [4800.0, 9.0], [5400.0, 15.0]) if full else ([4200.0, 15.0], [5400.0, 3.0])
    cols = []
    for X in states:
        for th in (-0.45, -0.3, -0.15):
            for p in params:
                for t_f in (0.05, 0.15, 0.3, None):
                    cols.append((X, th, p, t_f))
    n = len(cols) * taus.size
    Xa = np.array([c[0] for c in cols for _ in taus]).T
    pa = np.array([c[2] for c in cols for _ in taus]).T
    tha = np.array([c[1] for c in cols for _ in taus])
    tau = np.tile(taus, len(cols))
    fixed = np.array([c[3] is None for c in cols for _ in taus])
    t_f = np.array([0.15 if c[3] is None else c[3] for c in cols for _ in taus])
    F = f.map(n)
    for _ in range(8):  # t_f = t_lo (as the deadbeat does) by fixed-point iteration
        t_lo = np.array(F(Xa, np.vstack([tha, tau, t_f]), pa)[3]).ravel()
        t_f = np.where(fixed, np.clip(np.nan_to_num(t_lo, nan=0.15), 0.02, 0.3), t_f)
    u = np.vstack([tha, tau, t_f])
    a, e = F(Xa, u, pa), fe.map(n)(Xa, u, pa)
    return tau, np.array(a[0]), np.array(a[9]).ravel(), np.array(e[0]), np.array(e[9]).ravel()


@pytest.mark.parametrize("variant,full", [
    ("thesis", False),
    pytest.param("thesis", True, marks=pytest.mark.slow),
    pytest.param("end", True, marks=pytest.mark.slow),
])
def test_tdslip_torque_sweep_0_to_1000_against_exact(variant, full):
    """41 torques from 0 to 1000 N m x 3 touchdown angles x 4 ramp durations (0.05,
    0.15, 0.3 s and t_f = t_lo as the deadbeat uses) x states x parameters of Table 3.3
    (2 x 2 by default, 3 x 3 in the slow run)."""
    tau, Xa, sa, Xe, se = _tau_sweep(variant, full)
    valid = sa == 0
    both = valid & (se == 0)
    only_approx = valid & (se != 0)
    dz = np.abs(Xa[0] - Xe[0])[both]
    dy = np.abs(Xa[1] - Xe[1])[both]
    print(f"{variant}: {tau.size} strides, approx valid {valid.sum()}, both valid {both.sum()}, "
          f"approx valid / exact failed {only_approx.sum()}, max |dz| {dz.max():.4f} m, "
          f"max |dydot| {dy.max():.3f} m/s, largest valid tau0 {tau[valid].max():.0f} N m")
    assert both.sum() >= (100 if full else 40)  # small torques stay valid (measured 132 / 172 full)
    assert dz.max() <= TD_DZ and dy.max() <= TD_DYDOT
    assert only_approx.sum() <= 0.01 * valid.sum()  # boundary strides only
    assert not np.any(valid & (tau >= 100))  # absurd torques are flagged
    assert np.all(sa[tau >= 100] != 0)


def test_tdslip_normal_range_valid():
    # Table 3.3 states and parameters, torque within the deadbeat's 20 N m, t_f = t_lo
    rng = np.random.default_rng(5)
    n = 200
    X = np.vstack([rng.uniform(0.25, 0.35, n), rng.uniform(1.2, 1.8, n)])
    p = np.vstack([rng.uniform(4200, 5400, n), rng.uniform(3, 15, n)])
    th, tau = rng.uniform(-0.45, -0.25, n), rng.uniform(-10, 10, n)
    F = TD.approx_map().map(n)
    t_f = np.full(n, 0.15)
    for _ in range(8):
        t_f = np.array(F(X, np.vstack([th, tau, t_f]), p)[3]).ravel()
    st = np.array(F(X, np.vstack([th, tau, t_f]), p)[9]).ravel()
    se = np.array(TD.exact_map().map(n)(X, np.vstack([th, tau, t_f]), p)[9]).ravel()
    # where the exact map completes the stride the approximation must not refuse it
    assert np.all(st[se == 0] != Status.OUTSIDE_APPROXIMATION)


def test_slip_energy_bookkeeping_flags_stride():
    # a steep touchdown, long backward stride: before, the AAS said valid with apex
    # [0.563, -3.83]; its apex energy disagrees with (3.10) by more than 0.1 m g rho0,
    # and the exact map finds no next apex
    X, u, p = [1.732, 0.794], [-0.713, 0.898, 0.893], [771.0, 11.0]
    assert int(SL.approx_map(energy_tolerance=math.inf)(X, u, p)[9]) == 0
    assert int(SL.approx_map()(X, u, p)[9]) == Status.OUTSIDE_APPROXIMATION
    assert int(SL.exact_map()(X, u, p)[9]) == Status.NO_NEXT_APEX
    with pytest.raises(OutsideApproximation):
        SL.step(X, u, p, approx=True)


def test_slip_energy_residual_small_in_normal_range():
    # (3.10) on the exact map is an identity; on the AAS it holds to 0.03 m g rho0
    # over Table 3.1 (touchdown angles near the symmetric stride)
    rng = np.random.default_rng(2)
    n = 200
    X = np.vstack([rng.uniform(1.25, 1.75, n), rng.uniform(1.25, 2.75, n)])
    p = np.vstack([rng.uniform(800, 2000, n), rng.uniform(3, 15, n)])
    u = np.vstack([rng.uniform(-0.45, -0.2, n), rng.uniform(0.95, 1.0, n), rng.uniform(0.95, 1.0, n)])
    st = np.array(SL.approx_map().map(n)(X, u, p)[9]).ravel()
    st_loose = np.array(SL.approx_map(energy_tolerance=math.inf).map(n)(X, u, p)[9]).ravel()
    assert np.all((st == 0) == (st_loose == 0))


@pytest.mark.parametrize("name", ["energy_tolerance", "momentum_tolerance"])
@pytest.mark.parametrize("bad", [0, -1.0, float("nan"), "x", None])
def test_tolerance_options_checked(name, bad):
    with pytest.raises(ValueError, match=name):
        TD.approx_map(**{name: bad})

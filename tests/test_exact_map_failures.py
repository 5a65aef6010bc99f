"""Every failure is a StepError subclass from step() and a false validity flag; bad
arguments are ValueErrors naming the argument; random inputs never give a silent NaN."""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import slipcas
from slipcas.errors import Status

SLIP = slipcas.Slip()
TDSLIP = slipcas.TdSlip()

FAILURES = [
    (SLIP, [0.9, 2.0], [-0.2, 0.98, 1.0], [1500, 8], slipcas.ApexBelowTouchdown),
    (SLIP, [0.97, 3.0], [0.3, 0.98, 1.0], [1500, 8], slipcas.NoCompression),
    (SLIP, [1.5, 2.0], [-0.2, 0.98, 0.5], [1500, 8], slipcas.NoLiftoff),
    (SLIP, [5.0, 0.5], [-0.05, 1.0, 1.0], [30, 1], slipcas.HipHitsGround),
    # lifts off at theta = 1.34 falling (the reference agrees); a196c83 reported the leg
    # angle of nodes past liftoff
    (SLIP, [1.0, 0.5], [1.2, 1.0, 1.0], [300, 40], slipcas.NoNextApex),
    (SLIP, [1.583, 0.442], [-1.258, 0.968, 1.0], [555.1, 6.3], slipcas.LegAngleOutOfRange),
    (TDSLIP, [0.3, 0.2], [-1.2, 0.0, 0.1], [500, 30], slipcas.LegAngleOutOfRange),
    (SLIP, [1.2, 0.1], [-1.3, 1.0, 1.0], [1500, 8], slipcas.NoNextApex),
    (TDSLIP, [0.2, 1.5], [-0.3, 3.0, 0.05], [5000, 8], slipcas.ApexBelowTouchdown),
    (TDSLIP, [0.35, 2.1], [0.59, -29.5, 0.43], [7970, 12.0], slipcas.NoNextApex),
]


@pytest.mark.parametrize("model,X,u,p,error", FAILURES, ids=[f"{c[0].name}-{c[4].__name__}" for c in FAILURES])
def test_failure_raises_its_step_error_and_flag_is_false(model, X, u, p, error):
    """(The scipy reference agrees on each of these where it can tell the reason.)"""
    r = model.exact_map()(X=X, u=u, p=p)
    assert int(r["valid"]) == 0
    assert int(r["status"]) == error.status
    with pytest.raises(error) as info:
        model.step(X, u, p)
    assert isinstance(info.value, slipcas.StepError)
    assert info.value.values["z"] == X[0]  # the error carries the values


@pytest.mark.parametrize(
    "model,X,u,p,name",
    [
        (SLIP, [1.5, 2.0], [-0.2, 0.98, 1.0], [0.0, 8], "p[k]"),
        (SLIP, [1.5, 2.0], [-0.2, 0.98, 1.0], [1500, -1], "p[d]"),
        (SLIP, [1.5, 2.0], [-0.2, 1.02, 1.0], [1500, 8], "u[rho_td]"),
        (SLIP, [1.5, 2.0], [-0.2, 0.98, 1.1], [1500, 8], "u[rho_lo]"),
        (SLIP, [1.5, math.nan], [-0.2, 0.98, 1.0], [1500, 8], "X[ydot]"),
        (SLIP, [1.5, 2.0], [-0.2, 0.98], [1500, 8], "u must have 3"),
        (SLIP, [-1.0, 2.0], [-0.2, 0.98, 1.0], [1500, 8], "X[z]"),
        (SLIP, [1.5, 2.0], [-1.7, 0.98, 1.0], [1500, 8], "u[theta_td]"),
        (TDSLIP, [0.3, 1.5], [-0.3, 3.0, 0.0], [5000, 8], "u[t_f]"),
        (TDSLIP, [0.3, 1.5], [-0.3, math.inf, 0.1], [5000, 8], "u[tau0]"),
    ],
)
def test_invalid_arguments_raise_value_error_naming_them(model, X, u, p, name):
    with pytest.raises(ValueError, match=name.replace("[", r"\[").replace("]", r"\]")):
        model.step(X, u, p)


def test_invalid_arguments_also_flag_the_function():
    r = SLIP.exact_map()(X=[1.5, 2.0], u=[-0.2, 1.02, 1.0], p=[1500, 8])
    assert int(r["status"]) == Status.INVALID_ARGUMENT
    r = SLIP.exact_map()(X=[1.5, math.nan], u=[-0.2, 0.98, 1.0], p=[1500, 8])
    assert int(r["status"]) == Status.INVALID_ARGUMENT


@pytest.mark.parametrize("kwargs,name", [({"m": 0}, "m"), ({"m": -1}, "m"), ({"rho0": 0}, "rho0"),
                                         ({"g": math.nan}, "g")])
def test_invalid_model_constants(kwargs, name):
    with pytest.raises(ValueError, match=name):
        slipcas.Slip(**kwargs)


floats = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=150, deadline=None)
@given(
    z=st.one_of(st.floats(0.0, 4.0), floats),
    ydot=st.floats(-3.0, 10.0),
    theta=st.floats(-1.6, 1.6),
    rho_td=st.floats(0.3, 1.05),
    rho_lo=st.floats(0.3, 1.05),
    k=st.floats(-10.0, 5000.0),
    d=st.floats(-1.0, 80.0),
)
def test_random_slip_inputs_never_give_a_silent_nan(z, ydot, theta, rho_td, rho_lo, k, d):
    X, u, p = [z, ydot], [theta, rho_td, rho_lo], [k, d]
    r = SLIP.exact_map()(X=X, u=u, p=p)
    if int(r["valid"]) == 1:
        assert np.all(np.isfinite(np.asarray(r["X_next"])))
        assert int(r["status"]) == 0
    try:
        Xn = SLIP.step(X, u, p)
    except (ValueError, slipcas.StepError):
        return
    assert np.all(np.isfinite(Xn))


@settings(max_examples=100, deadline=None)
@given(
    z=st.floats(0.1, 1.0),
    ydot=st.floats(-2.0, 6.0),
    theta=st.floats(-1.6, 1.6),
    tau0=st.floats(-50.0, 50.0),
    t_f=st.floats(-0.1, 0.6),
    k=st.floats(100.0, 9000.0),
    d=st.floats(0.0, 80.0),
)
def test_random_tdslip_inputs_never_give_a_silent_nan(z, ydot, theta, tau0, t_f, k, d):
    X, u, p = [z, ydot], [theta, tau0, t_f], [k, d]
    try:
        Xn = TDSLIP.step(X, u, p)
    except (ValueError, slipcas.StepError):
        return
    assert np.all(np.isfinite(Xn))


#: TD-SLIP strides whose leg force has more than one zero after bottom; the map took a
#: later one on a196c83 (status 0, ydot 2 % off; with steps=16 NO_LIFTOFF), or missed a
#: dip of the force below zero (-0.09 N for ~5 ms) between its nodes
FIRST_ROOT_CASES = [
    ([0.2720832702513942, 2.586839182660139], [-0.822578121352159, -4.510523273502289, 0.18349337885170836],
     [5163.688630425915, 226.38641737636078]),
    ([0.3378368987044067, 1.8665723942761847], [-0.7638226996199667, 12.68258429972591, 0.14587819380719655],
     [4870.959355891596, 211.1553988007815]),
]


def _first_force_zero(model, X, u, p, t_b, x_b, t_end, samples=20001):
    """First zero of the leg force after bottom on a fine grid of an independent
    scipy integration (polar, DOP853 at 1e-12): the ground truth the map must find."""
    import casadi as ca
    from scipy.integrate import solve_ivp

    xs, ts = ca.SX.sym("x", 6), ca.SX.sym("t")
    f = [ca.Function("f", [ts, xs], [model.stance_rhs(ts, xs, u, p, on)]) for on in (0, 1)]
    sol = solve_ivp(lambda t, x: np.ravel(f[int(t < u[2])](t, x)), (t_b, t_end), x_b, rtol=1e-12, atol=1e-12,
                    dense_output=True, method="DOP853")
    t = np.linspace(t_b, t_end, samples)
    x = sol.sol(t)
    F = p[0] * (model.rho0 - x[2]) - p[1] * x[3]
    return t[np.argmax(F <= 0)]


@pytest.mark.parametrize("X,u,p", FIRST_ROOT_CASES, ids=["second-zero", "grazing-dip"])
def test_tdslip_liftoff_is_the_first_zero_of_the_leg_force(tdslip, X, u, p):
    from slipcas.maps.reference import reference_stride

    r = tdslip.exact_map()(X=X, u=u, p=p)
    assert int(r["status"]) == 0
    t_first = _first_force_zero(tdslip, X, u, p, float(r["t_b"]), np.ravel(r["x_b"]), float(r["t_lo"]) + 0.05)
    assert abs(float(r["t_lo"]) - t_first) < 1e-5  # the grid's resolution
    ref = reference_stride(tdslip, X, u, p)
    np.testing.assert_allclose(np.ravel(r["X_next"]), ref.X_next, rtol=1e-8)
    assert abs(float(r["t_lo"]) - ref.t_lo) < 1e-8


@pytest.mark.slow
def test_tdslip_first_zero_with_more_steps(tdslip):
    """On a196c83 the same stride with steps=16 reported NO_LIFTOFF."""
    from slipcas.maps.reference import reference_stride

    X, u, p = FIRST_ROOT_CASES[0]
    r = tdslip.exact_map(16)(X=X, u=u, p=p)
    assert int(r["status"]) == 0
    np.testing.assert_allclose(np.ravel(r["X_next"]), reference_stride(tdslip, X, u, p).X_next, rtol=1e-8)

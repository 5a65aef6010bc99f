"""The exact map's forward tangents (slipcas.maps.tangent, HopperModel.exact_tangent)
against CasADi's AD of the map, central differences of the scipy reference, and the map
itself (its values to the last bit)."""
import casadi as ca
import numpy as np
import pytest

import slipcas
from slipcas.maps.exact import TANGENT_OUTPUTS, build_exact_map
from slipcas.maps.outputs import MAP_OUTPUTS
from slipcas.maps.reference import reference_stride
from slipcas.models.sampling import valid_strides

MODELS = [slipcas.Slip(), slipcas.TdSlip()]
IDS = ["slip", "tdslip"]
I7 = np.eye(7)
SEEDS = (I7[0:2], I7[2:5], I7[5:7])  # dX, du, dp: the 7 columns of d/d[X; u; p]


def _ad_jacobians(f):
    X, u, p = ca.MX.sym("X", 2), ca.MX.sym("u", 3), ca.MX.sym("p", 2)
    out = dict(zip(f.name_out(), f(X, u, p)))
    w = ca.vertcat(X, u, p)
    return ca.Function("ad", [X, u, p], [ca.densify(ca.jacobian(out[n], w)) for n in TANGENT_OUTPUTS])


@pytest.mark.parametrize("model", MODELS, ids=IDS)
@pytest.mark.parametrize("looped", [pytest.param(False, marks=pytest.mark.slow), True], ids=["unrolled", "looped"])
def test_tangents_equal_ad_of_the_map_and_values_equal_the_map(model, looped):
    """Every output with a tangent (apex, event times, stance states) along all seven
    input directions equals CasADi's AD of the map whose event Newton takes AD's derivative
    (``event_jacobian="ad"``: its sensitivities are then exact for the discretised map); the
    values are the map's bit for bit. The map's own AD (the events' time rates as the
    rootfinders' derivative) agrees to the RK8 step's error."""
    f = model.exact_map(looped=looped)
    ft = model.exact_tangent(7, looped=looped)
    ad = _ad_jacobians(build_exact_map(model, looped=looped, event_jacobian="ad"))
    ad_rate = _ad_jacobians(f)
    for case in valid_strides(model, 6, seed=21):
        nominal = f(*case)
        out = ft(*case, *SEEDS)
        for i, name in enumerate(MAP_OUTPUTS):
            np.testing.assert_array_equal(np.asarray(out[i]), np.asarray(nominal[i]), err_msg=name)
        for name, J, J_rate in zip(TANGENT_OUTPUTS, ad(*case), ad_rate(*case)):
            T = np.asarray(out[ft.index_out("d" + name)])
            np.testing.assert_allclose(T, np.asarray(J), rtol=1e-10, atol=1e-12, err_msg=name)
            scale = max(np.max(np.abs(T)), 1.0)
            np.testing.assert_allclose(np.asarray(J_rate), T, rtol=1e-8, atol=1e-9 * scale, err_msg=name)


def test_event_jacobian_is_named():
    with pytest.raises(ValueError, match="event_jacobian must be 'rate' or 'ad'"):
        build_exact_map(MODELS[0], event_jacobian="fd")


@pytest.mark.parametrize("model", MODELS, ids=IDS)
def test_tangent_of_the_apex_matches_reference_finite_differences(model):
    """Independent check: d X_next / d p by central differences of the scipy reference."""
    ft = model.exact_tangent(2, energy=False)
    zeros = (np.zeros((2, 2)), np.zeros((3, 2)))
    for X, u, p in valid_strides(model, 2, seed=5):
        T = np.asarray(ft(X, u, p, *zeros, np.eye(2))[ft.index_out("dX_next")])
        J = np.zeros((2, 2))
        for j in range(2):
            h = 1e-5 * p[j]
            dp = np.zeros(2)
            dp[j] = h
            J[:, j] = (reference_stride(model, X, u, p + dp).X_next - reference_stride(model, X, u, p - dp).X_next) / (2 * h)
        np.testing.assert_allclose(T, J, rtol=2e-5, atol=1e-7)


@pytest.mark.parametrize("model", MODELS, ids=IDS)
def test_return_map_jacobian_uses_tangents_and_equals_ad(model):
    """``ReturnMap.jacobian`` of the exact map (built on the tangents for up to four
    columns) equals AD, for each block and for the wide all-block case (AD)."""
    ad = _ad_jacobians(model.exact_map())
    rmap = model.map("exact")
    for wrt in (("p",), ("u",), ("X", "p"), ("X", "u", "p")):
        jac = rmap.jacobian(wrt)
        for case in valid_strides(model, 3, seed=8):
            out = dict(zip(jac.name_out(), jac(*case)))
            J = np.asarray(ad(*case)[0])
            cols = {"X": slice(0, 2), "u": slice(2, 5), "p": slice(5, 7)}
            for w in wrt:
                np.testing.assert_allclose(np.asarray(out[f"J_{w}"]), J[:, cols[w]], rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("model", MODELS, ids=IDS)
def test_tangents_on_failing_strides_keep_the_status(model):
    """A stride that falls or is invalid reports the map's status through the tangent
    Function too (the tangents are then meaningless and not used)."""
    ft = model.exact_tangent(2)
    f = model.exact_map()
    X, u, p = valid_strides(model, 1, seed=3)[0]
    for case in [(np.array([0.01, X[1]]), u, p), (X, u, np.array([p[0], 1e6])), (X, u, np.array([-1.0, p[1]]))]:
        st_map = int(f(*case)[MAP_OUTPUTS.index("status")])
        st_tan = int(ft(*case, np.zeros((2, 2)), np.zeros((3, 2)), np.eye(2))[MAP_OUTPUTS.index("status")])
        assert st_map != 0 and st_tan == st_map


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "2"])
def test_directions_must_be_a_positive_int(slip, bad):
    with pytest.raises(slipcas.ArgumentError, match="directions must be a positive int"):
        slip.exact_tangent(bad)


def test_exact_deadbeat_newton_jacobian_equals_ad_of_the_residual(tdslip, slip):
    """The exact deadbeat's Newton takes its Jacobian from the map's tangents
    (``jacobian_function``): it equals CasADi's AD of the residual, both models."""
    from slipcas.control.deadbeat.solver import Deadbeat

    for model in (slip, tdslip):
        db = Deadbeat(model, map="exact")
        n = db.n
        v, X, Xg, p = ca.MX.sym("v", n), ca.MX.sym("X", 2), ca.MX.sym("Xg", 2), ca.MX.sym("p", 2)
        r = db.equations.stride(v, X, Xg, p)["r"]
        ad = ca.Function("ad", [v, X, Xg, p], [ca.jacobian(r, v), r])
        tan = ca.Function("tan", [v, X, Xg, p], [db.equations.stride_jacobian(v, X, Xg, p)[k] for k in ("J", "r")])
        for Xc, uc, pc in valid_strides(model, 4, seed=13):
            res = db.solve(Xc, Xc, pc)
            for vc in (res.command, res.command * 1.01):
                a, b = ad(vc, Xc, Xc * 1.01, pc), tan(vc, Xc, Xc * 1.01, pc)
                np.testing.assert_array_equal(np.asarray(b[1]), np.asarray(a[1]))
                np.testing.assert_allclose(np.asarray(b[0]), np.asarray(a[0]), rtol=1e-9, atol=1e-11)


def test_jacobian_is_finite_where_the_liftoff_guess_is_clamped(slip):
    """A valid SLIP stride whose latch is just above the bottom leg length: the linear
    oscillator's rise to the latch saturates (``acos`` at -1 or 1), and AD gave NaN for the
    whole Jacobian (infinite slope of ``acos`` times the clamp's zero). The guess is constant
    there, so the derivative is the map's: finite, equal to central differences of the
    scipy reference, by the tangents and by AD alike."""
    X, u, p = np.array([1.33840378, 2.1124294]), np.array([-0.33330496, 0.99144278, 0.92171948]), \
        np.array([1335.52764355, 12.0047063])
    f = slip.exact_map()
    assert int(f(X, u, p)[MAP_OUTPUTS.index("status")]) == 0
    ad = _ad_jacobians(f)(X, u, p)[0]
    ft = slip.exact_tangent(7)
    T = np.asarray(ft(X, u, p, *SEEDS)[ft.index_out("dX_next")])
    assert np.all(np.isfinite(np.asarray(ad))) and np.all(np.isfinite(T))
    np.testing.assert_allclose(T, np.asarray(ad), rtol=1e-10, atol=1e-12)
    J = np.zeros((2, 2))
    for j in range(2):
        dp = np.zeros(2)
        dp[j] = 1e-5 * p[j]
        J[:, j] = (reference_stride(slip, X, u, p + dp).X_next - reference_stride(slip, X, u, p - dp).X_next) / (2 * dp[j])
    np.testing.assert_allclose(T[:, 5:7], J, rtol=2e-5, atol=1e-7)

"""AdaptiveController: the update law (3.8) against finite differences of an independent
stride, convergence to the true parameters, and the guards (NaN, failed prediction,
singular Jacobian, bounds, step cap)."""
from __future__ import annotations

import numpy as np
import pytest

import slipcas
from slipcas.control import AdaptiveController
from slipcas.control.adaptive.controller import CONFIGURATIONS, DAMPED, DISABLED, UPDATED
from slipcas.maps.reference import reference_jacobian, reference_stride

# one valid SLIP stride (checked against the exact map in test_prediction_matches_reference)
X = np.array([1.5, 2.0])
U = np.array([-0.06, 0.93, 1.0])
P_TRUE = np.array([1200.0, 8.0])


@pytest.fixture(scope="module")
def esm(slip):
    return AdaptiveController(slip, 1.2 * P_TRUE, predictor="exact")


def test_prediction_and_jacobian_match_reference(slip, esm):
    p = 1.2 * P_TRUE
    Xp, J, ok = esm.predict(X, U, p)
    assert ok
    ref = reference_stride(slip, X, U, p).X_next
    np.testing.assert_allclose(Xp, ref, rtol=1e-8)
    np.testing.assert_allclose(J, reference_jacobian(slip, X, U, p), rtol=2e-5, atol=1e-9)


def test_one_update_is_eq_3_8(slip):
    ctl = AdaptiveController(slip, 1.2 * P_TRUE, predictor="exact", gain=0.5)
    p0 = ctl.p
    X_next = reference_stride(slip, X, U, P_TRUE).X_next
    info = ctl.observe(X, U, X_next)
    assert info.status == UPDATED
    e = X_next - reference_stride(slip, X, U, p0).X_next
    expected = p0 + 0.5 * np.linalg.solve(reference_jacobian(slip, X, U, p0), e)
    np.testing.assert_allclose(ctl.p, expected, rtol=1e-5)
    np.testing.assert_allclose(info.error, e, atol=1e-8)
    np.testing.assert_allclose(info.p_after - info.p_before, info.step)


def test_repeated_updates_identify_true_parameters(slip):
    """Fixed stride, plant = scipy reference: ESM estimate -> true p (0.5**30 of 20 %)."""
    ctl = AdaptiveController(slip, 1.2 * P_TRUE, predictor="exact")
    X_next = reference_stride(slip, X, U, P_TRUE).X_next
    for _ in range(30):
        ctl.observe(X, U, X_next)
    np.testing.assert_allclose(ctl.p, P_TRUE, rtol=1e-6)


@pytest.mark.parametrize("config", list(CONFIGURATIONS))
def test_configurations(slip, config):
    ctl = AdaptiveController.from_config(config, slip, 1.2 * P_TRUE)
    predictor, deadbeat, adapt = CONFIGURATIONS[config]
    assert (ctl.predictor, ctl.deadbeat_map, ctl.adapt) == (predictor, deadbeat, adapt)


def test_nonadaptive_reports_but_never_updates(slip):
    ctl = AdaptiveController.from_config("nonadaptive", slip, 1.2 * P_TRUE)
    X_next = reference_stride(slip, X, U, P_TRUE).X_next
    info = ctl.observe(X, U, X_next)
    assert info.status == DISABLED
    assert np.all(np.isfinite(info.error)) and np.any(info.error != 0)
    np.testing.assert_array_equal(ctl.p, 1.2 * P_TRUE)


def test_update_false_does_not_change_estimate(esm):
    p = esm.p
    info = esm.observe(X, U, X + 0.01, update=False)
    assert info.status == DISABLED
    np.testing.assert_array_equal(esm.p, p)


@pytest.mark.parametrize("bad", [[np.nan, 2.0], [1.5, np.inf], [np.nan, np.nan]])
def test_nonfinite_measurement_is_skipped(slip, bad):
    ctl = AdaptiveController(slip, 1.2 * P_TRUE, predictor="exact")
    info = ctl.observe(X, U, bad)
    assert info.skipped and "measured" in info.status
    np.testing.assert_array_equal(ctl.p, 1.2 * P_TRUE)


def test_failed_prediction_is_skipped(slip):
    ctl = AdaptiveController(slip, 1.2 * P_TRUE, predictor="exact")
    u_bad = np.array([-0.06, 0.93, 1.0])
    info = ctl.observe([0.5, 2.0], u_bad, X)  # apex below touchdown height: no stride
    assert info.skipped and "prediction" in info.status
    assert np.all(np.isfinite(ctl.p))
    info = ctl.observe(X, [np.nan, 0.9, 1.0], X)
    assert info.skipped


class _StubPredictor:
    """Replaces the compiled predictor: fixed prediction and Jacobian."""

    backend = "stub"

    def __init__(self, X_pred, J, valid=1.0):
        self.X_pred, self.J, self.valid = np.asarray(X_pred, float), np.asarray(J, float), valid

    def __call__(self, X, u, p):
        return self.X_pred.copy(), self.J.copy(), self.valid


def _with_stub(slip, J, X_pred=(1.5, 2.0), **kw):
    ctl = AdaptiveController(slip, P_TRUE, predictor="approx", **kw)
    ctl._predict = _StubPredictor(X_pred, J)
    return ctl


def test_singular_jacobian_uses_damped_least_squares(slip):
    # rank 1: d has no effect; the step must be finite and only move k
    J = np.array([[1e-4, 0.0], [2e-4, 0.0]])
    ctl = _with_stub(slip, J)
    e = np.array([1e-3, 2e-3])  # in the range of J: k must grow by gain * 10 N/m (almost)
    info = ctl.observe(X, U, np.array([1.5, 2.0]) + e)
    assert info.status == DAMPED and info.damping > 0 and not np.isfinite(info.cond)
    assert np.all(np.isfinite(ctl.p))
    assert ctl.p[1] == P_TRUE[1]
    np.testing.assert_allclose(ctl.p[0] - P_TRUE[0], 0.5 * 10.0, rtol=1e-6)


def test_nearly_singular_jacobian_is_damped_not_huge(slip):
    J = np.array([[1e-4, 1e-2], [1e-4 * (1 + 1e-9), 1e-2]])  # condition ~1e9 in relative units
    ctl = _with_stub(slip, J)
    info = ctl.observe(X, U, np.array([1.5 + 1e-3, 2.0 - 1e-3]))
    assert info.status == DAMPED
    assert np.all(np.abs(info.step) <= 0.5 * np.maximum(P_TRUE, 1.0) + 1e-9)


@pytest.mark.parametrize("J", [np.zeros((2, 2)), np.full((2, 2), np.nan)])
def test_zero_or_nan_jacobian_is_skipped(slip, J):
    ctl = _with_stub(slip, J)
    info = ctl.observe(X, U, np.array([1.6, 2.1]))
    assert info.skipped and "Jacobian" in info.status
    np.testing.assert_array_equal(ctl.p, P_TRUE)


def test_step_cap_and_bounds(slip):
    J = np.eye(2) * 1e-6  # tiny sensitivity: a huge raw step
    ctl = _with_stub(slip, J, bounds=((1000.0, 1400.0), (5.0, 9.0)))
    info = ctl.observe(X, U, np.array([1.5 + 0.1, 2.0 + 0.1]))
    assert info.limited
    assert 1000.0 <= ctl.p[0] <= 1400.0 and 5.0 <= ctl.p[1] <= 9.0
    ctl2 = _with_stub(slip, J)
    ctl2.observe(X, U, np.array([1.5 - 0.1, 2.0 - 0.1]))  # pushes both down: capped at -50 %
    assert np.all(ctl2.p >= 0.5 * P_TRUE - 1e-9) and ctl2.p[0] > 0


@pytest.mark.parametrize(
    "kwargs, word",
    [({"p0": [0.0, 8.0]}, "p0[k]"), ({"p0": [1200.0, -1.0]}, "p0[d]"), ({"p0": [np.nan, 8.0]}, "p0"),
     ({"gain": 0.0}, "gain"), ({"gain": 1.5}, "gain"), ({"predictor": "foo"}, "predictor"),
     ({"deadbeat": "foo"}, "deadbeat"), ({"bounds": ((0, 1), (0, 1))}, "bounds"),
     ({"compiled": "yes"}, "compiled")],
)
def test_invalid_arguments(slip, kwargs, word):
    args = {"p0": P_TRUE, **kwargs}
    with pytest.raises(ValueError, match=word.replace("[", r"\[").replace("]", r"\]")):
        AdaptiveController(slip, **args)


def test_compiled_and_vm_predictors_agree(slip):
    from slipcas.backends.compiled import compiler

    try:
        compiler()
    except RuntimeError:
        pytest.skip("no C compiler")
    c = AdaptiveController(slip, P_TRUE, predictor="approx", compiled=True)
    v = AdaptiveController(slip, P_TRUE, predictor="approx", compiled=False)
    assert (c.backend, v.backend) == ("c", "vm")
    for a, b in zip(c.predict(X, U), v.predict(X, U)):
        np.testing.assert_allclose(a, b, rtol=1e-12)


def test_control_returns_deadbeat_for_estimate(slip):
    """The control reaches the goal on the deadbeat's map with the *estimated* p."""
    ctl = AdaptiveController(slip, 1.2 * P_TRUE, predictor="approx", deadbeat="approx")
    goal = np.array([1.55, 2.1])
    u = ctl.control(X, goal)
    np.testing.assert_allclose(slip.step(X, u, 1.2 * P_TRUE, approx=True), goal, rtol=1e-9)
    assert ctl.last_control["status"] == "ok"


def test_tdslip_estimate_converges(tdslip):
    p_true = np.array([4800.0, 9.0])
    ctl = AdaptiveController(tdslip, 1.2 * p_true, predictor="exact")
    Xt, ut = np.array([0.3, 1.5]), np.array([-0.35, 4.0, 0.09])
    X_next = reference_stride(tdslip, Xt, ut, p_true).X_next
    for _ in range(30):
        ctl.observe(Xt, ut, X_next)
    np.testing.assert_allclose(ctl.p, p_true, rtol=1e-6)
    assert isinstance(tdslip, slipcas.TdSlip)

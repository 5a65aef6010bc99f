"""TD-SLIP's constant hip-torque profile (the thesis' open-loop run, section 4.3): the exact
map and the scipy reference against this test suite's own polar solve_ivp stride
(tests/runlog_reference.py, which imports no slipcas map); the AAS refuses it."""
import math
import pickle

import numpy as np
import pytest
import runlog_reference as ref
from _running import robot_model

import slipcas
from slipcas.maps.reference import reference_stride

P = [ref.ROBOT["k"], ref.ROBOT["d"]]
CASES = [  # X, u: torque on through stance (t_f beyond liftoff) and switched off mid-stance
    ([0.27, 1.41], [-25 * math.pi / 180, 7.0, 10.0]),
    ([0.28, 1.3], [-0.35, 2.0, 0.04]),
    ([0.26, 1.6], [-0.40, -1.0, 1.0]),
]


@pytest.mark.parametrize("X, u", CASES)
def test_exact_map_and_reference_match_independent_stride(X, u):
    model = robot_model("constant")
    truth = ref.stride(X, u, ref.ROBOT, profile="constant")
    np.testing.assert_allclose(model.step(X, u, P), truth, rtol=0, atol=1e-9)
    np.testing.assert_allclose(reference_stride(model, X, u, P).X_next, truth, rtol=0, atol=1e-9)
    # the ramp model gives a different stride from the same controls
    assert np.max(np.abs(ref.stride(X, u, ref.ROBOT, profile="ramp") - truth)) > 1e-4


def test_open_loop_thesis_run_falls():
    """-25 deg and a constant 7 N m from the thesis' conditions: the model speeds up and
    falls within a few strides (the robot's 50 strides are not reproduced open loop)."""
    model = robot_model("constant")
    X = np.array([0.27, 1.41])
    n = 0
    with pytest.raises(slipcas.StepError):
        for n in range(10):
            X = model.step(X, [-25 * math.pi / 180, 7.0, 10.0], P)
    assert 1 <= n < 5


def test_profile_option_errors_and_identity():
    with pytest.raises(slipcas.ArgumentError, match="torque_profile must be one of"):
        slipcas.TdSlip(torque_profile="square")
    m = robot_model("constant")
    assert "torque_profile='constant'" in repr(m)
    with pytest.raises(AttributeError, match="fixed at construction"):
        m.torque_profile = "ramp"
    with pytest.raises(ValueError, match="no 'constant' torque profile"):
        m.approx_map()
    m2 = pickle.loads(pickle.dumps(m))
    assert m2.torque_profile == "constant"
    np.testing.assert_allclose(m.torque_samples([0.0, 0.05, 0.2], [0, 7.0, 0.1]), [7.0, 7.0, 0.0])
    assert m.torque_controls(np.arange(0, 0.1, 1e-3), np.full(100, 7.0), 0.1) == (7.0, 1.0)
    ramp = slipcas.TdSlip()
    assert repr(ramp) == "TdSlip(m=4.0, rho0=0.225, g=9.81)"
    tt = np.arange(0, 0.08, 1e-3)
    tau0, t_f = ramp.torque_controls(tt, 3.0 * (1 - tt / 0.09), 0.1)
    assert abs(tau0 - 3.0) < 1e-9 and abs(t_f - 0.09) < 1e-9

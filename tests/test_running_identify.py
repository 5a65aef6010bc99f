"""identify_running on logs from the independent reference generator (tests/runlog_reference.py:
polar solve_ivp, 1 kHz flights with 0.2 mm noise and quantisation): k and d within 1 %, 95 %
intervals covering the truth; the AAS-map fit's bias beside; options and failure paths."""
import json

import numpy as np
import pytest
import runlog_reference as ref
from _running import reference_run, robot_model

from slipcas.identification import RunLog, RunningIdentificationResult, identify_running
from slipcas.identification.running.stride_fit import ControlsError

TRUTH = np.array([ref.ROBOT["k"], ref.ROBOT["d"]])


def as_log(run, name, **drop):
    kw = dict(tau=run.tau, rho=run.rho, contact=run.contact)
    for k in drop:
        kw.pop(k)
    return RunLog.from_arrays(run.t, run.y, run.z, run.theta, name=name, **kw)


@pytest.fixture(scope="module")
def two_logs():
    return [as_log(reference_run(s, 15), f"ref{s}") for s in (10, 11)]


def test_two_reference_logs(two_logs, tmp_path):
    res = identify_running(two_logs, model=robot_model(), compare_approx=False)
    assert res.n_strides == 30 and res.n_logs == 2 and res.identified
    np.testing.assert_allclose(res.estimate, TRUTH, rtol=0.01)
    assert np.all((res.ci95[:, 0] <= TRUTH) & (TRUTH <= res.ci95[:, 1])), res.ci95
    assert res.verdict.startswith("identified")
    assert res.residuals.shape == (30, 2) and np.sqrt(np.mean(res.residuals[:, 0] ** 2)) < 0.3e-3
    back = RunningIdentificationResult.from_json(res.to_json(tmp_path / "r.json"))
    np.testing.assert_allclose(back.ci95, res.ci95)
    assert json.loads((tmp_path / "r.json").read_text())["units"]["k"] == "N/m"
    assert "k " in res.summary() and "N s/m" in res.summary()


@pytest.mark.slow
def test_forty_reference_logs_and_aas_bias():
    """40 seeded logs of 35 strides, each fitted alone."""
    model = robot_model()
    est, cover, bias = [], [], []
    for seed in range(40):
        res = identify_running(as_log(ref.make_run(seed=seed, strides=35), f"ref{seed}"), model=model)
        est.append(res.estimate)
        cover.append((res.ci95[:, 0] <= TRUTH) & (TRUTH <= res.ci95[:, 1]))
        bias.append([res.approx["k"], res.approx["d"]])
    err = np.array(est) / TRUTH - 1
    assert np.max(np.abs(err)) <= 0.01, np.max(np.abs(err), axis=0)
    assert np.all(np.mean(cover, axis=0) >= 0.9), np.mean(cover, axis=0)
    aas = np.mean(np.array(bias) / TRUTH - 1, axis=0)
    print(f"AAS map bias: k {100 * aas[0]:+.2f} %, d {100 * aas[1]:+.2f} %")
    assert np.all(np.abs(aas) > 10 * np.max(np.abs(err), axis=0))  # the AAS is biased, the exact map not


@pytest.mark.slow
def test_options_gain_and_bias_recovered():
    """A logged torque 10 % low and touchdown angles 0.01 rad off: the options find both."""
    runs = [reference_run(s, 30) for s in (12, 13)]
    logs = []
    for i, r in enumerate(runs):
        logs.append(RunLog.from_arrays(r.t, r.y, r.z, r.theta - 0.01, tau=r.tau / 1.1, rho=r.rho,
                                       contact=r.contact, name=f"off{i}"))
    res = identify_running(logs, model=robot_model(), torque_gain=True, angle_bias=True,
                           compare_approx=False)
    assert res.names == ["k", "d", "torque_gain", "angle_bias"]
    np.testing.assert_allclose(res.estimate[:2], TRUTH, rtol=0.01)
    # the angle bias also shifts the touchdown time found from the flight parabola (by about
    # rho0 sin(theta) 0.01 / zdot ~ 0.7 ms) and with it the torque ramp read from the log:
    # the gain comes out ~1.3 % high, outside its own interval (measured 1.114 +- 0.003)
    assert res.param("torque_gain")[0] == pytest.approx(1.1, rel=0.02)
    assert res.param("angle_bias")[0] == pytest.approx(0.01, abs=1e-3)


def test_failure_paths(two_logs):
    run = reference_run(10, 15)
    with pytest.raises(ControlsError, match="no tau column.*torque=\\(tau0"):
        identify_running(as_log(run, "notau", tau=None), model=robot_model(), compare_approx=False)
    with pytest.raises(ValueError, match="map must be 'exact' or 'approx'"):
        identify_running(two_logs, model=robot_model(), map="aas")
    with pytest.raises(ValueError, match="p0 must be"):
        identify_running(two_logs, model=robot_model(), p0=(-1, 2))
    with pytest.raises(ValueError, match="no running logs given"):
        identify_running([], model=robot_model())
    with pytest.raises(TypeError, match="cannot use a int as a running log"):
        identify_running([3], model=robot_model())


def test_controls_by_name_for_slip_and_tdslip(slip):
    """The controls come from the model's control names: SLIP's rho_td/rho_lo from the
    leg-length column, TD-SLIP's tau0/t_f from the torque samples (or given)."""
    import math

    from slipcas.estimation import ApexEstimate
    from slipcas.identification.running import RunStride
    from slipcas.identification.running.stride_fit import stride_controls

    est = ApexEstimate(X=np.array([1.3, 2.0]), cov=np.eye(2) * 1e-8, t_apex=0.0, var_t_apex=0.0,
                       y_apex=0.0, sigma=np.zeros(2), n_used=10)
    ts = np.arange(0, 0.1, 1e-3)

    def stride(rho, tau):
        return RunStride(apex=est, apex_next=est, t_td=0.1, t_b=0.15, t_lo=0.2, rho_min=0.8, theta_td=-0.2,
                         theta_lo=0.2, rho_td=rho, rho_lo=0.97 if rho == rho else math.nan,
                         t_stance_samples=ts, tau_samples=tau, i_td=0, i_lo=1, var_theta_td=1e-8,
                         var_rho=1e-9)

    u, cu = stride_controls(slip, stride(0.95, np.zeros(0)), with_cov=True)
    np.testing.assert_allclose(u, [-0.2, 0.95, 0.97])
    np.testing.assert_allclose(np.diag(cu), [1e-8, 1e-9, 1e-9])
    with pytest.raises(ControlsError, match=r"needs control\(s\) \['rho_td', 'rho_lo'\].*'rho \[m\]' column"):
        stride_controls(slip, stride(math.nan, np.zeros(0)), log="x.csv")
    td = robot_model()
    u = stride_controls(td, stride(math.nan, 4.0 * (1 - ts / 0.08) * (ts <= 0.08)))
    np.testing.assert_allclose(u, [-0.2, 4.0, 0.08], atol=1e-9)
    np.testing.assert_allclose(stride_controls(td, stride(math.nan, np.zeros(0)), torque=(7.0, 1.0)),
                               [-0.2, 7.0, 1.0])

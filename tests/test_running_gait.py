"""Gait metrics and stride events against the generating simulations' own values: the
independent reference (tests/runlog_reference.py) and the package's synthesizer."""
import numpy as np
import pytest
import runlog_reference as ref
from _running import reference_run, robot_model

from slipcas.identification import RunLog, gait, gait_metrics, segment_run, synthesize_run_log
from slipcas.identification.running import NoStrides


def truth_metrics(apex, td, lo, rho_b, rho0):
    T = np.diff(apex[:, 0])
    L = np.diff(apex[:, 1])
    st = lo - td
    return {"hop_frequency": 1 / T.mean(), "speed": L.sum() / T.sum(), "duty_cycle": st.sum() / T.sum(),
            "max_compression": 100 * np.mean((rho0 - rho_b) / rho0), "stride_length": L.mean(),
            "stance_time": st.mean(), "per_stride_duty": st / T, "per_stride_comp": 100 * (rho0 - rho_b) / rho0}


def check(gm, tr, n):
    assert len(gm.strides) == n
    for key in ("hop_frequency", "speed", "duty_cycle", "max_compression", "stride_length", "stance_time"):
        assert gm[key] == pytest.approx(tr[key], rel=0.01), key
    np.testing.assert_allclose(gm.column("duty_cycle"), tr["per_stride_duty"], rtol=0.01)
    np.testing.assert_allclose(gm.column("max_compression"), tr["per_stride_comp"], rtol=0.01)


@pytest.mark.parametrize("source", ["contact", "rho", "toe"])
def test_reference_run_gait(source):
    run = reference_run(4, 12)
    kw = dict(t=run.t, y=run.y, z=run.z, theta=run.theta, tau=run.tau)
    if source == "contact":
        kw["contact"] = run.contact
    if source in ("contact", "rho"):
        kw["rho"] = run.rho
    log = RunLog.from_arrays(kw.pop("t"), kw.pop("y"), kw.pop("z"), kw.pop("theta"), **kw, name="ref")
    seg = segment_run(log, ref.ROBOT["rho0"])
    s = run.stances
    tr = truth_metrics(run.apex, np.array([x.t_td for x in s]), np.array([x.t_lo for x in s]),
                       np.array([x.rho_b for x in s]), ref.ROBOT["rho0"])
    gm = gait_metrics(seg, m=ref.ROBOT["m"])
    if source == "toe":
        # the thesis' toe-height contact (z < rho0 cos theta) ends after the force liftoff,
        # once the leg is back at rho0 and has swung forward: stances run long (~8 % here)
        assert gm["hop_frequency"] == pytest.approx(tr["hop_frequency"], rel=1e-3)
        assert gm["speed"] == pytest.approx(tr["speed"], rel=1e-3)
        assert 0 < gm["duty_cycle"] / tr["duty_cycle"] - 1 < 0.15
        return
    check(gm, tr, run.n_strides)
    err = np.abs(np.array([x.apex.X for x in seg.strides]) - run.apex[:-1, 2:])
    assert np.all(err.max(axis=0) < [1e-4, 3e-3]), err.max(axis=0)
    np.testing.assert_allclose([x.theta_td for x in seg.strides], run.controls[:, 0], atol=5e-4)
    assert [e.kind for e in seg.excluded] == ["start", "stop"]


@pytest.mark.slow  # ~6 s: builds the robot's exact map, dense stride and gait Jacobians
def test_package_synthesizer_gait_and_json(tmp_path):
    syn = synthesize_run_log(robot_model(), [2350.0, 6.09], strides=8, seed=7)
    gm = gait(syn.run_log, rho0=0.225, m=2.58)
    ev = syn.events
    tr = truth_metrics(syn.apex, ev[:, 0], ev[:, 2], ev[:, 3], 0.225)
    check(gm, tr, 8)
    text = gm.to_json(tmp_path / "g.json")
    import json

    d = json.loads((tmp_path / "g.json").read_text())
    assert d["hop_frequency"] == pytest.approx(gm["hop_frequency"]) and d["units"]["hop_frequency"] == "Hz"
    assert len(d["strides"]) == 8 and "hop_frequency" in text


def test_fall_is_excluded_and_no_strides_raises():
    run = reference_run(5, 4, fall=True)
    log = RunLog.from_arrays(run.t, run.y, run.z, run.theta, tau=run.tau, contact=run.contact, name="fall")
    seg = segment_run(log, 0.225)
    assert len(seg.strides) == 4
    fall = [e for e in seg.excluded if e.kind == "fall"]
    assert len(fall) == 1 and "hip down to" in fall[0].reason and "samples" in fall[0].reason
    t = np.arange(0, 2, 1e-3)
    still = RunLog.from_arrays(t, 0 * t, 0.2 + 0 * t, -0.1 + 0 * t, name="still")
    with pytest.raises(NoStrides, match="still: sample 1: no strides found"):
        segment_run(still, 0.225)

"""RobotPlant: the true stride (leg mass, torque limit, servo error) and the measured apex."""
from __future__ import annotations

import math

import numpy as np
import pytest

import slipcas
from slipcas.control import AdaptiveController, DeadbeatLimits, simulate
from slipcas.control.plants import ApexNoise, Encoder, RobotPlant
from slipcas.control.simulation import outcome
from slipcas.control.simulation.robot import THESIS_TAU_MAX

X0, U, P = [0.3, 1.5], [-0.3, 3.0, 0.09], [4800.0, 8.0]


def test_defaults_are_the_thesis_robot(tdslip):
    plant = RobotPlant(tdslip, P, seed=0)
    # one torque-limit default: the plant clips where the deadbeat (and so every table) stops
    assert plant.tau_max == THESIS_TAU_MAX == DeadbeatLimits().resolved(tdslip).tau_max == 20.0
    assert isinstance(plant.sensor, Encoder)
    assert plant.sensor.rate == 1000.0 and plant.sensor.resolution == 0.2e-3
    assert plant.m_leg == 0.0 and np.all(plant.p == P)


def test_perfect_sensor_is_the_true_stride(tdslip):
    plant = RobotPlant(tdslip, P, tau_max=math.inf, sensor=None)
    X1 = plant(X0, U)
    assert np.allclose(X1, tdslip.step(X0, U, P), atol=1e-14)
    assert np.allclose(plant.last["X_true"], X1) and plant.last["saturated"] is False
    # the plant runs on from its true state, whatever measurement it is handed
    X2 = plant(X1 + 0.01, U)
    assert np.allclose(X2, tdslip.step(X1, U, P), atol=1e-14)
    assert len(plant.X_true) == 3 and plant.n == 2


def test_encoder_measurement_is_close_and_calibrated(tdslip):
    errs, sds = [], []
    for seed in range(12):
        plant = RobotPlant(tdslip, P, tau_max=math.inf, seed=seed)
        X = plant(X0, U)
        est = plant.last_estimate
        errs.append(X - plant.last["X_true"])
        sds.append(est.stderr)
    errs, sds = np.array(errs), np.array(sds)
    assert np.all(np.abs(errs[:, 0]) < 3e-4) and np.all(np.abs(errs[:, 1]) < 5e-3)
    assert np.all(np.abs(errs / sds) < 5)
    assert plant.last_estimate.n_used > 50  # ~0.1 s of ascent at 1 kHz


def test_seeded_and_reset(tdslip):
    a, b = RobotPlant(tdslip, P, seed=7, angle_error=(0.01, 0.005)), RobotPlant(tdslip, P, seed=7,
                                                                                 angle_error=(0.01, 0.005))
    xa, xb = a(X0, U), b(X0, U)
    assert np.array_equal(xa, xb)
    a.reset()
    assert np.array_equal(a(X0, U), xa)
    assert not np.array_equal(RobotPlant(tdslip, P, seed=8)(X0, U), xa)


def test_torque_saturation(tdslip):
    plant = RobotPlant(tdslip, P, tau_max=7.0, sensor=None)  # the thesis robot's open-loop torque
    X1 = plant(X0, [-0.3, 10.0, 0.09])
    assert plant.last["saturated"] is True and plant.last["u_applied"][1] == 7.0
    assert np.allclose(X1, tdslip.step(X0, [-0.3, 7.0, 0.09], P), atol=1e-14)
    plant(X1, [-0.3, -9.0, 0.09])
    assert plant.last["u_applied"][1] == -7.0


def test_angle_bias(tdslip):
    plant = RobotPlant(tdslip, P, tau_max=math.inf, angle_error=0.02, sensor=None)
    X1 = plant(X0, U)
    assert plant.last["u_applied"][0] == pytest.approx(U[0] + 0.02)
    assert np.allclose(X1, tdslip.step(X0, [U[0] + 0.02, U[1], U[2]], P), atol=1e-14)


def test_leg_mass_in_the_plant_only(slip):
    X, u, p = [1.5, 2.0], [-0.25, 0.97, 1.0], [1400.0, 8.0]
    plant = RobotPlant(slip, p, m_leg=0.15, sensor=ApexNoise(0.0, 0.0))
    assert plant.m_leg == 0.15 and slip.m_leg == 0.0
    X1 = plant(X, u)
    assert np.allclose(X1, slipcas.Slip(m_leg=0.15).step(X, u, p), atol=1e-12)
    assert np.max(np.abs(X1 - slip.step(X, u, p))) > 1e-3
    # the scipy reference plant agrees
    ref = RobotPlant(slip, p, m_leg=0.15, sensor=None, kind="reference")
    assert np.allclose(ref(X, u), X1, atol=1e-8)


def test_apex_noise_sensor(tdslip):
    plant = RobotPlant(tdslip, P, tau_max=math.inf, sensor=ApexNoise(0.002, 0.02), seed=1)
    X1 = plant(X0, U)
    assert np.allclose(plant.last_estimate.cov, np.diag([0.002**2, 0.02**2]))
    assert 0 < np.max(np.abs(X1 - plant.last["X_true"])) < 0.1


def test_too_few_flight_samples(tdslip):
    plant = RobotPlant(tdslip, P, tau_max=math.inf, sensor=Encoder(rate=30.0), seed=0)
    with pytest.raises(slipcas.SensorError, match="stride 0: too few flight samples for the apex fit"):
        plant(X0, U)
    plant = RobotPlant(tdslip, P, tau_max=math.inf, sensor=Encoder(dropout=0.99), seed=0)
    with pytest.raises(slipcas.SensorError, match="too few flight samples.*valid of"):
        plant(X0, U)


def test_bad_sensor_samples(tdslip):
    ok = RobotPlant(tdslip, P, tau_max=math.inf, sensor=Encoder(glitch=0.02), seed=2)
    X1 = ok(X0, U)
    assert ok.last_estimate.rejected.size > 0
    assert np.max(np.abs(X1 - ok.last["X_true"]) / [1e-3, 1e-2]) < 1
    bad = RobotPlant(tdslip, P, tau_max=math.inf, sensor=Encoder(glitch=0.45), seed=2)
    with pytest.raises(slipcas.SensorError, match="bad sensor samples, the apex fit refused them"):
        bad(X0, U)


def test_sensor_failure_ends_a_simulation(tdslip):
    ctl = AdaptiveController(tdslip, [4600.0, 10.0], predictor="approx", deadbeat="approx")
    plant = RobotPlant(tdslip, P, sensor=Encoder(rate=30.0), seed=0)
    res = simulate(ctl, plant, X0, goals=X0, strides=3)
    assert res.status == outcome.SENSOR_FAILED and "too few flight samples" in res.message


@pytest.mark.parametrize("kw, msg", [
    (dict(tau_max=0.0), "tau_max must be a positive number"),
    (dict(tau_max="big"), "tau_max must be a positive number"),
    (dict(angle_error=(0.0, -1.0)), "angle_error must be a bias"),
    (dict(angle_error=math.nan), "angle_error must be a bias"),
    (dict(sensor="encoder"), "sensor must be an Encoder, an ApexNoise or None"),
    (dict(kind="robot"), "kind must be 'exact' or 'reference'"),
    (dict(m_leg=-1.0), "m_leg must be a non-negative finite number"),
    (dict(p_true=[-1.0, 3.0]), r"p_true\[k\] \(spring, N/m\) must be positive"),
])
def test_bad_plant_arguments(tdslip, kw, msg):
    args = dict(p_true=P)
    args.update(kw)
    with pytest.raises(ValueError, match=msg):
        RobotPlant(tdslip, **args)


@pytest.mark.parametrize("kw, msg", [
    (dict(rate=0.0), "rate must be positive"), (dict(resolution=-1.0), "resolution must be a non-negative"),
    (dict(noise=math.inf), "noise must be a non-negative finite"), (dict(glitch=1.0), "glitch must be a probability"),
    (dict(dropout="x"), "dropout must be a non-negative number"),
])
def test_bad_encoder(kw, msg):
    with pytest.raises(ValueError, match=msg):
        Encoder(**kw)
    with pytest.raises(ValueError, match="sigma_z must be a non-negative"):
        ApexNoise(sigma_z=-1.0)


def test_bad_control_size(tdslip):
    with pytest.raises(ValueError, match="u must have 3 entries"):
        RobotPlant(tdslip, P)(X0, [0.1, 2.0])

"""Rounded time stamps (a logger writing ``millis()``) and the reasons of excluded spans.

The logs come from the package's independent generator (``synthesize_hop_log``: hops
integrated from the stance ODE, sampled with jitter, noise and encoder counts), written
with exact stamps and with the stamps a ``millis()`` logger stores (rounded down to the
ms).  The flight fits weight each sample by its effective variance
``sigma^2 + zdot^2 q^2/12``; the ms logs then identify within 1.3x the error of the exact
ones.  The stamp resolution is detected from the stamps; the apex standard error of the
weighted fit is checked against a Monte Carlo of rounded flights.
"""
import math

import numpy as np
import pytest

from slipcas.identification import HopLog, identify, synthesize_hop_log
from slipcas.identification.fit import _apex_stderr
from slipcas.identification.segmentation import (
    _ballistic,
    _classify,
    _flight_from,
    segment,
    stamp_resolution,
)

TRUTH = dict(k=2350.0, d=6.09, m=2.58)
RHO0, M_LEG = 0.225, 0.3
G = 9.81


def _logs(seed):
    """The same jittered 500 Hz drop with exact and with integer-ms stamps."""
    log = synthesize_hop_log(sample_rate=500.0, jitter=0.2e-3, seed=seed, m_leg=M_LEG, **TRUTH).log
    t_ms = np.floor(log.t * 1e3)
    keep = np.concatenate([[True], np.diff(t_ms) > 0])  # millis() can repeat a stamp
    return (HopLog.from_arrays(log.t, log.z, name=f"exact{seed}"),
            HopLog.from_arrays(t_ms[keep], log.z[keep], name=f"ms{seed}", time_unit="ms"))


def _error(res):
    return 100 * np.abs(np.array([res.k / TRUTH["k"], res.d / TRUTH["d"], res.m / TRUTH["m"]]) - 1)


def test_integer_ms_stamps_cost_at_most_1p3_times_the_exact_error():
    # seeds 0-3: before the effective-variance fit the ms log of seed 3 lost its first
    # (fastest) flight to the residual test, and the worst error was 1.34-1.38x
    exact, ms = [], []
    for seed in range(4):
        a, b = _logs(seed)
        ra, rb = identify([a], rho0=RHO0, m_leg=M_LEG), identify([b], rho0=RHO0, m_leg=M_LEG)
        assert ra.identified and rb.identified
        assert rb.n_strides == ra.n_strides  # no flight lost to the rounding
        exact.append(_error(ra))
        ms.append(_error(rb))
    ratio = np.max(ms, axis=0) / np.max(exact, axis=0)
    assert np.all(ratio <= 1.3), ratio


def test_stamp_resolution_is_detected():
    rng = np.random.default_rng(1)
    t = np.cumsum(0.002 + 0.2e-3 * rng.standard_normal(2000))  # jittered 500 Hz, s
    assert stamp_resolution(t) == 0.0  # exact float stamps
    assert stamp_resolution(np.unique(np.floor(t * 1e3)) * 1e-3) == pytest.approx(1e-3)
    assert stamp_resolution(np.unique(np.round(t * 1e6)) * 1e-6) == pytest.approx(1e-6)
    # epoch stamps in ms (float64 spacing 2.4e-7 s at 1.7e9 s)
    epoch = 1.734e9 + np.unique(np.floor(t * 1e3)) * 1e-3
    assert stamp_resolution(epoch) == pytest.approx(1e-3)
    # a regular clock: every difference equal, the samples are on the ticks
    assert stamp_resolution(np.arange(1000) * 1e-3) == 0.0
    assert stamp_resolution(np.array([0.0])) == 0.0
    assert stamp_resolution(np.array([])) == 0.0


def test_segmentation_detects_ms_stamps_and_keeps_every_flight():
    a, b = _logs(3)
    sa, sb = segment(a, RHO0), segment(b, RHO0)
    assert len(sb.strides) == len(sa.strides) == 5
    for x, y in zip(sa.strides, sb.strides):
        assert abs(x.h - y.h) < 2e-4 and abs(x.t_apex - y.t_apex) < 2e-3


def test_weighted_apex_standard_error_matches_rounded_flights():
    # Monte Carlo independent of the fit: flights leaving at 1.8 m/s, true sample times
    # jittered around 2 ms, stamps rounded down to the ms, 0.2 mm noise
    rng = np.random.default_rng(7)
    sigma, q, v0, T = 2e-4, 1e-3, 1.8, 2 * 1.8 / G
    dev, se, unweighted_fails = [], [], 0
    for _ in range(150):
        t_true = np.cumsum(0.002 + 0.2e-3 * rng.standard_normal(int(T / 0.002)))
        t_true = t_true[t_true < T - 0.002]
        z = 0.4 + v0 * t_true - 0.5 * G * t_true**2 + sigma * rng.standard_normal(t_true.size)
        stamps = np.floor(t_true * 1e3) * 1e-3
        keep = np.concatenate([[True], np.diff(stamps) > 0])
        t, z = stamps[keep], z[keep]
        f = _flight_from(t, z, np.arange(t.size), G, sigma, True, True, q)
        assert f is not None  # the rounded flight passes the flight tests
        dev.append(f.h - (0.4 + v0**2 / (2 * G)))
        se.append(f.h_se)
        unweighted_fails += _ballistic(t, z, G, sigma, 0.0).failed is not None
    ratio = np.std(dev) / np.sqrt(np.mean(np.square(se)))
    assert 0.8 < ratio < 1.25, ratio
    # the noise model without the stamp rounding rejects about a third of them (49 of 150)
    assert unweighted_fails > 30, unweighted_fails


def test_equal_weights_are_ordinary_least_squares():
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0, 0.3, 120))
    z = 0.3 + 1.2 * t - 0.5 * G * t**2 + 2e-4 * rng.standard_normal(t.size)
    f = _flight_from(t, z, np.arange(t.size), G, 2e-4, True, True, 0.0)
    s = t - t.mean()
    B, A = np.polyfit(s, z + 0.5 * G * s**2, 1)
    assert f.h == pytest.approx(A + B**2 / (2 * G), abs=1e-12)
    X = np.column_stack([np.ones_like(s), s])
    r = z + 0.5 * G * s**2 - X @ [A, B]
    cov = float(r @ r) / (t.size - 2) * np.linalg.inv(X.T @ X)
    grad = np.array([1.0, B / G])
    assert f.h_se == pytest.approx(math.sqrt(grad @ cov @ grad), rel=1e-9)


# -- every exclusion names its test and numbers ------------------------------------------
def _part(z_of_t, duration=0.6, fs=1000.0, noise=2e-4, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(0, duration, 1 / fs)
    z = z_of_t(t) + noise * rng.standard_normal(t.size)
    zf = z_of_t(t)
    return t, z, zf, np.gradient(zf, t)


def test_held_still_states_the_speed_test():
    t, z, zf, zdf = _part(lambda t: 0.4 + 0 * t)
    (e,) = _classify(t, z, zf, zdf, 0, t.size, RHO0, 2e-4, G, 0.0)
    assert e.kind == "held"
    assert "filtered speed below 0.03 m/s for 0.60 s" in e.reason


def test_resting_states_its_duration_against_a_stance():
    t, z, zf, zdf = _part(lambda t: 0.2 + 0 * t)
    (e,) = _classify(t, z, zf, zdf, 0, t.size, RHO0, 2e-4, G, 0.0)
    assert e.kind == "rest"
    assert "0.60 s below rho0 = 0.225 m, a stance lasts less than 0.25 s" in e.reason


def test_hand_lift_states_the_residual_test_and_the_free_curvature():
    t, z, zf, zdf = _part(lambda t: 0.3 + 0.25 * t)
    (e,) = _classify(t, z, zf, zdf, 0, t.size, RHO0, 2e-4, G, 0.0)
    assert e.kind == "lift" and e.reason.startswith("hand lift (+150 mm): not a flight: ")
    assert "residuals of the parabola of curvature -g = -9.81 m/s² are" in e.reason
    assert "sd rms, limit 2 sd (sd 0.2 mm noise)" in e.reason
    assert "free-fit curvature" in e.reason


def test_push_states_its_duration_limit():
    t, z, zf, zdf = _part(lambda t: 0.3 + 0.25 * t, duration=0.12)
    (e,) = _classify(t, z, zf, zdf, 0, t.size, RHO0, 2e-4, G, 1e-3)
    assert e.kind == "motion" and e.reason.startswith("pushed or not ballistic (0.12 s, shorter "
                                                      "than 0.2 s; +30 mm): not a flight: ")
    assert "sd 0.2 mm noise + 1 ms stamp rounding" in e.reason


def test_curvature_test_states_estimate_error_and_limit():
    rng = np.random.default_rng(2)
    t = np.linspace(0, 0.1, 100)
    z = 0.4 - 0.5 * 8.81 * (t - 0.05) ** 2 + 1e-4 * rng.standard_normal(t.size)
    why = _ballistic(t, z, G, 1e-3, 0.0).failed
    assert why.startswith("free-fit curvature -8.8")
    assert "m/s² differs from -g = -9.81 m/s² by" in why
    assert "more than 5 standard errors + 3 % of g (" in why


def test_fallback_apex_stderr_is_the_estimation_apex_fit():
    # flights the segmentation did not fit (no matching Flight) go through
    # slipcas.estimation.apex; with equal weights both give the OLS vertex error
    rng = np.random.default_rng(4)
    t = np.sort(rng.uniform(0, 0.3, 80))
    z = 0.3 + 1.2 * t - 0.5 * G * t**2 + 2e-4 * rng.standard_normal(t.size)
    se, s = _apex_stderr(t, z, np.arange(t.size), G)
    f = _flight_from(t, z, np.arange(t.size), G, 2e-4, True, True, 0.0)
    assert se == pytest.approx(f.h_se, rel=1e-9) and s == pytest.approx(f.rms * math.sqrt(80 / 78), rel=1e-9)
    assert all(math.isnan(v) for v in _apex_stderr(t, z, np.arange(4), G))

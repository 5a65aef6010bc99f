"""slipcas.estimation.apex_from_flight against seeded ballistic flights:
1 kHz, 0.2 mm quantisation, 0.2 mm noise; accuracy, calibrated covariance, outliers, and
every failure path with its message."""
import math

import numpy as np
import pytest

import slipcas
from slipcas.estimation import ApexEstimate, FlightFitError, NotBallistic, apex_from_flight

G = 9.81


def flight(rng, h=None, v=None, z_td=0.204, rate=1000.0, q=0.2e-3, noise=0.2e-3):
    """Samples of one thesis-robot flight from liftoff to touchdown at z_td (m)."""
    h = rng.uniform(0.25, 0.32) if h is None else h
    v = rng.uniform(1.2, 1.7) if v is None else v
    T = math.sqrt(2 * (h - z_td) / G)
    ta = rng.uniform(0, 1 / rate)
    t = np.arange(math.ceil((ta - T) * rate), math.floor((ta + T) * rate) + 1) / rate
    y0 = rng.uniform(0, 5)
    z = h - G / 2 * (t - ta) ** 2
    y = y0 + v * (t - ta)
    zq = np.round((z + rng.normal(0, noise, t.size)) / q) * q
    yq = np.round((y + rng.normal(0, noise, t.size)) / q) * q
    return t, yq, zq, np.array([h, v]), ta, y0


def test_accuracy_and_calibration_over_1000_flights():
    rng = np.random.default_rng(2026)
    err, nerr, terr = [], [], []
    for _ in range(1000):
        t, y, z, X, ta, _ = flight(rng)
        est = apex_from_flight(t, y, z, G)
        err.append(est.X - X)
        nerr.append((est.X - X) / est.stderr)
        terr.append((est.t_apex - ta) / math.sqrt(est.var_t_apex))
    err, nerr = np.array(err), np.array(nerr)
    rms = np.sqrt(np.mean(err**2, axis=0))
    assert rms[0] <= 0.1e-3, rms  # z: <= 0.1 mm (measured ~0.013 mm)
    assert rms[1] <= 1e-3, rms  # ydot: <= 1 mm/s (measured ~0.17 mm/s)
    var = nerr.var(axis=0)
    assert np.all((0.8 <= var) & (var <= 1.25)), var
    assert 0.8 <= np.var(terr) <= 1.25


def test_result_fields_and_given_noise():
    rng = np.random.default_rng(1)
    t, y, z, X, ta, y0 = flight(rng, h=0.28, v=1.4)
    est = apex_from_flight(t, y, z, G, sigma_y=0.21e-3, sigma_z=0.21e-3)
    assert isinstance(est, ApexEstimate)
    assert est.cov.shape == (2, 2) and est.cov[0, 1] == 0
    np.testing.assert_allclose(est.sigma, [0.21e-3, 0.21e-3])
    assert abs(est.y_apex - y0) < 1e-3 and abs(est.t_apex - ta) < 1e-3
    assert est.n_used == t.size and est.rejected.size == 0


def test_outliers_are_rejected():
    rng = np.random.default_rng(3)
    t, y, z, X, _, _ = flight(rng, h=0.28, v=1.4)
    clean = apex_from_flight(t, y, z, G)
    z = z.copy()
    y = y.copy()
    idx = [20, 21, 90, 150]
    z[idx] += [5e-3, 5e-3, -8e-3, 3e-3]  # encoder glitches
    y[60] += 0.01
    est = apex_from_flight(t, y, z, G)
    assert set(idx + [60]) <= set(est.rejected.tolist())
    assert abs(est.X[0] - X[0]) < 0.1e-3 and abs(est.X[1] - X[1]) < 2e-3
    assert abs(est.X[0] - clean.X[0]) < 3 * clean.stderr[0] + 1e-5


T = np.linspace(0, 0.1, 50)
Z = 0.3 - G / 2 * (T - 0.05) ** 2
Y = 1.4 * T


@pytest.mark.parametrize("args, kw, cls, words", [
    ((T[:5], Y[:5], Z[:5]), {}, FlightFitError, "only 5 flight sample(s)"),
    ((T, Y, np.r_[Z[:10], np.nan, Z[11:]]), {}, FlightFitError, "z[10] is nan"),
    ((T, np.r_[Y[:3], np.inf, Y[4:]], Z), {}, FlightFitError, "y[3] is inf"),
    ((np.r_[T[:7], T[5], T[8:]], Y, Z), {}, FlightFitError, "t is not strictly increasing: t[7]"),
    ((T, Y[:-1], Z), {}, FlightFitError, "y has 49 samples but t has 50"),
    ((T.reshape(5, 10), Y, Z), {}, FlightFitError, "t must be 1-D"),
    ((T, Y, ["a"] * 50), {}, FlightFitError, "z must be a 1-D array of numbers"),
    ((T, Y, Z), {"g": -9.81}, FlightFitError, "g must be a positive finite number"),
    ((T, Y, Z), {"sigma_z": 0.0}, FlightFitError, "sigma_z must be a positive"),
    ((T, Y, Z), {"max_reject": 1.5}, FlightFitError, "max_reject must be a fraction"),
    # a stance-like dip: not a parabola of curvature g
    ((T, Y, 0.2 + 0.01 * np.cos(2 * np.pi * T / 0.1)), {}, NotBallistic, "not a ballistic flight"),
    # units off: height in mm
    ((T, Y, 1e3 * Z), {}, NotBallistic, "not g = 9.81"),
    # systematic residuals far above a given noise level
    ((T, Y, Z + 3.5e-4 * np.sin(2 * np.pi * 40 * T)), {"sigma_z": 1e-4}, NotBallistic, "far above the given noise"),
])
def test_failure_paths(args, kw, cls, words):
    with pytest.raises(cls) as exc:
        apex_from_flight(*args, **kw)
    assert words in str(exc.value)
    assert isinstance(exc.value, slipcas.SlipcasError) and isinstance(exc.value, ValueError)


def test_too_many_outliers():
    rng = np.random.default_rng(5)
    t, y, z, _, _, _ = flight(rng, h=0.28, v=1.4)
    z = z.copy()
    z[::3] += 0.02
    with pytest.raises(NotBallistic, match="outliers of a ballistic flight"):
        apex_from_flight(t, y, z, G)

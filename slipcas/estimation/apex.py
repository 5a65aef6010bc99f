"""The apex state ``X = [z, ydot]`` of one flight from sampled hip positions.

In flight the hip is ballistic (conventions: ``ydd = 0``, ``zdd = -g``), so with the
curvature known, both coordinates are *linear* in two unknowns each:

- ``y(t) = y_c + ydot (t - t_c)``;
- ``z(t) + g (t - t_c)**2 / 2 = a + b (t - t_c)``, whose vertex is the apex:
  ``t_apex = t_c + b/g``, ``z_apex = a + b**2/(2 g)``

(``t_c``: the mean sample time, for conditioning).  Both are solved by least squares;
the noise level of each coordinate is estimated from its residuals (or given), which
also absorbs encoder quantisation (a uniform error of one count ``q`` adds ``q**2/12``
to the variance).  The covariance of ``X`` follows from the normal equations and the
first-order propagation of ``(a, b) -> z_apex``; ``y`` and ``z`` noise are taken as
independent, so ``cov`` is diagonal.

Robustness: samples whose residual exceeds ``reject`` robust standard deviations
(median absolute deviation) of the current fit are dropped and the fit repeated until
nothing changes; at most ``max_reject`` of the samples may go.  Afterwards the flight
must *be* a parabola of curvature ``g``: a free-curvature fit of the kept samples must
agree with ``g`` within ``curvature_tol`` (relative) or six standard errors, and the
residuals must not be systematic (their RMS at most ``1 + 5 sqrt(2/n)`` times a given
``sigma_z``); else :class:`NotBallistic`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from slipcas.errors import SlipcasError

__all__ = ["ApexEstimate", "FlightFitError", "NotBallistic", "apex_from_flight",
           "MIN_FLIGHT_SAMPLES"]

#: Fewest samples a flight fit accepts (two parameters per coordinate plus the noise).
MIN_FLIGHT_SAMPLES = 6
_MAD = 1.4826  # MAD -> standard deviation of a normal distribution


class FlightFitError(SlipcasError, ValueError):
    """The samples cannot give an apex estimate: too few, NaN/Inf, wrong shape, times
    not strictly increasing, bad options.  The message names the argument and sample."""


class NotBallistic(FlightFitError):
    """The samples are not a ballistic flight of curvature ``g`` (stance samples in the
    window, wrong units, a free-curvature fit disagreeing with ``g``)."""


@dataclass
class ApexEstimate:
    """An apex state estimated from one flight.

    Attributes
    ----------
    X : numpy.ndarray
        ``[z, ydot]`` at the apex (m, m/s).
    cov : numpy.ndarray
        ``(2, 2)`` covariance of ``X`` (m^2, m^2/s^2).
    t_apex : float
        Apex time, s (same clock as ``t``).
    var_t_apex : float
        Variance of ``t_apex``, s^2.
    y_apex : float
        Horizontal position at the apex, m.
    sigma : numpy.ndarray
        Noise level ``[sigma_y, sigma_z]`` used for the covariance, m.
    n_used : int
        Samples kept.
    rejected : numpy.ndarray
        Indices (into the inputs) of samples rejected as outliers.
    curvature : float
        Free-fit curvature of ``z`` (magnitude, m/s^2), the ballistic check.
    """

    X: np.ndarray
    cov: np.ndarray
    t_apex: float
    var_t_apex: float
    y_apex: float
    sigma: np.ndarray
    n_used: int
    rejected: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    curvature: float = math.nan

    @property
    def stderr(self) -> np.ndarray:
        """Standard errors of ``X`` (m, m/s)."""
        return np.sqrt(np.diag(self.cov))


def _as_samples(name: str, v, n: int | None) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise FlightFitError(f"{name} must be a 1-D array of numbers, got {type(v).__name__}") from None
    if a.ndim != 1:
        raise FlightFitError(f"{name} must be 1-D, got shape {a.shape}")
    if n is not None and a.size != n:
        raise FlightFitError(f"{name} has {a.size} samples but t has {n}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise FlightFitError(f"{name}[{bad[0]}] is {a[bad[0]]} (NaN/Inf samples are not allowed; "
                             f"drop them before the fit)")
    return a


def _positive(name: str, v) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        f = math.nan
    if not (math.isfinite(f) and f > 0):
        raise FlightFitError(f"{name} must be a positive finite number, got {v!r}")
    return f


def _lsq(A: np.ndarray, b: np.ndarray):
    """Least squares ``A x = b``: solution, (A^T A)^-1 and residuals."""
    AtA = A.T @ A
    inv = np.linalg.inv(AtA)
    x = inv @ (A.T @ b)
    return x, inv, b - A @ x


def _robust_fit(A, b, reject, max_out, sigma_given):
    """Fit with iterated residual rejection; returns (x, inv, resid, keep)."""
    keep = np.ones(b.size, bool)
    for _ in range(20):
        x, inv, _ = _lsq(A[keep], b[keep])
        r = b - A @ x
        s = sigma_given if sigma_given is not None else _MAD * np.median(np.abs(r[keep] - np.median(r[keep])))
        s = max(s, 1e-12 * max(1.0, float(np.max(np.abs(b)))))
        new = np.abs(r) <= reject * s
        if np.array_equal(new, keep):
            break
        keep = new
        if keep.sum() < max(MIN_FLIGHT_SAMPLES, b.size - max_out):
            return None
    return x, inv, r, keep


def apex_from_flight(
    t,
    y,
    z,
    g: float = 9.81,
    *,
    sigma_y: float | None = None,
    sigma_z: float | None = None,
    reject: float = 4.0,
    max_reject: float = 0.2,
    curvature_tol: float = 0.05,
) -> ApexEstimate:
    """Estimate the apex state ``[z, ydot]`` of one flight from its samples.

    Parameters
    ----------
    t : array_like (n,)
        Sample times, s, strictly increasing; all samples must be in flight (the apex
        itself need not be sampled: an ascending or descending part also works, with a
        larger covariance).
    y, z : array_like (n,)
        Horizontal and vertical hip positions, m.
    g : float
        Gravity, m/s^2 (the known curvature).
    sigma_y, sigma_z : float, optional
        Measurement noise standard deviations, m (including quantisation,
        ``q/sqrt(12)`` for a count ``q``).  Default: estimated from the residuals.
    reject : float
        Residuals beyond ``reject`` (robust) standard deviations are outliers.
    max_reject : float
        Largest fraction of samples that may be rejected.
    curvature_tol : float
        Relative disagreement of the free-fit curvature with ``g`` that is accepted
        (beyond six of its standard errors).

    Returns
    -------
    ApexEstimate

    Raises
    ------
    FlightFitError
        Fewer than :data:`MIN_FLIGHT_SAMPLES` samples, not 1-D, unequal lengths,
        NaN/Inf, times not strictly increasing, bad options (a ``ValueError``).
    NotBallistic
        More than ``max_reject`` outliers, or the samples are not a parabola of
        curvature ``g``.
    """
    g = _positive("g", g)
    reject = _positive("reject", reject)
    curvature_tol = _positive("curvature_tol", curvature_tol)
    if not 0 <= float(max_reject) < 1:
        raise FlightFitError(f"max_reject must be a fraction in [0, 1), got {max_reject!r}")
    sy = None if sigma_y is None else _positive("sigma_y", sigma_y)
    sz = None if sigma_z is None else _positive("sigma_z", sigma_z)
    t = _as_samples("t", t, None)
    n = t.size
    y = _as_samples("y", y, n)
    z = _as_samples("z", z, n)
    if n < MIN_FLIGHT_SAMPLES:
        raise FlightFitError(f"only {n} flight sample(s): the apex fit needs at least "
                             f"{MIN_FLIGHT_SAMPLES}")
    dt = np.diff(t)
    bad = np.flatnonzero(dt <= 0)
    if bad.size:
        j = int(bad[0]) + 1
        raise FlightFitError(f"t is not strictly increasing: t[{j}] = {t[j]:.9g} s after "
                             f"t[{j - 1}] = {t[j - 1]:.9g} s")
    tc = float(np.mean(t))
    s = t - tc
    A = np.column_stack([np.ones(n), s])
    max_out = int(math.floor(max_reject * n))
    fz = _robust_fit(A, z + 0.5 * g * s**2, reject, max_out, sz)
    fy = _robust_fit(A, y, reject, max_out, sy)
    for fit, what in ((fz, "z"), (fy, "y")):
        if fit is None:
            raise NotBallistic(f"more than {100 * max_reject:.0f} % of the {n} samples of {what} are "
                               f"outliers of a ballistic flight: is the window all flight?")
    (a, b), inv_z, rz, keep_z = fz
    (yc, v), inv_y, ry, keep_y = fy
    nz, ny = int(keep_z.sum()), int(keep_y.sum())
    s_z = sz if sz is not None else math.sqrt(float(rz[keep_z] @ rz[keep_z]) / max(nz - 2, 1))
    s_y = sy if sy is not None else math.sqrt(float(ry[keep_y] @ ry[keep_y]) / max(ny - 2, 1))

    # ballistic check: free curvature of the kept z samples
    sk = s[keep_z]
    Q = np.column_stack([np.ones(nz), sk, sk**2])
    try:
        c, inv_q, rq = _lsq(Q, z[keep_z])
    except np.linalg.LinAlgError:
        raise NotBallistic("the flight samples span too little time to fit a parabola") from None
    s_q = math.sqrt(float(rq @ rq) / max(nz - 3, 1))
    curv = -2.0 * float(c[2])
    curv_se = 2.0 * s_q * math.sqrt(float(inv_q[2, 2]))
    if abs(curv - g) > max(curvature_tol * g, 6.0 * curv_se):
        raise NotBallistic(f"the samples are not a ballistic flight: their curvature is "
                           f"{curv:.4g} m/s^2 (+- {curv_se:.2g}), not g = {g:g} m/s^2 (stance samples "
                           f"in the window, or units off?)")
    if sz is not None:
        rms = math.sqrt(float(rz[keep_z] @ rz[keep_z]) / nz)
        if rms > sz * (1.0 + 5.0 * math.sqrt(2.0 / nz)):
            raise NotBallistic(f"z residuals {rms:.3g} m rms are far above the given noise "
                               f"sigma_z = {sz:.3g} m: the samples are not a ballistic flight")

    t_apex = tc + b / g
    h = a + b * b / (2 * g)
    cov_ab = s_z**2 * inv_z
    jac = np.array([1.0, b / g])
    var_h = float(jac @ cov_ab @ jac)
    var_v = s_y**2 * float(inv_y[1, 1])
    var_t = float(cov_ab[1, 1]) / g**2
    y_apex = yc + v * (t_apex - tc)
    rejected = np.flatnonzero(~(keep_z & keep_y))
    return ApexEstimate(X=np.array([h, v]), cov=np.diag([var_h, var_v]), t_apex=float(t_apex),
                        var_t_apex=var_t, y_apex=float(y_apex), sigma=np.array([s_y, s_z]),
                        n_used=min(nz, ny), rejected=rejected, curvature=curv)

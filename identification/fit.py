"""``identify()``: k, d, m from vertical-hop logs, on what the heights can determine.

What the data determine
-----------------------
The stride model (:mod:`.hop_model`) depends on the parameters only through

- ``kappa = k/m`` (1/s^2) and ``delta = d/m`` (1/s), which set the stance (4.1)-(4.2), and
- the liftoff velocity ratio ``r = m/(m + m_leg)`` of the stopper collision (4.3).

Heights alone therefore determine ``k/m``, ``d/m`` and ``r``; absolute ``k``, ``d``,
``m`` need one mass in kg.  The fit estimates the logarithms

    phi = [log(k/m), log(d/m), log(m/m_leg)]        (log(m/m_leg) = logit r)

(``phi[2]`` is dropped when ``m_leg = 0``: then ``r = 1`` exactly) and maps them to
absolute values with the given mass:

- ``m_leg`` given (kg, optionally with a standard deviation): ``log m = phi[2] + log m_leg``;
- ``m`` given: ``log m`` is the given value;

and ``log k = phi[0] + log m``, ``log d = phi[1] + log m``.  These maps are linear in
the logs, so the covariance of ``[log k, log d, log m]`` follows exactly from the
Gauss-Newton covariance of ``phi`` and the variance ``(sd/value)^2`` of the log of the
given mass (first-order delta method for that relative sd).  95 % intervals are
``exp(log x -+ t_0.975 se(log x))`` with the Student-t quantile of the fit's degrees of
freedom: intervals of positive quantities stay positive (``d`` never below zero) and a
10 % uncertain leg mass widens the absolute intervals by the same 10 % while leaving
those of ``k/m``, ``d/m`` and ``r`` unchanged.

Residuals (model minus measurement, m), for every stride ``h_n -> h_{n+1}``:

- ``fit="heights"``: next apex ``h_next(h_n) - h_{n+1}`` and, with ``use_bottom=True``,
  bottom ``z_bottom(h_n) - z_b,n`` (thesis Tables 4.1 and 4.2), the two groups weighted
  by the inverse of their spread after a first solve (two-stage weighted least squares);
- ``fit="trajectory"``: the model height at every raw sample between the two apexes.

Solver: bounded Levenberg-Marquardt (:mod:`.lm`, Gauss-Newton Hessian) on one call that
returns the residuals and their exact Jacobian; the heights residuals are evaluated in
fixed chunks of :data:`CHUNK` strides by a CasADi Function compiled to native code once per
machine (:mod:`slipcas.backends.compiled`; CasADi's virtual machine without a C compiler), so no
graph is built per log.  Gauss-Newton covariance ``s^2 (J^T J)^-1`` with
``s^2 = SSR/(n - p)``.  ``solver="ipopt"`` (``casadi.nlpsol``, exact Hessian) and
``solver="scipy"`` (``least_squares``, trf) solve the very same problem.

Verdict
-------
A fit that cannot be trusted is reported as **not identified**, with every reason
(the numbers are kept for diagnosis): the solver did not converge (Ipopt's
"Solved_To_Acceptable_Level" counts as not converged), a parameter at a bound of the
search box, the model failing a stride at the optimum, fewer than :data:`MIN_STRIDES`
strides, apex residuals far above the noise level that the flight parabolas show
(:data:`NOISE_RATIO_MAX`), a single stride far off (:data:`OUTLIER_SD`), or implausible
values (see :func:`_checks`).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Iterable, Union

import casadi as ca
import numpy as np
from scipy import stats

from slipcas.arguments import ArrayLike
from slipcas.backends.evaluation import evaluator
from slipcas.estimation.apex import MIN_FLIGHT_SAMPLES, FlightFitError, apex_from_flight
from slipcas.vocabulary import Compiled, check_compiled, warn_deprecated

from . import hop_model
from .lm import levenberg_marquardt
from .log_io import HopLog, HopLogError, as_hop_logs, log_origin
from .result import IdentificationResult, assess_labels
from .segmentation import Segmentation, segment, stamp_resolution

__all__ = ["identify", "Problem", "build_problem", "FITS", "SOLVERS", "PHI_NAMES",
           "MIN_STRIDES", "NOISE_RATIO_MAX", "OUTLIER_SD", "PHI_BOUNDS"]

FITS = ("heights", "trajectory")
SOLVERS = ("lm", "ipopt", "scipy")
LogLike = Union[str, Path, HopLog, Any]
RESIDUAL_SCALE = 1e-3  # m: the Ipopt objective is in mm^2
#: Names of the fitted log-parameters.
PHI_NAMES = ("log(k/m)", "log(d/m)", "log(m/m_leg)")
#: Search box of ``[k/m (1/s^2), d/m (1/s), m/m_leg]``; a solution on it is not identified.
PHI_BOUNDS = ((1.0, 1e7), (1e-6, 1e4), (1e-3, 1e4))
#: Fewer strides than this give verdict "not identified".
MIN_STRIDES = 3
#: Apex residuals with an rms above this multiple of the noise level expected from the
#: flight parabolas give verdict "not identified".
NOISE_RATIO_MAX = 3.0
#: A stride whose apex residual exceeds this many expected standard deviations is an outlier.
OUTLIER_SD = 6.0
#: Plausible range of ``m/m_leg`` (r from 0.02 to 0.998).
MASS_RATIO_PLAUSIBLE = (0.02, 500.0)
#: Largest plausible damping ratio ``d / (2 sqrt(k m))``.
ZETA_PLAUSIBLE = 0.9
#: Largest plausible relative mismatch between model and measured stance durations.
STANCE_TIME_MISMATCH = 0.3
#: A ratio whose 95 % interval spans more than this factor is not determined by the data.
RATIO_SPAN_MAX = 3.0


#: Grid of the initial guess: multiples of the stance-time estimate of k/m, damping
#: ratios, and the number of strides (spread over the data) it is evaluated on.
GRID_KAPPA = np.array([0.9, 0.95, 1.0, 1.05, 1.1])
GRID_ZETA = np.geomspace(1e-3, 0.5, 14)
GRID_STRIDES = 16


@lru_cache(maxsize=None)
def _grid_function(liftoff: str) -> ca.Function:
    """The stride map over the whole initial-guess grid (one fixed size, built once;
    evaluated like the residual chunks, through :func:`slipcas.backends.evaluator`)."""
    f = hop_model.stride_function(liftoff).map(GRID_KAPPA.size * GRID_ZETA.size * GRID_STRIDES)
    ins = f.mx_in()
    return ca.Function(f"{f.name()}_grid", ins, f.call(ins)[:3], f.name_in(), f.name_out()[:3])


# -- residual Functions ------------------------------------------------------------------
def _model_args(phi, c2, fit_r: bool):
    """``theta`` and ``c`` of :mod:`.hop_model` in ratio form: ``[k/m, d/m, 1]`` and a leg
    mass ``1/rho`` (per kg of body) that gives the same ``r = rho/(1+rho)``."""
    theta = ca.vertcat(ca.exp(phi[0]), ca.exp(phi[1]), 1)
    m_leg_rel = ca.exp(-phi[2]) if fit_r else 0
    return theta, ca.vertcat(c2[0], m_leg_rel, c2[1])


#: Strides per call of the chunked heights Functions (padded): one Function serves every
#: number of strides, so no CasADi graph is built per log.
CHUNK = 32


@lru_cache(maxsize=None)
def _heights_chunk(liftoff: str, fit_r: bool, with_jac: bool) -> ca.Function:
    """``(phi[3], H[1, CHUNK], c2=[rho0, g]) -> (z_bottom, h_next, valid[, dz_bottom/dphi,
    dh_next/dphi])`` for :data:`CHUNK` strides."""
    phi = ca.MX.sym("phi", 3)
    H = ca.MX.sym("H", 1, CHUNK)
    c2 = ca.MX.sym("c", 2)
    theta, c = _model_args(phi, c2, fit_r)
    zb, hn, valid = hop_model.stride_function(liftoff).map(CHUNK)(H, theta, c)[:3]
    outs, names = [zb.T, hn.T, valid.T], ["z_bottom", "h_next", "valid"]
    if with_jac:
        outs += [ca.jacobian(zb.T, phi), ca.jacobian(hn.T, phi)]
        names += ["J_bottom", "J_next"]
    return ca.Function(f"heights_chunk{'_jac' if with_jac else ''}", [phi, H, c2], outs,
                       ["phi", "H", "c"], names)


def _evaluate(f: ca.Function, compiled: Compiled):
    """``f`` as :func:`slipcas.backends.evaluator` evaluates it: compiled to native code
    (built once per machine and cached on disk, about 3x faster per call than the CasADi
    virtual machine) when ``compiled`` allows it; these Functions are cheap to compile."""
    return evaluator(f, compiled, cheap=True)


#: what reading or setting the former module flag ``COMPILE`` says
_COMPILE_DEPRECATED = "slipcas.identification.fit.COMPILE is deprecated: pass compiled=True/False/'auto' to identify()"


def __getattr__(name: str):
    if name == "COMPILE":
        warn_deprecated(_COMPILE_DEPRECATED)
        return True
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _compiled_choice(compiled) -> Compiled:
    """``compiled`` checked; a ``COMPILE`` flag a caller set on this module still counts."""
    flag = globals().get("COMPILE")
    if flag is not None:
        warn_deprecated(_COMPILE_DEPRECATED, stacklevel=4)
        if compiled == "auto":
            compiled = "auto" if flag else False
    return check_compiled(compiled)


@lru_cache(maxsize=None)
def _events_chunk(liftoff: str) -> ca.Function:
    """:func:`.hop_model.events_function` mapped over :data:`CHUNK` strides."""
    return hop_model.events_function(liftoff).map(CHUNK)


@lru_cache(maxsize=None)
def _heights_functions(n: int, use_bottom: bool, liftoff: str, fit_r: bool):
    """``(phi[3], H, ZB, HN, c2=[rho0, g], W=[w_apex, w_bottom]) -> r`` and ``-> (r, J, valid)``."""
    phi = ca.MX.sym("phi", 3)
    H, ZB, HN = ca.MX.sym("H", 1, n), ca.MX.sym("ZB", 1, n), ca.MX.sym("HN", 1, n)
    c2, W = ca.MX.sym("c", 2), ca.MX.sym("W", 2)
    theta, c = _model_args(phi, c2, fit_r)
    zb, hn, valid = hop_model.stride_function(liftoff).map(n)(H, theta, c)[:3]
    r = W[0] * (hn - HN).T
    if use_bottom:
        r = ca.vertcat(r, W[1] * (zb - ZB).T)
    ins, names = [phi, H, ZB, HN, c2, W], ["phi", "H", "ZB", "HN", "c", "W"]
    f = ca.Function("heights_residuals", ins, [r, valid.T], names, ["r", "valid"])
    fj = ca.Function("heights_residuals_jac", ins, [r, ca.jacobian(r, phi), ca.mmin(valid)],
                     names, ["r", "J", "valid"])
    return f, fj


@lru_cache(maxsize=None)
def _trajectory_functions(n: int, ns: int, idx: tuple, liftoff: str, fit_r: bool):
    """``(phi, H[n], TAU[ns], Z[ns], c2) -> r`` (sample j in stride idx[j]) and ``(r, J, valid)``."""
    phi = ca.MX.sym("phi", 3)
    H = ca.MX.sym("H", 1, n)
    TAU, Z = ca.MX.sym("TAU", 1, ns), ca.MX.sym("Z", 1, ns)
    c2 = ca.MX.sym("c", 2)
    theta, c = _model_args(phi, c2, fit_r)
    ev, valid = hop_model.events_function(liftoff).map(n)(H, theta, c)
    sel = list(idx)
    zs = hop_model.sample_function().map(ns)(TAU, H[0, sel], ev[:, sel], c)
    r = (zs - Z).T
    ins, names = [phi, H, TAU, Z, c2], ["phi", "H", "TAU", "Z", "c"]
    f = ca.Function("trajectory_residuals", ins, [r, valid.T], names, ["r", "valid"])
    fj = ca.Function("trajectory_residuals_jac", ins, [r, ca.jacobian(r, phi), ca.mmin(valid)],
                     names, ["r", "J", "valid"])
    return f, fj


# -- mass specifications -----------------------------------------------------------------
def _mass_spec(name: str, v, allow_zero: bool) -> tuple[float, float] | None:
    """``None``, a value or ``(value, sd)`` (kg) -> ``(value, sd)``; ValueError naming ``name``."""
    if v is None:
        return None
    if isinstance(v, (tuple, list, np.ndarray)):
        if len(v) != 2:
            raise ValueError(f"{name} must be a value or (value, sd) in kg, got {v!r}")
        val, sd = (float(x) for x in v)
    else:
        try:
            val, sd = float(v), 0.0
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a number of kg or (value, sd), got {v!r}") from None
    if not math.isfinite(val) or val < 0 or (val == 0 and not allow_zero):
        raise ValueError(f"{name} must be {'>= 0' if allow_zero else 'positive'} and finite "
                         f"(kg), got {val!r}")
    if not (math.isfinite(sd) and sd >= 0):
        raise ValueError(f"{name} standard deviation must be >= 0 and finite (kg), got {sd!r}")
    if val == 0 and sd > 0:
        raise ValueError(f"{name} = 0 cannot have a standard deviation ({sd!r}): a leg of no "
                         f"mass is exact")
    return val, sd


# -- logs --------------------------------------------------------------------------------
def _coerce_logs(logs, read_options: dict) -> list[HopLog]:
    """Every log as :class:`HopLog` (:func:`.log_io.as_hop_logs`); array logs without a
    name are called ``logs[i]`` so excluded spans and strides can be traced back."""
    try:
        hop_logs = as_hop_logs(logs, **read_options)
    except TypeError as exc:
        raise ValueError(f"logs: {exc}") from None
    if isinstance(logs, (list, tuple)) and len(hop_logs) > 1:
        for i, lg in enumerate(hop_logs):
            if lg.path in ("<arrays>", "<synthetic>", "<DataFrame>"):
                lg.path = f"logs[{i}] {lg.path}"
    return hop_logs


def _segment(log: HopLog, rho0: float, cutoff: float, min_hop: float, g: float) -> Segmentation:
    return segment(log, rho0, cutoff=cutoff, min_hop=min_hop, g=g)


# -- noise level from the flight parabolas -----------------------------------------------
def _apex_stderr(t: np.ndarray, z: np.ndarray, sel: np.ndarray, g: float) -> tuple[float, float]:
    """Standard error (m) of a flight's apex height and the residual std (m) of its raw
    samples ``sel``: :func:`slipcas.estimation.apex.apex_from_flight` on the samples as
    they are (no rejection, no curvature test: the segmentation has made both)."""
    if sel.size < MIN_FLIGHT_SAMPLES:
        return math.nan, math.nan
    try:
        est = apex_from_flight(t[sel], np.zeros(sel.size), z[sel], g, reject=1e9,
                               curvature_tol=1e9)
    except FlightFitError:
        return math.nan, math.nan
    return float(est.stderr[0]), float(est.sigma[1])


def _flight_of(seg, t_apex: float):
    """The segmentation's flight whose apex is at ``t_apex`` (s), or None."""
    flights = getattr(seg, "flights", None)
    if not flights:
        return None
    f = min(flights, key=lambda f: abs(f.t_apex - t_apex))
    return f if abs(f.t_apex - t_apex) < 1e-6 else None


def _flight_samples(seg, t_apex: float, rho0: float) -> np.ndarray:
    """Indices of the raw samples of the flight whose apex is at ``t_apex`` (s)."""
    t, z = seg.log.t, seg.log.z
    f = _flight_of(seg, t_apex)
    if f is not None:
        sel = np.arange(f.i0, f.i1)
        out = getattr(seg, "outliers", None)
        return np.setdiff1d(sel, out) if out is not None and len(out) else sel
    i = int(np.clip(np.searchsorted(t, t_apex), 0, t.size - 1))
    lo = hi = i
    while lo > 0 and z[lo - 1] > rho0:
        lo -= 1
    while hi < t.size - 1 and z[hi + 1] > rho0:
        hi += 1
    return np.arange(lo + 1, hi)


def _apex_noise(seg, t_apex: float, rho0: float, g: float) -> tuple[float, float]:
    """Standard error of the apex height at ``t_apex`` and the raw-sample residual std (m).

    A flight of the segmentation carries both from its own fit, which weights every
    sample by its effective variance when the stamps are rounded (the height error
    ``zdot dt`` of a stamp error ``dt`` is largest near touchdown and liftoff); other
    flights are fitted here with equal weights.
    """
    f = _flight_of(seg, t_apex)
    if f is not None and math.isfinite(getattr(f, "h_se", math.nan)):
        return float(f.h_se), float(f.rms)
    return _apex_stderr(seg.log.t, seg.log.z, _flight_samples(seg, t_apex, rho0), g)


@dataclass
class Problem:
    """The least-squares problem behind :func:`identify`.

    The free parameters ``x`` are the entries :attr:`free` of
    ``phi = [log(k/m), log(d/m), log(m/m_leg)]``; ``residuals(x)``, ``jacobian(x)`` and
    :meth:`bounds` are public so other solvers (``scipy.optimize.least_squares``) can be
    run on the very same residuals.
    """

    segmentations: list
    rho0: float
    g: float
    use_bottom: bool
    fit: str
    liftoff: str
    fit_r: bool
    m_leg: tuple | None = None
    m: tuple | None = None
    weights: np.ndarray = field(default_factory=lambda: np.ones(2))
    #: how the residual Functions are evaluated (:func:`slipcas.backends.evaluator`)
    compiled: Compiled = "auto"

    def __post_init__(self) -> None:
        st = [s for seg in self.segmentations for s in seg.strides]
        self.strides = st
        #: the read and segmentation options the logs were read with (set by identify)
        self.read_options: dict[str, Any] = {}
        self.segment_options: dict[str, float] = {}
        self.stride_log = [seg.log.path for seg in self.segmentations for _ in seg.strides]
        self.H = np.array([s.h for s in st])
        self.ZB = np.array([s.z_bottom for s in st])
        self.HN = np.array([s.h_next for s in st])
        self.c2 = np.array([self.rho0, self.g])
        self.free = (0, 1, 2) if self.fit_r else (0, 1)
        n = len(st)
        n_chunks = max(-(-n // CHUNK), 1)
        Hp = np.full(n_chunks * CHUNK, self.H[0] if n else self.rho0 + 0.1)
        Hp[:n] = self.H
        self._H_chunks = Hp.reshape(n_chunks, 1, CHUNK)
        if self.fit == "heights":
            self._data = [self.H, self.ZB, self.HN, self.c2, self.weights]
        else:
            tau, zz, idx = [], [], []
            i = 0
            for seg in self.segmentations:
                for s in seg.strides:
                    sl = slice(s.i_apex, s.i_next + 1)
                    tt = seg.log.t[sl]
                    tau.append(tt - s.t_apex)
                    zz.append(seg.log.z[sl])
                    idx.extend([i] * len(tt))
                    i += 1
            self.TAU, self.Z = np.concatenate(tau), np.concatenate(zz)
            self.sample_stride = np.array(idx)
            self._data = [self.H, self.TAU, self.Z, self.c2]

    # -- sizes and parameters -----------------------------------------------------------
    @property
    def n_residuals(self) -> int:
        if self.fit == "trajectory":
            return int(self.TAU.size)
        return len(self.H) * (2 if self.use_bottom else 1)

    @property
    def n_free(self) -> int:
        return len(self.free)

    def full_phi(self, x: ArrayLike) -> np.ndarray:
        """``phi`` (3) from the free parameters (``log(m/m_leg) = inf`` when ``m_leg = 0``)."""
        phi = np.full(3, np.inf)
        phi[list(self.free)] = x
        return phi

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of the free parameters (:data:`PHI_BOUNDS`, in logs)."""
        b = np.log(np.array(PHI_BOUNDS))[list(self.free)]
        return b[:, 0], b[:, 1]

    def _phi_in(self, x) -> np.ndarray:
        phi = np.zeros(3)
        phi[list(self.free)] = x
        return phi

    # -- residuals --------------------------------------------------------------------------
    def _strides_at(self, x, with_jac: bool):
        """Model ``z_bottom, h_next, valid`` (and their ``phi`` Jacobians) of every stride."""
        f = _evaluate(_heights_chunk(self.liftoff, self.fit_r, with_jac), self.compiled)
        phi = self._phi_in(x)
        outs = [f(phi, Hc, self.c2) for Hc in self._H_chunks]
        n = len(self.H)
        k = 5 if with_jac else 3
        return [np.concatenate([np.asarray(o[i]).reshape(CHUNK, -1) for o in outs])[:n]
                for i in range(k)]

    def _heights_rj(self, x, with_jac: bool):
        zb, hn, v, *J = self._strides_at(x, with_jac)
        w = self.weights
        parts = [w[0] * (hn.ravel() - self.HN)]
        if self.use_bottom:
            parts.append(w[1] * (zb.ravel() - self.ZB))
        r = np.concatenate(parts)
        if not with_jac:
            return r, None, v.ravel() > 0.5
        Jz, Jh = J
        Js = [w[0] * Jh] + ([w[1] * Jz] if self.use_bottom else [])
        return r, np.vstack(Js)[:, list(self.free)], v.ravel() > 0.5

    def residuals(self, x: ArrayLike) -> np.ndarray:
        """Weighted residuals (m) at the free parameters ``x``."""
        if self.fit == "heights":
            return self._heights_rj(x, False)[0]
        return np.asarray(self._f(self._phi_in(x), *self._data)[0]).ravel()

    def jacobian(self, x: ArrayLike) -> np.ndarray:
        """Exact Jacobian of :meth:`residuals` with respect to ``x``."""
        if self.fit == "heights":
            return self._heights_rj(x, True)[1]
        J = np.asarray(self._fj(self._phi_in(x), *self._data)[1])
        return J[:, list(self.free)]

    def residuals_and_jacobian(self, x: ArrayLike) -> tuple[np.ndarray, np.ndarray, bool]:
        """``(r, J, valid)`` in one evaluation; ``valid`` if the model completes every stride."""
        if self.fit == "heights":
            r, J, v = self._heights_rj(x, True)
            return r, J, bool(v.all())
        r, J, v = self._fj(self._phi_in(x), *self._data)
        return (np.asarray(r).ravel(), np.asarray(J)[:, list(self.free)], float(v) > 0.5)

    def valid(self, x: ArrayLike) -> np.ndarray:
        """Per-stride validity flags of the model at ``x``."""
        return self._strides_at(x, False)[2].ravel() > 0.5

    def model_theta(self, x: ArrayLike) -> tuple[np.ndarray, float]:
        """``([k/m, d/m, 1], m_leg/m)``: :mod:`.hop_model` arguments per kg of body mass."""
        phi = self.full_phi(x)
        return np.array([math.exp(phi[0]), math.exp(phi[1]), 1.0]), (
            math.exp(-phi[2]) if self.fit_r else 0.0)

    def stride_heights(self, x: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Model ``(z_bottom, h_next)`` (m) of every stride at the free parameters ``x``."""
        zb, hn, _ = self._strides_at(x, False)
        return zb.ravel(), hn.ravel()

    def stance_times(self, x: ArrayLike) -> np.ndarray:
        """Model touchdown-to-back-at-rho0 time of every stride (s)."""
        theta, ml = self.model_theta(x)
        f = _events_chunk(self.liftoff)
        ev = np.hstack([np.asarray(f(Hc, theta, [self.rho0, ml, self.g])[0])
                        for Hc in self._H_chunks])[:, :len(self.H)]
        return ev[1] + ev[4]

    @property
    def _f(self):
        """Full-size residual Function (Ipopt; the trajectory fit)."""
        return self._functions()[0]

    @property
    def _fj(self):
        return self._functions()[1]

    def _functions(self):
        n = len(self.H)
        if self.fit == "heights":
            return _heights_functions(n, self.use_bottom, self.liftoff, self.fit_r)
        return _trajectory_functions(n, len(self.TAU), tuple(self.sample_stride.tolist()),
                                     self.liftoff, self.fit_r)

    def set_group_weights(self, x: ArrayLike) -> np.ndarray:
        """Weight apex and bottom residuals by the inverse of their group standard deviation
        at ``x`` (normalised to the pooled one), for a two-stage weighted fit.

        Apex heights come from a parabola over a whole flight phase and are several times
        more precise than bottom heights; equal weights would waste that and overstate
        the error bars.  Returns the group standard deviations ``[s_apex, s_bottom]`` (m).
        """
        if self.fit != "heights" or not self.use_bottom:
            return np.full(2, np.nan)
        self.weights[:] = 1.0
        r = self.residuals(x)
        n = len(self.H)
        s = np.array([np.sqrt(np.mean(r[:n] ** 2)), np.sqrt(np.mean(r[n:] ** 2))])
        s = np.maximum(s, 1e-12)
        self.weights[:] = np.sqrt(np.mean(s**2)) / s
        return s

    # -- noise level ------------------------------------------------------------------------
    def apex_noise(self) -> tuple[np.ndarray, np.ndarray, float]:
        """Per stride: standard error of ``h`` and of ``h_next`` (m) from the flight
        parabolas, and the median raw-sample noise std of the flights (m)."""
        se_h: list[float] = []
        se_n: list[float] = []
        samples: list[float] = []
        for seg in self.segmentations:
            g_fl = getattr(seg, "g_eff", None) or self.g
            for s in seg.strides:
                a, sa = _apex_noise(seg, s.t_apex, self.rho0, g_fl)
                b, sb = _apex_noise(seg, s.t_next, self.rho0, g_fl)
                se_h.append(a)
                se_n.append(b)
                samples += [sa, sb]
        s_samp = np.array(samples)
        s_samp = s_samp[np.isfinite(s_samp)]
        return np.array(se_h), np.array(se_n), float(np.median(s_samp)) if s_samp.size else math.nan

    # -- initial guess ----------------------------------------------------------------------
    def initial_guess(self) -> np.ndarray:
        """Free parameters from stance durations and a coarse grid over ``k/m`` and the
        damping ratio; ``r`` in closed form for each grid point.

        With the stopper collision the next apex is ``rho0 + r^2 q`` where ``q`` is the
        rise height without the loss (``r = 1``), so for given ``k/m, d/m`` the best
        ``r^2`` on the apex residuals is a one-parameter linear least squares.
        """
        g = self.g
        T = np.median([s.t_stance for s in self.strides])
        vtd = np.median(np.sqrt(2 * g * np.maximum(self.H - self.rho0, 1e-6)))
        w = math.pi / T
        for _ in range(20):  # stance from u=c1 back to u=c1 lasts (pi + 2 asin(c1/M))/w
            c1 = g / w**2
            M = math.hypot(c1, vtd / w)
            w = (math.pi + 2 * math.asin(min(c1 / M, 1.0))) / T
        kappa0 = w**2
        sub = np.linspace(0, len(self.H) - 1, GRID_STRIDES).round().astype(int)
        K, Z = (a.ravel() for a in np.meshgrid(kappa0 * GRID_KAPPA, GRID_ZETA, indexing="ij"))
        th = np.vstack([K, 2 * Z * np.sqrt(K), np.ones_like(K)])
        ng, ns = th.shape[1], sub.size
        zb, hn, valid = (np.asarray(v).reshape(ng, ns) for v in _evaluate(_grid_function(self.liftoff), self.compiled)(
            np.tile(self.H[sub], ng).reshape(1, -1), np.repeat(th, ns, axis=1),
            np.tile([[self.rho0], [0.0], [g]], (1, ng * ns)))[:3])
        q = hn - self.rho0  # rise without the collision loss
        y = self.HN[sub] - self.rho0
        if self.fit_r:
            r2 = np.clip((q * y).sum(1) / np.maximum((q * q).sum(1), 1e-300), 1e-4, 0.999**2)
        else:
            r2 = np.ones(ng)
        ssr = ((r2[:, None] * q - y) ** 2).sum(1)
        if self.use_bottom or self.fit == "trajectory":
            ssr += ((zb - self.ZB[sub]) ** 2).sum(1)
        ssr[(valid < 0.5).any(1)] = np.inf
        b = int(np.argmin(ssr))
        rb = math.sqrt(r2[b])
        phi = np.array([math.log(K[b]), math.log(th[1, b]),
                        math.log(rb / (1 - rb)) if self.fit_r else 0.0])
        return phi[list(self.free)]

    # -- solving ----------------------------------------------------------------------------
    def solve(self, x0: ArrayLike | None = None, solver: str = "lm",
              max_iter: int = 100) -> dict:
        """Solve from ``x0``; returns ``x``, ``status``, ``success``, ``iterations``, ``time``.

        ``solver="lm"``: :func:`.lm.levenberg_marquardt`; ``"ipopt"``: Ipopt, where only
        ``Solve_Succeeded`` counts as success; ``"scipy"``: ``least_squares(method="trf")``
        on :meth:`residuals` and :meth:`jacobian`.
        """
        x0 = np.asarray(self.initial_guess() if x0 is None else x0, dtype=float)
        lb, ub = self.bounds()
        if solver == "lm":
            res = levenberg_marquardt(self.residuals_and_jacobian, x0, lb, ub, max_iter=max_iter)
            return {"x": res.x, "x0": x0, "status": res.status, "success": res.success,
                    "iterations": res.iterations, "evaluations": res.evaluations,
                    "time": res.time, "solver": "lm"}
        if solver == "scipy":  # the peer, for benchmarks/identify.py
            from scipy.optimize import least_squares

            t0 = time.perf_counter()
            ls = least_squares(self.residuals, np.clip(x0, lb, ub), jac=self.jacobian,
                               method="trf", bounds=(lb, ub), x_scale="jac", xtol=1e-10,
                               ftol=1e-12, gtol=1e-10, max_nfev=max_iter)
            return {"x": ls.x, "x0": x0, "status": f"least_squares status {ls.status}",
                    "success": ls.status > 0, "iterations": int(ls.nfev),
                    "evaluations": int(ls.nfev + (ls.njev or 0)),
                    "time": time.perf_counter() - t0, "solver": "scipy"}
        if solver != "ipopt":
            raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
        t0 = time.perf_counter()
        nlp = _ipopt_solver(self._f, self.free, max_iter)
        p = np.concatenate([np.ravel(a) for a in self._data])
        kw = {"lbg": -np.inf, "ubg": math.log(4 * ZETA_PLAUSIBLE**2)} if 1 in self.free else {}
        sol = nlp(x0=np.clip(x0, lb, ub), p=p, lbx=lb, ubx=ub, **kw)
        st = nlp.stats()
        return {"x": np.asarray(sol["x"]).ravel(), "x0": x0, "status": st["return_status"],
                "success": st["return_status"] == "Solve_Succeeded",
                "iterations": int(st["iter_count"]), "time": time.perf_counter() - t0,
                "solver": "ipopt"}


@lru_cache(maxsize=None)
def _ipopt_solver(f: ca.Function, free: tuple, max_iter: int):
    """Ipopt on residual Function ``f``; NLP parameters = the data inputs of ``f``."""
    x = ca.MX.sym("x", len(free))
    phi = [ca.MX(0)] * 3
    for j, i in enumerate(free):
        phi[i] = x[j]
    data = [ca.MX.sym(f.name_in(i), f.size_in(i)) for i in range(1, f.n_in())]
    r = f(ca.vertcat(*phi), *data)[0] / RESIDUAL_SCALE
    nlp = {"x": x, "p": ca.vertcat(*[ca.vec(d) for d in data]), "f": 0.5 * ca.sumsqr(r) / r.numel(),
           "g": 2 * phi[1] - phi[0]}  # log(d^2/(4 k m)) + log 4 <= log(4 zeta_max^2)
    opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
            "ipopt.tol": 1e-12, "ipopt.max_iter": max_iter}
    return ca.nlpsol("hop_identification", "ipopt", nlp, opts)


def build_problem(
    logs: LogLike | Iterable[LogLike],
    rho0: float,
    m_leg: float | tuple | None = None,
    use_bottom: bool = True,
    fit: str = "heights",
    *,
    m: float | tuple | None = None,
    g: float = 9.81,
    liftoff: str = "stopper",
    cutoff: float = 30.0,
    min_hop: float = 0.005,
    on_stage: Callable[[str], None] | None = None,
    compiled: Compiled = "auto",
    **read_options,
) -> Problem:
    """Check the arguments, read and segment the logs, set up the least-squares problem
    (arguments as :func:`identify`).  Every argument is checked before any log is read."""
    for name, v in (("rho0", rho0), ("g", g), ("cutoff", cutoff)):
        if not (isinstance(v, (int, float, np.number)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be positive and finite, got {v!r}")
    if not (isinstance(min_hop, (int, float, np.number)) and math.isfinite(min_hop)
            and min_hop >= 0):
        raise ValueError(f"min_hop must be >= 0 and finite (m), got {min_hop!r}")
    ml = _mass_spec("m_leg", m_leg, allow_zero=True)
    mm = _mass_spec("m", m, allow_zero=False)
    if ml is None and mm is None:
        raise ValueError("give m_leg (leg mass, kg; 0 if negligible) or m (body mass, kg): "
                         "heights alone determine only k/m, d/m and r = m/(m + m_leg)")
    if fit not in FITS:
        raise ValueError(f"fit must be one of {FITS}, got {fit!r}")
    if liftoff not in hop_model.LIFTOFF_MODES:
        raise ValueError(f"liftoff must be one of {hop_model.LIFTOFF_MODES}, got {liftoff!r}")
    compiled = _compiled_choice(compiled)
    (on_stage or _no_stage)("read")
    hop_logs = _coerce_logs(logs, read_options)
    (on_stage or _no_stage)("segment")
    segs = [_segment(lg, rho0, cutoff, min_hop, g) for lg in hop_logs]
    fit_r = not (ml is not None and ml[0] == 0.0)
    n_free = 3 if fit_r else 2
    n_res_per = 2 if (use_bottom and fit == "heights") else 1
    n_strides = sum(len(s.strides) for s in segs)
    if fit == "heights" and n_strides * n_res_per <= n_free:
        raise HopLogError(
            segs[0].log.path, None,
            f"{n_strides} stride(s) give {n_strides * n_res_per} residual(s), fewer than the "
            f"{n_free + 1} needed to estimate {n_free} parameters with error bars",
        )
    prob = Problem(segs, float(rho0), float(g), bool(use_bottom), fit, liftoff, fit_r,
                   m_leg=ml, m=mm, compiled=compiled)
    prob.read_options = {k: v for k, v in read_options.items()
                         if v is not None and k != "name"}
    prob.segment_options = {"cutoff": float(cutoff), "min_hop": float(min_hop)}
    return prob


def identify(
    logs: LogLike | Iterable[LogLike],
    rho0: float,
    m_leg: float | tuple[float, float] | None = None,
    use_bottom: bool = True,
    fit: str = "heights",
    *,
    m: float | tuple[float, float] | None = None,
    g: float = 9.81,
    liftoff: str = "stopper",
    cutoff: float = 30.0,
    min_hop: float = 0.005,
    x0: ArrayLike | None = None,
    solver: str = "lm",
    on_stage: Callable[[str], None] | None = None,
    compiled: Compiled = "auto",
    **read_options,
) -> IdentificationResult:
    """Identify ``k/m``, ``d/m``, ``r`` and, with one mass, ``k`` (N/m), ``d`` (N s/m), ``m`` (kg).

    Parameters
    ----------
    logs : log or sequence of logs
        Each a CSV path (see :func:`read_hop_log`), a :class:`HopLog`, a
        ``SyntheticHopLog``, a ``(t, z)`` pair of arrays (s, m) or a DataFrame.
    rho0 : float
        Leg rest length, m (touchdown and liftoff height).
    m_leg : float or (float, float), optional
        Leg mass picked up by the stopper at liftoff (4.3), kg, optionally with its
        standard deviation (kg), which is propagated into the intervals of ``k``, ``d``
        and ``m``.  ``0`` means no collision loss (``r = 1``): then only ``k/m`` and
        ``d/m`` are determined and absolute values need ``m``.
    use_bottom : bool
        Also fit the bottom heights (Table 4.2); False fits apex heights only (Table 4.1).
    fit : {"heights", "trajectory"}
        Fit the apex (and bottom) heights, or every raw sample of every stride.
    m : float or (float, float), optional
        Known body mass, kg (optionally with sd, kg): the absolute scale instead of ``m_leg``.
        ``r`` is still estimated from the data unless ``m_leg = 0``.
    g : float
        Gravity, m/s^2.
    liftoff : {"stopper", "force"}
        Liftoff event of the model.
    cutoff : float
        Low-pass cut-off for segmentation, Hz.
    min_hop : float
        Smallest apex above ``rho0`` used as a stride end, m.
    x0 : sequence of float, optional
        Initial guess of the free entries of ``phi = [log(k/m), log(d/m), log(m/m_leg)]``.
    solver : {"lm", "ipopt", "scipy"}
        Bounded Levenberg-Marquardt (default), Ipopt, or ``scipy.optimize.least_squares``
        (trf; the peer of ``benchmarks/identify.py``).
    on_stage : callable, optional
        Called with the name of each stage as it starts (``"read"``, ``"segment"``,
        ``"fit"``, ``"intervals"``), e.g. to drive a progress bar.
    compiled : {"auto", True, False}
        How the stride model is evaluated: compiled C (built once per machine and cached),
        CasADi's virtual machine, or C when a compiler is found (the default); the numbers
        are the same to rounding (:func:`slipcas.backends.evaluator`).
    **read_options
        Passed to the log reader: ``time_column``, ``height_column``, ``time_unit``,
        ``height_unit``, ``counts_per_m``, ``height_offset``.

    Returns
    -------
    IdentificationResult
        ``identified`` False (verdict "not identified ...", ``reasons`` listed) when the
        fit cannot be trusted; the numbers are still there for diagnosis.

    Raises
    ------
    HopLogError
        A log cannot be read or segmented, or its units fail the physics check.
    ValueError
        Invalid arguments.
    """
    t_start = time.perf_counter()
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of {SOLVERS}, got {solver!r}")
    prob = build_problem(logs, rho0, m_leg, use_bottom, fit, m=m, g=g, liftoff=liftoff,
                         cutoff=cutoff, min_hop=min_hop, on_stage=on_stage, compiled=compiled,
                         **read_options)
    (on_stage or _no_stage)("fit")
    if fit == "trajectory" and x0 is None:  # start from the heights fit on the same strides
        hp = Problem(prob.segmentations, prob.rho0, prob.g, True, "heights", prob.liftoff,
                     prob.fit_r, m_leg=prob.m_leg, m=prob.m)
        x0 = _solve_weighted(hp, None, solver)["x"]
    sol = _solve_weighted(prob, x0, solver)
    (on_stage or _no_stage)("intervals")
    return _result(prob, sol, time.perf_counter() - t_start)


def _no_stage(name: str) -> None:
    """The default ``on_stage``: nothing."""


def _solve_weighted(prob: Problem, x0, solver: str) -> dict:
    """Solve; for apex + bottom fits, reweight the two groups by their residual spread and
    solve again from there (two-stage weighted least squares)."""
    sol = prob.solve(x0, solver)
    if prob.fit == "heights" and prob.use_bottom:
        first = sol
        group_std = prob.set_group_weights(sol["x"])
        sol = prob.solve(sol["x"], solver)
        sol["iterations"] += first["iterations"]
        sol["time"] += first["time"]
        sol["x0"] = first["x0"]
        sol["group_std"] = group_std
        if not first["success"] and sol["success"]:
            sol["first_stage_status"] = first["status"]
    return sol


def _interval(logv: float, se: float, tq: float) -> list[float]:
    if not math.isfinite(se):
        return [math.nan, math.nan]
    with np.errstate(over="ignore"):
        return [float(np.exp(logv - tq * se)), float(np.exp(logv + tq * se))]


def _covariance(prob: Problem, x):
    """Residuals, Gauss-Newton covariance of ``phi`` and the fit's statistics at ``x``."""
    r, J, all_valid = prob.residuals_and_jacobian(x)
    n, p = r.size, prob.n_free
    dof = max(n - p, 1)
    ssr = float(r @ r)
    s2 = ssr / dof
    U, sv, Vt = np.linalg.svd(J, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    cov_free = s2 * (Vt.T / sv**2) @ Vt if sv[-1] > 0 else np.full((p, p), np.inf)
    cov_phi = np.zeros((3, 3))
    cov_phi[np.ix_(prob.free, prob.free)] = cov_free
    return dict(r=r, all_valid=all_valid, n=n, ssr=ssr, s2=s2, cond=cond, cov_phi=cov_phi,
                tq=float(stats.t.ppf(0.975, dof)))


def _ratios(prob: Problem, phi, cov_phi, tq) -> dict:
    """``k/m``, ``d/m`` and ``r``: ``[value, se, lo, hi]`` (the identifiable quantities)."""
    ratios = {}
    for i, name in ((0, "k/m"), (1, "d/m")):
        se = math.sqrt(max(cov_phi[i, i], 0.0))
        ratios[name] = [math.exp(phi[i]), math.exp(phi[i]) * se, *_interval(phi[i], se, tq)]
    if prob.fit_r:
        rho = math.exp(phi[2])
        se_l = math.sqrt(max(cov_phi[2, 2], 0.0))
        rv = rho / (1 + rho)
        lo, hi = _interval(phi[2], se_l, tq)
        ratios["r"] = [rv, rv * (1 - rv) * se_l, lo / (1 + lo),
                       hi / (1 + hi) if math.isfinite(hi) else 1.0]
    else:
        ratios["r"] = [1.0, 0.0, 1.0, 1.0]
    return ratios


def _absolute(prob: Problem, phi, cov_phi, tq) -> dict:
    """``k, d, m`` with the given mass: linear maps of ``u = [phi0, phi1, phi2, log(mass)]``;
    NaN without a mass reference."""
    if prob.m is not None:
        ref, mass_ref = "m", prob.m
        A = np.array([[1, 0, 0, 1], [0, 1, 0, 1], [0, 0, 0, 1]], float)
    elif prob.m_leg is not None and prob.m_leg[0] > 0:
        ref, mass_ref = "m_leg", prob.m_leg
        A = np.array([[1, 0, 1, 1], [0, 1, 1, 1], [0, 0, 1, 1]], float)
    else:
        nan3 = np.full(3, np.nan)
        return dict(ref=None, mass_ref=None, theta=nan3, cov_log=np.full((3, 3), np.nan),
                    se_log=nan3, stderr=nan3, ci95=np.full((3, 2), np.nan),
                    cov=np.full((3, 3), np.nan), m_leg_model=0.0)
    cov_u = np.zeros((4, 4))
    cov_u[:3, :3] = cov_phi
    cov_u[3, 3] = (mass_ref[1] / mass_ref[0]) ** 2
    u = np.array([phi[0], phi[1], phi[2] if prob.fit_r else 0.0, math.log(mass_ref[0])])
    logabs = A @ u
    cov_log = A @ cov_u @ A.T
    theta = np.exp(logabs)
    se_log = np.sqrt(np.maximum(np.diag(cov_log), 0.0))
    ci95 = np.array([_interval(lv, s, tq) for lv, s in zip(logabs, se_log)])
    if ref == "m":  # the given mass as given (exp(log(m)) is m only to rounding)
        theta[2] = mass_ref[0]
        if mass_ref[1] == 0:
            ci95[2] = mass_ref[0]
    return dict(ref=ref, mass_ref=mass_ref, theta=theta, cov_log=cov_log, se_log=se_log,
                stderr=theta * se_log, ci95=ci95,
                cov=cov_log * np.outer(theta, theta),
                m_leg_model=theta[2] / math.exp(phi[2]) if prob.fit_r else 0.0)


def _per_stride(prob: Problem, x, r) -> list[dict]:
    """Measured and fitted heights of every stride (and its trajectory rms)."""
    zb, hn = prob.stride_heights(x)
    per = []
    for i, s in enumerate(prob.strides):
        per.append({"log": prob.stride_log[i], "t_apex": float(s.t_apex), "h": s.h,
                    "h_next": s.h_next, "z_bottom": s.z_bottom, "h_next_fit": float(hn[i]),
                    "z_bottom_fit": float(zb[i]), "r_apex": float(hn[i] - s.h_next),
                    "r_bottom": float(zb[i] - s.z_bottom)})
    if prob.fit == "trajectory":
        cnt = np.bincount(prob.sample_stride)
        per_rms = np.sqrt(np.bincount(prob.sample_stride, r**2) / np.maximum(cnt, 1))
        for i, q in enumerate(per):
            q["rms_trajectory"] = float(per_rms[i])
    return per


def _excluded(prob: Problem) -> list[dict]:
    """Every excluded span of every log."""
    return [{"log": seg.log.path, "t_start": float(e.t_start), "t_end": float(e.t_end),
             "reason": str(e.reason), "t0": log_origin(seg.log.t)}
            for seg in prob.segmentations for e in getattr(seg, "excluded", None) or []]


def _solver_record(sol: dict, x, elapsed: float, all_valid: bool, prob: Problem) -> dict:
    return {"name": sol.get("solver", "lm"), "status": sol["status"],
            "success": sol["success"], "iterations": sol["iterations"],
            "nlp_time": sol["time"], "total_time": elapsed, "all_strides_valid": all_valid,
            "x0": [float(v) for v in sol["x0"]], "x": [float(v) for v in x],
            "weights_apex_bottom": [float(v) for v in prob.weights],
            "group_std_apex_bottom": [float(v) for v in sol.get("group_std", [np.nan] * 2)]}


def _result(prob: Problem, sol: dict, elapsed: float) -> IdentificationResult:
    x = sol["x"]
    st = _covariance(prob, x)
    phi, cov_phi, tq = prob.full_phi(x), st["cov_phi"], st["tq"]
    ratios = _ratios(prob, phi, cov_phi, tq)
    ab = _absolute(prob, phi, cov_phi, tq)
    theta, ci95 = ab["theta"], ab["ci95"]
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = ab["cov_log"] / np.outer(ab["se_log"], ab["se_log"])
    per = _per_stride(prob, x, st["r"])
    noise, reasons = _checks(prob, sol, x, st["r"], per, ratios, ci95, st["all_valid"], theta)
    labels = assess_labels(prob, theta, ci95, ratios, st["cond"], ab["ref"], ab["mass_ref"])
    return IdentificationResult(
        k=float(theta[0]), d=float(theta[1]), m=float(theta[2]),
        stderr=ab["stderr"], ci95=ci95, cov=ab["cov"], corr=corr, ratios=ratios,
        identifiable=labels, verdict="", condition_number=st["cond"],
        rho0=prob.rho0, m_leg=float(ab["m_leg_model"]), g=prob.g, use_bottom=prob.use_bottom,
        fit=prob.fit, liftoff=prob.liftoff,
        m_given=None if prob.m is None else float(prob.m[0]),
        n_logs=len(prob.segmentations), n_strides=len(prob.strides), n_residuals=st["n"],
        sigma=math.sqrt(st["s2"]), ssr=st["ssr"], t_quantile=tq,
        solver=_solver_record(sol, x, elapsed, st["all_valid"], prob),
        strides=per, logs=[seg.log.path for seg in prob.segmentations],
        identified=not reasons, reasons=reasons, excluded=_excluded(prob), noise=noise,
        mass_reference=ab["ref"], m_leg_given=None if prob.m_leg is None else list(prob.m_leg),
        m_sd=None if prob.m is None else float(prob.m[1]),
        phi=[float(v) for v in phi], cov_phi=cov_phi,
        read_options=dict(getattr(prob, "read_options", {})),
        segment_options=dict(getattr(prob, "segment_options", {})),
        _segmentations=prob.segmentations,
    ).with_verdict()


def _checks(prob: Problem, sol: dict, x, r, per, ratios, ci95, all_valid, theta):
    """Noise levels (dict) and the list of reasons why the fit cannot be trusted."""
    reasons = _solver_reasons(prob, sol, x, all_valid)
    noise: dict = {}
    reasons += _apex_noise_reasons(prob, per, noise)
    reasons += _trajectory_reasons(prob, r, noise)
    reasons += _plausibility_reasons(prob, x, ratios)
    reasons += _stance_time_reasons(prob, x, noise)
    reasons += _span_reasons(prob, ratios)
    return noise, reasons


def _solver_reasons(prob: Problem, sol: dict, x, all_valid) -> list[str]:
    """Convergence, the search box, the model completing every stride, enough strides."""
    reasons: list[str] = []
    name = sol.get("solver", "lm")
    if not sol["success"]:
        if sol["status"] == "Solved_To_Acceptable_Level":
            reasons.append("Ipopt reached only its relaxed 'acceptable' tolerances "
                           "(Solved_To_Acceptable_Level), not convergence")
        else:
            reasons.append(f"the {name} solver did not converge (status {sol['status']})")
    lb, ub = prob.bounds()
    for j, i in enumerate(prob.free):
        qn = ("k/m [1/s^2]", "d/m [1/s]", "m/m_leg")[i]
        if x[j] <= lb[j] + 1e-6 or x[j] >= ub[j] - 1e-6:
            reasons.append(f"{qn} = {math.exp(x[j]):.4g} is at the bound of the search box "
                           f"[{math.exp(lb[j]):.3g}, {math.exp(ub[j]):.3g}]")
    if not all_valid:
        reasons.append("the fitted model does not complete every stride")
    if len(prob.strides) < MIN_STRIDES:
        reasons.append(f"only {len(prob.strides)} stride(s); need at least {MIN_STRIDES}")
    return reasons


def _apex_noise_reasons(prob: Problem, per, noise: dict) -> list[str]:
    """Apex residuals against the noise the flight parabolas explain (fills ``noise``)."""
    reasons: list[str] = []
    se_h, se_n, s_samp = prob.apex_noise()
    r_apex = np.array([q["r_apex"] for q in per])
    ratio_d = np.array([(q["h_next"] - prob.rho0) / max(q["h"] - prob.rho0, 1e-9) for q in per])
    sd_exp = np.sqrt(se_n**2 + (ratio_d * se_h) ** 2)
    ok = np.isfinite(sd_exp) & (sd_exp > 0)
    noise["stamp_resolution"] = max((stamp_resolution(seg.log.t) for seg in prob.segmentations),
                                    default=0.0)
    noise.update({"sample_std": s_samp, "apex_expected_std": float(np.sqrt(np.mean(sd_exp[ok]**2)))
                  if ok.any() else math.nan, "apex_rms": float(np.sqrt(np.mean(r_apex**2)))})
    if ok.sum() < 2:
        return reasons
    z = r_apex[ok] / sd_exp[ok]
    ratio = float(np.sqrt(np.mean(z**2)))
    noise["apex_ratio"] = ratio
    if ratio > NOISE_RATIO_MAX:
        reasons.append(
            f"apex residuals {noise['apex_rms'] * 1e3:.3g} mm rms are {ratio:.1f} x the "
            f"{noise['apex_expected_std'] * 1e3:.3g} mm the flight parabolas' noise explains "
            f"(limit {NOISE_RATIO_MAX:g} x): the model does not describe these strides")
    worst = int(np.argmax(np.abs(z)))
    if abs(z[worst]) > OUTLIER_SD:
        q = [p_ for p_, o in zip(per, ok) if o][worst]
        reasons.append(
            f"stride at t = {q['t_apex']:.3f} s of {q['log']} misses its next apex by "
            f"{q['r_apex'] * 1e3:+.3g} mm = {z[worst]:+.1f} expected sd (limit "
            f"{OUTLIER_SD:g}): an unexcluded disturbance or a wrong segmentation")
    return reasons


def _trajectory_reasons(prob: Problem, r, noise: dict) -> list[str]:
    """Trajectory residuals against the flights' sample noise (``fit="trajectory"``)."""
    s_samp = noise.get("sample_std", math.nan)
    if not (prob.fit == "trajectory" and math.isfinite(s_samp) and s_samp > 0):
        return []
    rms = float(np.sqrt(np.mean(r**2)))
    noise["trajectory_rms"] = rms
    noise["trajectory_ratio"] = rms / s_samp
    if rms / s_samp <= NOISE_RATIO_MAX:
        return []
    return [f"trajectory residuals {rms * 1e3:.3g} mm rms are {rms / s_samp:.1f} x the "
            f"{s_samp * 1e3:.3g} mm sample noise of the flights (limit {NOISE_RATIO_MAX:g} x)"]


def _plausibility_reasons(prob: Problem, x, ratios) -> list[str]:
    """Damping ratio and mass ratio within their plausible ranges."""
    reasons: list[str] = []
    kappa, delta = ratios["k/m"][0], ratios["d/m"][0]
    zeta = delta / (2 * math.sqrt(kappa))
    if zeta >= ZETA_PLAUSIBLE:
        reasons.append(f"damping ratio d/(2 sqrt(k m)) = {zeta:.3g} >= {ZETA_PLAUSIBLE:g} is "
                       f"implausible for a hopping leg")
    if prob.fit_r:
        rho = math.exp(x[prob.free.index(2)])
        if not (MASS_RATIO_PLAUSIBLE[0] <= rho <= MASS_RATIO_PLAUSIBLE[1]):
            hint = ("; the data show no stopper loss: if the leg is massless give m_leg = 0"
                    if rho > MASS_RATIO_PLAUSIBLE[1] else "")
            reasons.append(f"m/m_leg = {rho:.4g} (r = {ratios['r'][0]:.6g}) is implausible "
                           f"(outside [{MASS_RATIO_PLAUSIBLE[0]:g}, {MASS_RATIO_PLAUSIBLE[1]:g}])"
                           f"{hint}")
    return reasons


def _stance_time_reasons(prob: Problem, x, noise: dict) -> list[str]:
    """Model stance durations against the measured ones (a diagnostic: skipped if the
    model cannot evaluate them)."""
    try:
        t_model = prob.stance_times(x)
        t_meas = np.array([s.t_stance for s in prob.strides])
        mis = float(np.median(np.abs(t_model - t_meas) / t_meas))
    except Exception:  # noqa: BLE001 - a diagnostic only
        return []
    noise["stance_time_mismatch"] = mis
    if mis <= STANCE_TIME_MISMATCH:
        return []
    return [f"model stance durations differ from the measured ones by "
            f"{100 * mis:.0f} % (median; limit {100 * STANCE_TIME_MISMATCH:.0f} %)"]


def _span_reasons(prob: Problem, ratios) -> list[str]:
    """Ratios whose 95 % interval spans more than :data:`RATIO_SPAN_MAX`."""
    reasons: list[str] = []
    for nm in ("k/m", "d/m", "r"):
        v, _, lo, hi = ratios[nm]
        if nm == "r" and not prob.fit_r:
            continue
        span = hi / lo if lo > 0 else math.inf
        if nm == "r":  # span of m/m_leg
            span = (hi / (1 - hi)) / (lo / (1 - lo)) if 0 < lo and hi < 1 else math.inf
        if not math.isfinite(span) or span > RATIO_SPAN_MAX:
            reasons.append(f"{nm} is not determined by these data (95 % interval "
                           f"[{lo:.4g}, {hi:.4g}])")
    return reasons

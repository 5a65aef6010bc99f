"""``identify()``: k, d, m from vertical-hop logs as one Ipopt NLP over all strides.

Residuals (model minus measurement, m), for every stride ``h_n -> h_{n+1}`` of every log:

- ``fit="heights"``: next apex ``h_next(h_n) - h_{n+1}`` and, with ``use_bottom=True``,
  bottom ``z_bottom(h_n) - z_b,n`` (thesis Tables 4.1 and 4.2);
- ``fit="trajectory"``: the model height at every raw sample between the two apexes
  minus the measured height (the model starts from the measured apex).

The NLP ``min 0.5 sum (r/1 mm)^2`` over ``theta = [k, d, m]`` (scaled by the initial
guess) has bounds ``theta > 0`` and the underdamped-stance constraint
``d^2/(4 k m) <= 0.9``; it is solved by Ipopt through ``casadi.nlpsol`` with exact
derivatives.  The covariance is the Gauss-Newton one at the optimum,
``s^2 (J^T J)^-1`` with ``s^2 = SSR/(n_residuals - n_parameters)``.

When ``m_leg = 0`` the model depends on ``k/m`` and ``d/m`` only, so ``k``, ``d`` and
``m`` are not identifiable separately: the fit then estimates the two ratios and the
result says so (``k``, ``d``, ``m`` are NaN) unless the mass is given with ``m=``.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Iterable, Sequence, Union

import casadi as ca
import numpy as np
from scipy import stats

from . import hop_model
from .log_io import HopLog, HopLogError, read_hop_log
from .result import IdentificationResult, verdict_for
from .segmentation import Segmentation, segment

__all__ = ["identify", "Problem", "build_problem", "FITS"]

FITS = ("heights", "trajectory")
LogLike = Union[str, Path, HopLog]
RESIDUAL_SCALE = 1e-3  # m: the objective is in mm^2
ZETA2_MAX = 0.9  # underdamped bound on d^2/(4 k m)


@lru_cache(maxsize=None)
def _heights_function(n: int, use_bottom: bool, liftoff: str) -> ca.Function:
    """``(theta[3], H[n], ZB[n], HN[n], c[3], W[2]) -> r`` for n strides, built once per shape.

    ``W = [w_apex, w_bottom]`` weights the two residual groups (dimensionless).
    """
    theta = ca.MX.sym("theta", 3)
    H, ZB, HN = ca.MX.sym("H", 1, n), ca.MX.sym("ZB", 1, n), ca.MX.sym("HN", 1, n)
    c = ca.MX.sym("c", 3)
    W = ca.MX.sym("W", 2)
    F = hop_model.stride_function(liftoff).map(n)
    zb, hn, valid = F(H, theta, c)[:3]
    r = W[0] * (hn - HN).T
    if use_bottom:
        r = ca.vertcat(r, W[1] * (zb - ZB).T)
    return ca.Function("heights_residuals", [theta, H, ZB, HN, c, W], [r, valid.T],
                       ["theta", "H", "ZB", "HN", "c", "W"], ["r", "valid"])


@lru_cache(maxsize=None)
def _trajectory_function(n: int, ns: int, idx: tuple, liftoff: str) -> ca.Function:
    """``(theta, H[n], TAU[ns], Z[ns], c) -> r`` with sample j belonging to stride idx[j]."""
    theta = ca.MX.sym("theta", 3)
    H = ca.MX.sym("H", 1, n)
    TAU, Z = ca.MX.sym("TAU", 1, ns), ca.MX.sym("Z", 1, ns)
    c = ca.MX.sym("c", 3)
    ev, valid = hop_model.events_function(liftoff).map(n)(H, theta, c)
    sel = list(idx)
    zs = hop_model.sample_function().map(ns)(TAU, H[0, sel], ev[:, sel], c)
    return ca.Function("trajectory_residuals", [theta, H, TAU, Z, c], [(zs - Z).T, valid.T],
                       ["theta", "H", "TAU", "Z", "c"], ["r", "valid"])


@dataclass
class Problem:
    """The least-squares problem behind :func:`identify`; ``residuals(theta)`` is public
    so other solvers (``scipy.optimize.least_squares``) can be run on the same residuals.

    ``free`` lists which of ``[k, d, m]`` are estimated; fixed entries take
    ``theta_fixed``.  In ratio mode (``m_leg = 0``, mass unknown) ``m`` is fixed to 1 kg
    so that the estimated ``k`` and ``d`` are ``k/m`` and ``d/m``.
    """

    segmentations: list
    rho0: float
    m_leg: float
    g: float
    use_bottom: bool
    fit: str
    liftoff: str
    free: tuple
    theta_fixed: np.ndarray
    ratio_mode: bool

    def __post_init__(self):
        st = [s for seg in self.segmentations for s in seg.strides]
        self.strides = st
        self.H = np.array([s.h for s in st])
        self.ZB = np.array([s.z_bottom for s in st])
        self.HN = np.array([s.h_next for s in st])
        self.c = np.array([self.rho0, self.m_leg, self.g])
        n = len(st)
        if self.fit == "heights":
            self._f = _heights_function(n, self.use_bottom, self.liftoff)
            self.weights = np.ones(2)
            self._data = [self.H, self.ZB, self.HN, self.c, self.weights]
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
            self._f = _trajectory_function(n, len(self.TAU), tuple(idx), self.liftoff)
            self._data = [self.H, self.TAU, self.Z, self.c]
        self._jac = _jacobian_of(self._f)

    @property
    def n_residuals(self) -> int:
        if self.fit == "trajectory":
            return int(self.TAU.size)
        return len(self.H) * (2 if self.use_bottom else 1)

    @property
    def n_free(self) -> int:
        return len(self.free)

    def full_theta(self, x: Sequence[float]) -> np.ndarray:
        """``[k, d, m]`` (N/m, N s/m, kg) from the free parameters."""
        th = np.array(self.theta_fixed, dtype=float)
        th[list(self.free)] = x
        return th

    def set_group_weights(self, x: Sequence[float]) -> np.ndarray:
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

    def residuals(self, x: Sequence[float]) -> np.ndarray:
        """Residuals (m) at the free parameters ``x`` (SI units)."""
        return np.asarray(self._f(self.full_theta(x), *self._data)[0]).ravel()

    def jacobian(self, x: Sequence[float]) -> np.ndarray:
        """Exact Jacobian of :meth:`residuals` with respect to ``x``."""
        J = np.asarray(self._jac(self.full_theta(x), *self._data))
        return J[:, list(self.free)]

    def valid(self, x: Sequence[float]) -> np.ndarray:
        """Per-stride validity flags of the model at ``x``."""
        return np.asarray(self._f(self.full_theta(x), *self._data)[1]).ravel() > 0.5

    def stride_heights(self, theta: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
        """Model ``(z_bottom, h_next)`` (m) of every stride at full ``theta``."""
        F = hop_model.stride_function(self.liftoff).map(len(self.H))
        zb, hn = F(self.H.reshape(1, -1), np.asarray(theta, float), self.c)[:2]
        return np.asarray(zb).ravel(), np.asarray(hn).ravel()

    # -- initial guess --------------------------------------------------------------
    def initial_guess(self) -> np.ndarray:
        """Free parameters from stance durations and a coarse grid (SI units)."""
        g = self.g
        T = np.median([s.t_stance for s in self.strides])
        vtd = np.median(np.sqrt(2 * g * np.maximum(self.H - self.rho0, 1e-6)))
        w = math.pi / T
        for _ in range(20):  # stance from u=c1 back to u=c1 lasts (pi + 2 asin(c1/M))/w
            c1 = g / w**2
            M = math.hypot(c1, vtd / w)
            w = (math.pi + 2 * math.asin(min(c1 / M, 1.0))) / T
        kappa0 = w**2
        sub = np.unique(np.linspace(0, len(self.H) - 1, min(len(self.H), 16)).round().astype(int))
        zetas = np.geomspace(1e-3, 0.5, 14)
        kap = kappa0 * np.array([0.95, 1.0, 1.05])
        m_free = 2 in self.free
        if m_free:
            mus = np.linspace(0.3, 0.99, 16)
            masses = mus * self.m_leg / (1 - mus)
        else:
            masses = np.array([self.theta_fixed[2]])
        K, Z, M = np.meshgrid(kap, zetas, masses, indexing="ij")
        K, Z, M = K.ravel(), Z.ravel(), M.ravel()
        th = np.vstack([K * M, 2 * Z * np.sqrt(K) * M, M])
        ng, ns = th.shape[1], sub.size
        F = hop_model.stride_function(self.liftoff).map(ng * ns)
        Hs = np.tile(self.H[sub], ng)
        zb, hn, valid = (np.asarray(v).reshape(ng, ns) for v in
                         F(Hs.reshape(1, -1), np.repeat(th, ns, axis=1), self.c)[:3])
        ssr = ((hn - self.HN[sub]) ** 2).sum(1)
        if self.use_bottom or self.fit == "trajectory":
            ssr += ((zb - self.ZB[sub]) ** 2).sum(1)
        ssr[(valid < 0.5).any(1)] = np.inf
        best = th[:, int(np.argmin(ssr))]
        return best[list(self.free)]

    # -- the NLP ----------------------------------------------------------------------
    def solve(self, x0: Sequence[float] | None = None, tol: float = 1e-12,
              max_iter: int = 200) -> dict:
        """Solve the NLP with Ipopt; returns ``x`` (SI), ``status``, ``iterations``, ``time``."""
        x0 = np.asarray(self.initial_guess() if x0 is None else x0, dtype=float)
        t0 = time.perf_counter()
        solver = _nlp_solver(self._f, len(self.free), tuple(self.free), tol, max_iter)
        p = np.concatenate([x0, np.nan_to_num(self.theta_fixed)] + [np.ravel(a) for a in self._data])
        ng = 1 if self.free == (0, 1, 2) else 0
        sol = solver(x0=np.ones(len(x0)), p=p, lbx=1e-6, ubx=np.inf,
                     **({"lbg": -np.inf, "ubg": ZETA2_MAX} if ng else {}))
        stats_ = solver.stats()
        x = np.asarray(sol["x"]).ravel() * x0
        return {"x": x, "x0": x0, "status": stats_["return_status"],
                "success": bool(stats_["success"]), "iterations": int(stats_["iter_count"]),
                "time": time.perf_counter() - t0}


@lru_cache(maxsize=None)
def _jacobian_of(f: ca.Function) -> ca.Function:
    """Exact residual Jacobian ``d r / d theta`` of a residual Function (cached)."""
    return f.factory(f"{f.name()}_jacobian", f.name_in(), ["jac:r:theta"])


@lru_cache(maxsize=None)
def _nlp_solver(f: ca.Function, n_free: int, free: tuple, tol: float, max_iter: int):
    """Ipopt solver for residual Function ``f``; parameters = [scale, theta_fixed, data]."""
    y = ca.MX.sym("y", n_free)  # theta_free / scale
    scale = ca.MX.sym("scale", n_free)
    fixed = ca.MX.sym("fixed", 3)
    data = [ca.MX.sym(f.name_in(i), f.size_in(i)) for i in range(1, f.n_in())]
    x = y * scale
    theta = [fixed[i] for i in range(3)]
    for j, i in enumerate(free):
        theta[i] = x[j]
    theta = ca.vertcat(*theta)
    r = f(theta, *data)[0] / RESIDUAL_SCALE
    nlp = {"x": y, "p": ca.vertcat(scale, fixed, *[ca.vec(d) for d in data]),
           "f": 0.5 * ca.sumsqr(r) / r.numel()}
    if free == (0, 1, 2):
        nlp["g"] = theta[1] ** 2 / (4 * theta[0] * theta[2])
    opts = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
            "ipopt.tol": tol, "ipopt.max_iter": max_iter}
    return ca.nlpsol("hop_identification", "ipopt", nlp, opts)


def _as_segmentation(log: LogLike, rho0: float, cutoff: float, min_hop: float) -> Segmentation:
    if not isinstance(log, HopLog):
        log = read_hop_log(log)
    return segment(log, rho0, cutoff=cutoff, min_hop=min_hop)


def build_problem(
    logs: LogLike | Iterable[LogLike],
    rho0: float,
    m_leg: float,
    use_bottom: bool = True,
    fit: str = "heights",
    *,
    m: float | None = None,
    g: float = 9.81,
    liftoff: str = "stopper",
    cutoff: float = 30.0,
    min_hop: float = 0.005,
) -> Problem:
    """Read, segment and set up the least-squares problem (arguments as :func:`identify`)."""
    for name, v in (("rho0", rho0), ("g", g)):
        if not (math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be positive and finite, got {v!r}")
    if not (math.isfinite(m_leg) and m_leg >= 0):
        raise ValueError(f"m_leg must be >= 0 and finite, got {m_leg!r}")
    if m is not None and not (math.isfinite(m) and m > 0):
        raise ValueError(f"m must be positive and finite, got {m!r}")
    if fit not in FITS:
        raise ValueError(f"fit must be one of {FITS}, got {fit!r}")
    if liftoff not in hop_model.LIFTOFF_MODES:
        raise ValueError(f"liftoff must be one of {hop_model.LIFTOFF_MODES}, got {liftoff!r}")
    if isinstance(logs, (str, Path, HopLog)):
        logs = [logs]
    segs = [_as_segmentation(lg, rho0, cutoff, min_hop) for lg in logs]
    if not segs:
        raise ValueError("no logs given")
    ratio_mode = m is None and m_leg == 0
    if m is not None:
        free, fixed = (0, 1), np.array([np.nan, np.nan, m])
    elif ratio_mode:
        free, fixed = (0, 1), np.array([np.nan, np.nan, 1.0])
    else:
        free, fixed = (0, 1, 2), np.full(3, np.nan)
    n_res_per = 2 if (use_bottom and fit == "heights") else 1
    n_strides = sum(len(s.strides) for s in segs)
    if fit == "heights" and n_strides * n_res_per <= len(free):
        raise HopLogError(
            segs[0].log.path, None,
            f"{n_strides} stride(s) give {n_strides * n_res_per} residual(s), fewer than the "
            f"{len(free) + 1} needed to estimate {len(free)} parameters with error bars",
        )
    return Problem(segs, rho0, m_leg, g, use_bottom, fit, liftoff, free, fixed, ratio_mode)


def identify(
    logs: LogLike | Iterable[LogLike],
    rho0: float,
    m_leg: float,
    use_bottom: bool = True,
    fit: str = "heights",
    *,
    m: float | None = None,
    g: float = 9.81,
    liftoff: str = "stopper",
    cutoff: float = 30.0,
    min_hop: float = 0.005,
    x0: Sequence[float] | None = None,
) -> IdentificationResult:
    """Identify spring ``k`` (N/m), damping ``d`` (N s/m) and mass ``m`` (kg) from hop logs.

    Parameters
    ----------
    logs : path, HopLog or a sequence of them
        Vertical-hop logs (see :func:`read_hop_log`).
    rho0 : float
        Leg rest length, m (touchdown and liftoff height).
    m_leg : float
        Leg mass picked up by the stopper at liftoff (4.3), kg.  With ``m_leg = 0`` only
        ``k/m`` and ``d/m`` are identifiable.
    use_bottom : bool
        Also fit the bottom heights (Table 4.2); False fits apex heights only (Table 4.1).
        Ignored for ``fit="trajectory"`` (the whole stride is fitted).
    fit : {"heights", "trajectory"}
        Fit the apex (and bottom) heights, or every raw sample of every stride.
    m : float, optional
        Known body mass, kg; then only ``k`` and ``d`` are estimated.
    g : float
        Gravity, m/s^2.
    liftoff : {"stopper", "force"}
        Liftoff event of the model.
    cutoff : float
        Low-pass cut-off for segmentation, Hz.
    min_hop : float
        Smallest apex above ``rho0`` used as a stride end, m.
    x0 : sequence of float, optional
        Initial guess of the estimated parameters (SI); default from the data.

    Returns
    -------
    IdentificationResult

    Raises
    ------
    HopLogError
        A log cannot be read or segmented (names file, row and reason).
    ValueError
        Invalid arguments.
    """
    t_start = time.perf_counter()
    prob = build_problem(logs, rho0, m_leg, use_bottom, fit, m=m, g=g, liftoff=liftoff,
                         cutoff=cutoff, min_hop=min_hop)
    if fit == "trajectory" and x0 is None:  # start from the heights fit
        hp = build_problem([s.log for s in prob.segmentations], rho0, m_leg, True, "heights",
                           m=m, g=g, liftoff=liftoff, cutoff=cutoff, min_hop=min_hop)
        x0 = _solve_weighted(hp, None)["x"]
    sol = _solve_weighted(prob, x0)
    return _result(prob, sol, time.perf_counter() - t_start)


def _solve_weighted(prob: Problem, x0) -> dict:
    """Solve; for apex + bottom fits, reweight the two groups by their residual spread and
    solve again from there (two-stage weighted least squares)."""
    sol = prob.solve(x0)
    if prob.fit == "heights" and prob.use_bottom:
        first = sol
        group_std = prob.set_group_weights(sol["x"])
        sol = prob.solve(sol["x"])
        sol["iterations"] += first["iterations"]
        sol["time"] += first["time"]
        sol["x0"] = first["x0"]
        sol["group_std"] = group_std
    return sol


def _result(prob: Problem, sol: dict, elapsed: float) -> IdentificationResult:
    x = sol["x"]
    r = prob.residuals(x)
    J = prob.jacobian(x)
    n, p = r.size, prob.n_free
    dof = max(n - p, 1)
    ssr = float(r @ r)
    s2 = ssr / dof
    # Gauss-Newton covariance, via SVD of the column-scaled Jacobian
    scale = np.abs(x)
    U, sv, Vt = np.linalg.svd(J * scale, full_matrices=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    inv = (Vt.T / sv**2) @ Vt if sv[-1] > 0 else np.full((p, p), np.inf)
    cov_free = s2 * inv * np.outer(scale, scale)
    tq = float(stats.t.ppf(0.975, dof))
    cov = np.full((3, 3), np.nan)
    idx = list(prob.free)
    cov[np.ix_(idx, idx)] = cov_free
    if not prob.ratio_mode:  # a given parameter is known exactly
        fixed_idx = [i for i in range(3) if i not in prob.free]
        cov[fixed_idx, :] = 0.0
        cov[:, fixed_idx] = 0.0
    theta = prob.full_theta(x)
    theta_full = theta.copy()
    if prob.ratio_mode:  # x = [k/m, d/m] with m = 1
        ratios = {"k/m": (x[0], math.sqrt(cov_free[0, 0])), "d/m": (x[1], math.sqrt(cov_free[1, 1]))}
        theta_full = np.full(3, np.nan)
        cov = np.full((3, 3), np.nan)
    else:
        k, d, m = theta
        gk = np.array([1 / m, 0, -k / m**2])
        gd = np.array([0, 1 / m, -d / m**2])
        c3 = np.nan_to_num(cov)
        ratios = {"k/m": (k / m, math.sqrt(max(gk @ c3 @ gk, 0))),
                  "d/m": (d / m, math.sqrt(max(gd @ c3 @ gd, 0)))}
    se = np.sqrt(np.abs(np.diag(cov)))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(se, se)
    zb, hn = prob.stride_heights(theta)
    per = []
    for i, s in enumerate(prob.strides):
        per.append({"h": s.h, "h_next": s.h_next, "z_bottom": s.z_bottom,
                    "h_next_fit": float(hn[i]), "z_bottom_fit": float(zb[i]),
                    "r_apex": float(hn[i] - s.h_next), "r_bottom": float(zb[i] - s.z_bottom)})
    if prob.fit == "trajectory":
        per_rms = np.sqrt(np.bincount(prob.sample_stride, r**2) / np.bincount(prob.sample_stride))
        for i, q in enumerate(per):
            q["rms_trajectory"] = float(per_rms[i])
    stride_logs = [seg.log.path for seg in prob.segmentations for _ in seg.strides]
    for q, lp in zip(per, stride_logs):
        q["log"] = lp
    verdict, ident = verdict_for(prob, theta_full, se, ratios, cond)
    ok_valid = bool(prob.valid(x).all())
    return IdentificationResult(
        k=float(theta_full[0]), d=float(theta_full[1]), m=float(theta_full[2]),
        stderr=se, ci95=np.column_stack([theta_full - tq * se, theta_full + tq * se]),
        cov=cov, corr=corr, ratios={k_: [float(v[0]), float(v[1])] for k_, v in ratios.items()},
        identifiable=ident, verdict=verdict, condition_number=cond,
        rho0=prob.rho0, m_leg=prob.m_leg, g=prob.g, use_bottom=prob.use_bottom,
        fit=prob.fit, liftoff=prob.liftoff, m_given=None if 2 in prob.free or prob.ratio_mode
        else float(prob.theta_fixed[2]),
        n_logs=len(prob.segmentations), n_strides=len(prob.strides), n_residuals=n,
        sigma=math.sqrt(s2), ssr=ssr, t_quantile=tq,
        solver={"status": sol["status"], "success": sol["success"], "iterations": sol["iterations"],
                "nlp_time": sol["time"], "total_time": elapsed, "all_strides_valid": ok_valid,
                "x0": [float(v) for v in sol["x0"]],
                "weights_apex_bottom": [float(v) for v in getattr(prob, "weights", [1.0, 1.0])],
                "group_std_apex_bottom": [float(v) for v in sol.get("group_std", [np.nan] * 2)]},
        strides=per, logs=[seg.log.path for seg in prob.segmentations],
        _segmentations=prob.segmentations,
    )

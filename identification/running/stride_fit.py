"""Identifying ``k`` and ``d`` from running strides with the exact return map (thesis' ESM).

Every stride ``n`` of every log gives a measured apex ``X_n`` (covariance ``C_n``, from
the flight fit), the controls ``u_n`` read from the log and the next measured apex
``X_{n+1}``.  All strides go into one weighted least-squares problem

    min_q  sum_n  r_n^T r_n,   r_n = W_n^{-1/2} (X_{n+1} - f(X_n, u_n(q), [k, d])),
    W_n = C_{n+1} + A_n C_n A_n^T + B_n C_u,n B_n^T,   A_n = df/dX,  B_n = df/du,

with ``f`` the model's exact map (a CasADi Function, mapped over the strides, its
Jacobians by AD) and ``C_u,n`` the variance of the controls read from the log (leg-angle
quantisation, the torque-profile fit's covariance) and ``q = [k, d]`` plus, on request, a hip-torque gain (measured torque
times the gain) and a touchdown-angle bias (added to the measured angle).  The weights
are evaluated at the start and again at the solution (one re-solve).  It is solved by
the bounded Levenberg-Marquardt of :mod:`slipcas.identification.lm`; the covariance
is ``s^2 (J^T J)^-1`` (``s^2`` the residual variance per degree of freedom, ~1 when the
apex and control covariances are right), intervals ``+- t_{0.975} stderr``.  The same problem with
the approximate analytic map (AAS) is solved beside it and its bias reported.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, Sequence

import casadi as ca
import numpy as np
from scipy import stats

from slipcas.atomic import replacing
from slipcas.errors import SlipcasError
from slipcas.models.base import HopperModel

from ..lm import levenberg_marquardt
from ..result import HALF_WIDTH_BAD, HALF_WIDTH_GOOD, _half_width, _jsonable
from .log_io import as_run_logs
from .strides import RunStride, segment_run

__all__ = ["RunningIdentificationResult", "identify_running", "stride_controls", "ControlsError",
           "PARAM_UNITS"]

PARAM_UNITS = {"k": "N/m", "d": "N s/m", "torque_gain": "-", "angle_bias": "rad"}


class ControlsError(SlipcasError, ValueError):
    """A model control that the log does not hold (e.g. ``rho_td`` without a ``rho`` column)."""


def _torque_cov(model, t, tau, u: np.ndarray, names) -> dict:
    """Variances of ``tau0`` and ``t_f`` from the torque-profile fit: Gauss-Newton covariance
    ``s^2 (J^T J)^+`` of the model's ``torque_samples`` against the logged torques, ``s`` the
    residual standard deviation (a control the samples do not see, e.g. ``t_f`` beyond
    liftoff, gets variance 0)."""
    i0, i1 = names.index("tau0"), names.index("t_f")
    base = model.torque_samples(t, u)
    r = tau - base
    n = t.size
    if n < 4:
        return {}
    s2 = float(r @ r) / (n - 2)
    columns = []
    for i, h in ((i0, 1e-4 * max(1.0, abs(u[i0]))), (i1, 1e-5)):
        up, um = u.copy(), u.copy()
        up[i] += h
        um[i] -= h
        columns.append((model.torque_samples(t, up) - model.torque_samples(t, um)) / (2 * h))
    J = np.column_stack(columns)
    C = s2 * np.linalg.pinv(J.T @ J)
    return {"tau0": float(C[0, 0]), "t_f": float(C[1, 1])}


def stride_controls(model, s: RunStride, torque: Sequence[float] | None = None, log: str = "",
                    with_cov: bool = False):
    """The controls ``u`` (3) of ``model`` for one measured stride, by control name.

    ``theta_td`` is the leg angle at touchdown; ``rho_td`` / ``rho_lo`` the logged leg
    length before touchdown and at liftoff; ``tau0`` and ``t_f`` the model's torque
    profile fitted to the logged stance torques (``model.torque_controls``), or
    ``torque = (tau0, t_f)`` (N m, s) when the log has no torque column.

    Raises
    ------
    ControlsError
        A control the log cannot give.
    """
    vals: dict[str, float] = {"theta_td": s.theta_td}
    if math.isfinite(s.rho_td):
        vals["rho_td"] = s.rho_td
        vals["rho_lo"] = s.rho_lo
    need = set(model.control_names)
    if need & {"tau0", "t_f"}:
        if s.tau_samples.size:
            fit = getattr(model, "torque_controls", None)
            if fit is None:
                raise ControlsError(f"{type(model).__name__} has no torque_controls() to read tau0, t_f "
                                    f"from a torque column")
            inside = s.t_stance_samples >= 0
            vals["tau0"], vals["t_f"] = fit(s.t_stance_samples[inside], s.tau_samples[inside], s.t_stance)
        elif torque is not None:
            vals["tau0"], vals["t_f"] = float(torque[0]), float(torque[1])
        else:
            raise ControlsError(f"{log}: the log has no tau column: the {type(model).__name__} controls "
                                f"tau0 and t_f need one, or give torque=(tau0 [N m], t_f [s]) (CLI --torque TAU0 T_F)")
    missing = [n for n in model.control_names if n not in vals]
    if missing:
        raise ControlsError(f"{log}: {type(model).__name__} needs control(s) {missing}, which need a "
                            f"'rho [m]' column (leg length) in the log")
    u = np.array([vals[n] for n in model.control_names], dtype=float)
    if not with_cov:
        return u
    var = {"theta_td": s.var_theta_td, "rho_td": s.var_rho, "rho_lo": s.var_rho}
    if (need & {"tau0", "t_f"}) and s.tau_samples.size and hasattr(model, "torque_samples"):
        inside = s.t_stance_samples >= 0
        var.update(_torque_cov(model, s.t_stance_samples[inside], s.tau_samples[inside], u,
                               list(model.control_names)))
    return u, np.diag([var.get(n, 0.0) for n in model.control_names])


def _jac_function(model, kind: str, gain_idx: int | None, bias_idx: int | None,
                  wrt_X: bool = True) -> ca.Function:
    """``(X, u, q) -> (X_next, J_q, J_Xu, valid)`` for ``q = [k, d, (gain), (bias)]``, cached
    (``J_Xu``: 2 x 5, with respect to ``X`` and the logged ``u``); ``wrt_X=False``: ``J_Xu`` is
    left out (zeros), which halves the cost of the derivatives the iterations need."""

    def build():
        f = model.exact_map() if kind == "exact" else model.approx_map(**model.default_approx_options)
        nq = 2 + (gain_idx is not None) + (bias_idx is not None)
        X, u, q = ca.MX.sym("X", 2), ca.MX.sym("u", 3), ca.MX.sym("q", nq)
        parts = [u[i] for i in range(3)]
        j = 2
        if gain_idx is not None:
            parts[gain_idx] = parts[gain_idx] * q[j]
            j += 1
        if bias_idx is not None:
            parts[bias_idx] = parts[bias_idx] + q[j]
        out = f(X=X, u=ca.vertcat(*parts), p=q[:2])
        Xn = out["X_next"]
        if wrt_X:
            J = ca.jacobian(Xn, ca.vertcat(q, X, u))  # one Jacobian (cheaper than three)
            Jq, JX = J[:, :nq], J[:, nq:]
        else:
            Jq, JX = ca.jacobian(Xn, q), ca.MX.zeros(2, 5)
        return ca.Function(f"running_{kind}_jac", [X, u, q], [Xn, Jq, JX, out["valid"]],
                           ["X", "u", "q"], ["X_next", "J_q", "J_X", "valid"])

    return model.cached_function(("running_fit", kind, gain_idx, bias_idx, wrt_X), build)


@dataclass
class RunningIdentificationResult:
    """Estimates of ``k`` (N/m), ``d`` (N s/m) [and options] from running strides.

    ``names`` orders :attr:`estimate`, :attr:`stderr`, :attr:`ci95` (``(n, 2)``), :attr:`cov`
    and :attr:`corr`; :attr:`strides` holds per stride the measured and predicted next
    apex and the residuals (m, m/s; ``r_norm`` divided by their standard deviations);
    :attr:`approx` the same fit with the AAS map and its bias relative to this one (%).
    """

    k: float
    d: float
    names: list
    estimate: np.ndarray
    stderr: np.ndarray
    ci95: np.ndarray
    cov: np.ndarray
    corr: np.ndarray
    identifiable: dict
    verdict: str
    identified: bool
    reasons: list
    map: str
    model: str
    n_logs: int
    n_strides: int
    sigma: float
    condition_number: float
    t_quantile: float
    solver: dict
    strides: list
    logs: list
    excluded: list = field(default_factory=list)
    approx: dict = field(default_factory=dict)

    def param(self, name: str) -> tuple[float, float, float, float]:
        """``(estimate, stderr, lo95, hi95)`` of one parameter."""
        i = self.names.index(name)
        return (float(self.estimate[i]), float(self.stderr[i]), float(self.ci95[i, 0]), float(self.ci95[i, 1]))

    @property
    def residuals(self) -> np.ndarray:
        """``(n_strides, 2)`` next-apex residuals ``[z, ydot]``, measured minus predicted (m, m/s)."""
        return np.array([s["residual"] for s in self.strides])

    def summary(self) -> str:
        """Estimates, intervals, AAS comparison, exclusions and the verdict as text."""
        lines = [f"Running identification ({self.map} map, {self.model}): {self.n_strides} strides from "
                 f"{self.n_logs} log(s)",
                 f"  {'quantity':<12}{'estimate':>12}{'std.err':>11}{'95 % interval':>28}  unit"]
        for i, n in enumerate(self.names):
            lo, hi = self.ci95[i]
            lines.append(f"  {n:<12}{self.estimate[i]:>12.6g}{self.stderr[i]:>11.3g}"
                         f"{f'[{lo:.6g}, {hi:.6g}]':>28}  {PARAM_UNITS[n]}")
        if len(self.names) > 1 and np.all(np.isfinite(self.corr)):
            lines.append(f"  correlation k-d {self.corr[0, 1]:+.3f}")
        r = self.residuals
        lines.append(f"  next-apex residuals: z {1e3 * np.sqrt(np.mean(r[:, 0] ** 2)):.3g} mm rms, ydot "
                     f"{1e3 * np.sqrt(np.mean(r[:, 1] ** 2)):.3g} mm/s rms; residual scale s = {self.sigma:.3g} "
                     f"(1 = as the apex and control covariances predict)")
        a = self.approx
        if a.get("k") is not None:
            lines.append(f"  AAS map fit: k = {a['k']:.6g} N/m ({a['k_bias_percent']:+.2f} %), d = {a['d']:.6g} "
                         f"N s/m ({a['d_bias_percent']:+.2f} %), residual scale {a['sigma']:.3g}")
        elif a.get("error"):
            lines.append(f"  AAS map fit: not available ({a['error']})")
        if self.excluded:
            lines.append(f"  excluded ({len(self.excluded)} span(s)):")
            lines += [f"    {Path(str(e['log'])).name}: {e['t_start']:.3f}-{e['t_end']:.3f} s  {e['reason']}"
                      for e in self.excluded]
        lines.append(f"  {self.solver['name']}: {self.solver['status']} in {self.solver['iterations']} iterations")
        lines.append(f"  verdict: {self.verdict}")
        return "\n".join(lines)

    def to_json(self, path: str | Path | None = None) -> str:
        """JSON text (NaN as null); written atomically to ``path`` when given."""
        d = {f.name: _jsonable(getattr(self, f.name)) for f in fields(self)}
        d["units"] = {n: PARAM_UNITS[n] for n in self.names}
        text = json.dumps(d, indent=2)
        if path is not None:
            with replacing(Path(path)) as tmp:
                Path(tmp).write_text(text + "\n")
        return text

    @classmethod
    def from_json(cls, text: str | Path) -> "RunningIdentificationResult":
        """Inverse of :meth:`to_json` (text or a path)."""
        if isinstance(text, Path) or not str(text).lstrip().startswith("{"):
            text = Path(text).read_text()
        d = json.loads(text)
        d.pop("units", None)
        for key in ("estimate", "stderr", "ci95", "cov", "corr"):
            d[key] = np.array([[math.nan if x is None else x for x in row] if isinstance(row, list)
                               else (math.nan if row is None else row) for row in d[key]], dtype=float)
        return cls(**{f.name: d[f.name] for f in fields(cls) if f.name in d})


def _fit_once(fn, fn_w, Xa, U, Xb, Ca, Cb, Cu, q0, lb, ub, max_iter):
    N = Xa.shape[1]
    nq = q0.size

    def weights(q):
        _, _, JXu, _ = fn_w(Xa, U, ca.repmat(ca.DM(q), 1, N))
        JXu = np.asarray(JXu).reshape(2, N, 5).transpose(1, 0, 2)  # (N, 2, 5): stride, row, col
        JX, JU = JXu[:, :, :2], JXu[:, :, 2:]
        W = Cb + JX @ Ca @ JX.transpose(0, 2, 1) + JU @ Cu @ JU.transpose(0, 2, 1)
        return np.linalg.cholesky(np.linalg.inv(W)).transpose(0, 2, 1)  # L^T with L L^T = W^-1

    def residuals(q, Lt):
        Xp, Jq, _, valid = fn(Xa, U, ca.repmat(ca.DM(q), 1, N))
        Xp = np.asarray(Xp)
        Jq = np.asarray(Jq).reshape(2, N, nq).transpose(1, 0, 2)  # (N, 2, nq)
        e = (Xb - Xp).T  # (N, 2)
        r = np.einsum("nij,nj->ni", Lt, e).ravel()
        J = -np.einsum("nij,njk->nik", Lt, Jq).reshape(2 * N, nq)
        ok = bool(np.all(np.asarray(valid) > 0.5)) and np.all(np.isfinite(r))
        return r, J, ok, Xp

    Lt = weights(q0)
    res = None
    q = q0
    total_it = 0
    for _ in range(2):  # weights at the start, then at the solution
        res = levenberg_marquardt(lambda x: residuals(x, Lt)[:3], q, lb, ub, max_iter=max_iter)
        total_it += res.iterations
        if not np.all(np.isfinite(res.x)) or res.status == "invalid_start":
            break
        q = res.x
        try:
            Lt = weights(q)
        except np.linalg.LinAlgError:
            break
    r, J, ok, Xp = residuals(q, Lt)
    return q, r, J, ok, Xp, Lt, res, total_it


def _assess(names, est, ci):
    out = {}
    for i, n in enumerate(names):
        if n == "angle_bias":
            half = (ci[i, 1] - ci[i, 0]) / 2
            out[n] = "identified" if math.isfinite(half) and half < 0.01 else f"+- {half:.3g} rad"
            continue
        half = _half_width(est[i], *ci[i])
        if not math.isfinite(half):
            out[n] = "not identifiable (rank-deficient Jacobian)"
        elif half < HALF_WIDTH_GOOD:
            out[n] = "identified"
        elif half < HALF_WIDTH_BAD:
            out[n] = f"poorly determined (95 % interval +-{100 * half:.0f} %)"
        else:
            out[n] = f"not determined by these data (95 % interval +-{100 * half:.0f} %)"
    return out


def identify_running(
    logs: Any,
    model: HopperModel,
    *,
    map: str = "exact",
    p0: Sequence[float] | None = None,
    torque_gain: bool = False,
    angle_bias: bool = False,
    torque: Sequence[float] | None = None,
    compare_approx: bool = True,
    max_iter: int = 100,
    **read_options,
) -> RunningIdentificationResult:
    """Identify ``k`` and ``d`` from the strides of running logs.

    Parameters
    ----------
    logs : path, RunLog or a sequence of them
        Running logs (:func:`~slipcas.identification.read_run_log` format).
    model : HopperModel
        The model whose map predicts the strides (``m``, ``rho0``, ``g`` are taken from it),
        e.g. ``slipcas.TdSlip(m=2.58, rho0=0.225)``.
    map : {"exact", "approx"}
        The map of the main fit (default the exact map).
    p0 : (k, d), optional
        Start (N/m, N s/m); default ``k = m (pi / mean stance time)**2``, ``d`` 2 % of
        critical damping.
    torque_gain : bool
        Also fit a gain on the logged hip torque (a model with a ``tau0`` control).
    angle_bias : bool
        Also fit a bias (rad) added to the logged touchdown angles.
    torque : (tau0, t_f), optional
        Constant torque controls (N m, s) for logs without a torque column.
    compare_approx : bool
        Also fit with the other map and report its bias.
    max_iter : int
        Levenberg-Marquardt iterations per solve.
    **read_options
        Passed to :func:`~slipcas.identification.read_run_log` for paths.

    Returns
    -------
    RunningIdentificationResult

    Raises
    ------
    RunLogError, UnitError, NoStrides
        A log that cannot be read or holds no strides (file, row, reason).
    ControlsError
        The logs lack what the model's controls need.
    ValueError
        Bad options (the message names them).
    """
    if map not in ("exact", "approx"):
        raise ValueError(f"map must be 'exact' or 'approx', got {map!r}")
    runs = as_run_logs(logs, **read_options)
    names, gain_idx, bias_idx = _fit_names(model, torque_gain, angle_bias)
    segs = [segment_run(r, model.rho0, g=model.g) for r in runs]
    data = _stride_data(model, segs, torque)
    N = data.n
    q0, lb, ub = _start_and_bounds(model, p0, data, torque_gain, angle_bias)

    def solve(kind):
        fn = _jac_function(model, kind, gain_idx, bias_idx, wrt_X=False).map(N, "thread", 2)
        fn_w = _jac_function(model, kind, gain_idx, bias_idx, wrt_X=True).map(N, "thread", 2)
        return _fit_once(fn, fn_w, data.Xa, data.U, data.Xb, data.Ca, data.Cb, data.Cu, q0, lb, ub, max_iter)

    q, r, J, ok, Xp, Lt, res, iters = solve(map)
    st = _statistics(q, r, J, N)
    labels = _assess(names, q, st["ci"])
    reasons, verdict = _verdict(names, labels, res, ok, st["cond"], st["s2"])
    excluded = [{"log": seg.log.path, "t_start": e.t_start, "t_end": e.t_end, "reason": e.reason,
                 "kind": e.kind} for seg in segs for e in seg.excluded]
    approx = _compare_maps(solve, map, q, st["dof"]) if compare_approx else {}
    return RunningIdentificationResult(
        k=float(q[0]), d=float(q[1]), names=names, estimate=q, stderr=st["se"], ci95=st["ci"], cov=st["cov"],
        corr=st["corr"], identifiable=labels, verdict=verdict, identified=not reasons, reasons=reasons, map=map,
        model=repr(model), n_logs=len(runs), n_strides=N, sigma=math.sqrt(st["s2"]),
        condition_number=st["cond"], t_quantile=st["tq"],
        solver={"name": "lm", "status": res.status, "iterations": iters, "evaluations": res.evaluations,
                "time": res.time},
        strides=_stride_rows(data, Xp, Lt), logs=[r.path for r in runs], excluded=excluded, approx=approx)


def _fit_names(model, torque_gain: bool, angle_bias: bool) -> tuple[list[str], int | None, int | None]:
    """The fitted parameters' names and the control indices of the torque gain and the
    angle bias (None when not fitted)."""
    names = ["k", "d"]
    gain_idx = bias_idx = None
    if torque_gain:
        if "tau0" not in model.control_names:
            raise ValueError(f"torque_gain: {type(model).__name__} has no torque control tau0")
        gain_idx = model.control_names.index("tau0")
        names.append("torque_gain")
    if angle_bias:
        bias_idx = model.control_names.index("theta_td")
        names.append("angle_bias")
    return names, gain_idx, bias_idx


@dataclass
class _StrideData:
    """The strides of every log as columns: apexes ``Xa`` -> ``Xb`` (2 x N), controls ``U``
    (3 x N), their covariances (N x ...), and ``(log index, stride index, stride)``."""

    Xa: np.ndarray
    Xb: np.ndarray
    Ca: np.ndarray
    Cb: np.ndarray
    U: np.ndarray
    Cu: np.ndarray
    meta: list

    @property
    def n(self) -> int:
        return len(self.meta)


def _stride_data(model, segs, torque) -> _StrideData:
    """Apexes, controls and covariances of every stride of ``segs``."""
    Xa, Xb, Ca, Cb, U, Cu, meta = [], [], [], [], [], [], []
    for li, seg in enumerate(segs):
        for si, s in enumerate(seg.strides):
            Xa.append(s.apex.X)
            Xb.append(s.apex_next.X)
            Ca.append(s.apex.cov)
            Cb.append(s.apex_next.cov)
            u, cu = stride_controls(model, s, torque, seg.log.path, with_cov=True)
            U.append(u)
            Cu.append(cu)
            meta.append((li, si, s))
    return _StrideData(np.array(Xa).T, np.array(Xb).T, np.array(Ca), np.array(Cb), np.array(U).T,
                       np.array(Cu), meta)


def _start_and_bounds(model, p0, data: _StrideData, torque_gain: bool, angle_bias: bool):
    """``(q0, lb, ub)``: the start (default ``k = m (pi / mean stance time)**2``, ``d`` 2 %
    of critical damping) and the box of the fit; ValueError for a bad ``p0``."""
    if p0 is None:
        t_st = np.mean([s.t_stance for _, _, s in data.meta])
        k0 = model.m * (math.pi / t_st) ** 2
        p0 = (k0, 0.04 * math.sqrt(k0 * model.m))
    p0 = np.asarray(p0, dtype=float)
    if p0.shape != (2,) or not np.all(np.isfinite(p0)) or p0[0] <= 0 or p0[1] < 0:
        raise ValueError(f"p0 must be (k > 0 [N/m], d >= 0 [N s/m]), got {p0!r}")
    start = list(p0) + ([1.0] if torque_gain else []) + ([0.0] if angle_bias else [])
    lower = [p0[0] / 20, 1e-6] + ([0.2] if torque_gain else []) + ([-0.2] if angle_bias else [])
    upper = [p0[0] * 20, 2 * math.sqrt(20 * p0[0] * model.m)] + ([5.0] if torque_gain else []) + \
        ([0.2] if angle_bias else [])
    q0, lb, ub = np.array(start), np.array(lower), np.array(upper)
    q0[1] = max(q0[1], 1e-3)
    return q0, lb, ub


def _statistics(q: np.ndarray, r: np.ndarray, J: np.ndarray, N: int) -> dict:
    """Residual variance, covariance, standard errors, 95 % intervals (Student t) and
    correlations of the estimate ``q`` from ``N`` strides (2 residuals each)."""
    nq = q.size
    dof = max(2 * N - nq, 1)
    s2 = float(r @ r) / dof
    JtJ = J.T @ J
    try:
        cond = float(np.linalg.cond(JtJ))
        cov = s2 * np.linalg.inv(JtJ)
    except np.linalg.LinAlgError:
        cond, cov = math.inf, np.full((nq, nq), math.nan)
    se = np.sqrt(np.maximum(np.diag(cov), 0.0))
    tq = float(stats.t.ppf(0.975, dof))
    ci = np.column_stack([q - tq * se, q + tq * se])
    corr = cov / np.outer(se, se) if np.all(se > 0) else np.full_like(cov, math.nan)
    return {"dof": dof, "s2": s2, "cond": cond, "cov": cov, "se": se, "tq": tq, "ci": ci, "corr": corr}


def _verdict(names, labels: dict, res, ok: bool, cond: float, s2: float) -> tuple[list[str], str]:
    """``(reasons, verdict)``: why the fit does not identify the parameters (empty when it
    does) and the one-line verdict."""
    reasons = []
    if not res.success:
        reasons.append(f"the solver did not converge ({res.status})")
    if not ok:
        reasons.append("the fitted model does not complete every measured stride")
    if cond > 1e12:
        reasons.append(f"rank-deficient Jacobian (condition number {cond:.2g}): the strides do not "
                       f"separate the parameters")
    if math.sqrt(s2) > 5:
        reasons.append(f"residuals {math.sqrt(s2):.2g} times what the apex and control covariances explain: the "
                       f"model, its constants (m, rho0) or the controls read from the log do not fit")
    if reasons:
        return reasons, "not identified: " + "; ".join(reasons)
    bad = [n for n in names if labels[n] != "identified"]
    return reasons, ("identified: all 95 % intervals within +-5 %" if not bad else
                     "identified, but " + "; ".join(f"{n}: {labels[n]}" for n in bad))


def _stride_rows(data: _StrideData, Xp: np.ndarray, Lt) -> list[dict]:
    """One row per stride: inputs, prediction, residual and residual in standard deviations."""
    sd = np.sqrt(np.stack([np.diag(np.linalg.inv(Lt[i].T @ Lt[i])) for i in range(data.n)]))
    rows = []
    for i, (li, si, s) in enumerate(data.meta):
        e = data.Xb[:, i] - Xp[:, i]
        rows.append({"log": li, "stride": si, "t_apex": s.apex.t_apex, "X": data.Xa[:, i], "u": data.U[:, i],
                     "X_next": data.Xb[:, i], "X_pred": Xp[:, i], "residual": e, "r_norm": e / sd[i]})
    return rows


def _compare_maps(solve, map: str, q: np.ndarray, dof: int) -> dict:
    """The fit with the other map and its bias against ``q`` (or the error it raised)."""
    other = "approx" if map == "exact" else "exact"
    try:
        qa, ra, _, oka, _, _, resa, _ = solve(other)
        return {"map": other, "k": float(qa[0]), "d": float(qa[1]),
                "k_bias_percent": 100 * (qa[0] - q[0]) / q[0],
                "d_bias_percent": 100 * (qa[1] - q[1]) / q[1],
                "sigma": math.sqrt(float(ra @ ra) / dof), "status": resa.status, "valid": bool(oka)}
    except (SlipcasError, ValueError, RuntimeError) as exc:
        return {"map": other, "error": " ".join(str(exc).split())}

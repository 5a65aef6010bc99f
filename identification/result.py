"""The result of :func:`slipcas.identification.identify`: estimates, error bars, verdict."""
from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

__all__ = ["IdentificationResult", "verdict_for", "PARAM_NAMES", "PARAM_UNITS"]

PARAM_NAMES = ("k", "d", "m")
PARAM_UNITS = {"k": "N/m", "d": "N s/m", "m": "kg", "k/m": "1/s^2", "d/m": "1/s"}
#: A parameter counts as identified when its 95 % interval is within +-5 % of the estimate.
HALF_WIDTH_GOOD = 0.05
#: ... and as not determined by the data when the half-width exceeds 50 %.
HALF_WIDTH_BAD = 0.5


def prob_t(prob) -> float:
    """Student-t 97.5 % quantile for the problem's degrees of freedom."""
    from scipy import stats

    return float(stats.t.ppf(0.975, max(prob.n_residuals - prob.n_free, 1)))


def verdict_for(prob, theta, se, ratios, cond) -> tuple[str, dict]:
    """Identifiability verdict (text) and per-parameter labels."""
    if prob.ratio_mode:
        why = ("not identifiable: with m_leg = 0 the stride model depends on k/m and d/m "
               "only; give the mass (m=...) or a nonzero m_leg")
        ident = {"k": why, "d": why, "m": why}
        rk, rd = ratios["k/m"], ratios["d/m"]
        text = (f"k, d and m are not separately identifiable (m_leg = 0): only "
                f"k/m = {rk[0]:.6g} +/- {rk[1]:.2g} 1/s^2 and d/m = {rd[0]:.6g} +/- "
                f"{rd[1]:.2g} 1/s are. Give the mass with m=... (CLI --mass) or use a nonzero "
                f"m_leg.")
        return text, ident
    ident = {}
    for i, name in enumerate(PARAM_NAMES):
        if i not in prob.free:
            ident[name] = "given"
            continue
        half = prob_t(prob) * se[i] / abs(theta[i]) if theta[i] else math.inf
        if not np.isfinite(half) or cond > 1e8:
            ident[name] = "not identifiable (rank-deficient Jacobian)"
        elif half < HALF_WIDTH_GOOD:
            ident[name] = "identified"
        elif half < HALF_WIDTH_BAD:
            ident[name] = f"poorly determined (95 % interval +-{100 * half:.0f} %)"
        else:
            ident[name] = f"not determined by these data (95 % interval +-{100 * half:.0f} %)"
    bad = [n for n, v in ident.items() if v not in ("identified", "given")]
    if not bad:
        text = "all estimated parameters identified (95 % intervals within +-5 %)"
    else:
        text = "; ".join(f"{n}: {ident[n]}" for n in bad)
        if "m" in bad and not prob.use_bottom and prob.fit == "heights":
            text += ". Apex heights alone determine m poorly; fit with bottom heights."
    return text, ident


def _jsonable(v):
    if isinstance(v, np.ndarray):
        return [_jsonable(x) for x in v.tolist()]
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (float, np.floating)):
        v = float(v)
        return v if math.isfinite(v) else None  # JSON has no NaN: null
    if isinstance(v, (np.integer,)):
        return int(v)
    if isinstance(v, np.bool_):
        return bool(v)
    return v


def _unjson(v):
    if v is None:
        return math.nan
    if isinstance(v, list):
        return np.array([_unjson(x) for x in v], dtype=float)
    return v


@dataclass
class IdentificationResult:
    """Estimates of ``[k, d, m]`` (N/m, N s/m, kg) with Gauss-Newton error bars.

    ``k``, ``d``, ``m`` are NaN when not identifiable (``m_leg = 0``, mass not given);
    ``ratios`` then holds ``k/m`` and ``d/m`` as ``[value, stderr]``.  ``stderr``,
    ``ci95`` (``(3, 2)``, 95 % Student-t intervals), ``cov`` and ``corr`` are in the order
    ``k, d, m``; a given mass has zero standard error.  ``strides`` holds, per stride,
    the measured and fitted bottom and next-apex heights and their residuals (m).
    """

    k: float
    d: float
    m: float
    stderr: np.ndarray
    ci95: np.ndarray
    cov: np.ndarray
    corr: np.ndarray
    ratios: dict
    identifiable: dict
    verdict: str
    condition_number: float
    rho0: float
    m_leg: float
    g: float
    use_bottom: bool
    fit: str
    liftoff: str
    m_given: float | None
    n_logs: int
    n_strides: int
    n_residuals: int
    sigma: float
    ssr: float
    t_quantile: float
    solver: dict
    strides: list
    logs: list
    _segmentations: list | None = field(default=None, repr=False, compare=False)

    @property
    def theta(self) -> np.ndarray:
        """``[k, d, m]``."""
        return np.array([self.k, self.d, self.m])

    @property
    def residuals(self) -> np.ndarray:
        """``(n_strides, 2)`` per-stride (apex, bottom) residuals, model minus measured, m."""
        return np.array([[s["r_apex"], s["r_bottom"]] for s in self.strides])

    def summary(self) -> str:
        """A human-readable table of estimates, intervals and the verdict."""
        mode = ("trajectory (all samples)" if self.fit == "trajectory" else
                "apex + bottom heights" if self.use_bottom else "apex heights only")
        lines = [
            f"Vertical-hop identification: {self.n_strides} strides from {self.n_logs} log(s), "
            f"fit: {mode}",
            f"  rho0 = {self.rho0:g} m, m_leg = {self.m_leg:g} kg, g = {self.g:g} m/s^2, "
            f"liftoff = {self.liftoff}",
            f"  {'param':<6}{'estimate':>12}{'std.err':>11}{'95 % interval':>26}  unit",
        ]
        for i, n in enumerate(PARAM_NAMES):
            u = PARAM_UNITS[n]
            v = self.theta[i]
            if not math.isfinite(v):
                lines.append(f"  {n:<6}{'--':>12}{'--':>11}{'not identifiable':>26}  {u}")
            elif self.identifiable.get(n) == "given":
                lines.append(f"  {n:<6}{v:>12.6g}{'(given)':>11}{'':>26}  {u}")
            else:
                lo, hi = self.ci95[i]
                lines.append(f"  {n:<6}{v:>12.6g}{self.stderr[i]:>11.3g}"
                             f"{f'[{lo:.5g}, {hi:.5g}]':>26}  {u}")
        for n, (v, s) in self.ratios.items():
            lines.append(f"  {n:<6}{v:>12.6g}{s:>11.3g}{'':>26}  {PARAM_UNITS[n]}")
        if math.isfinite(self.k) and all(np.isfinite(self.corr[np.ix_([0, 1], [0, 1])]).ravel()):
            c = self.corr
            pairs = [("k", "d", 0, 1), ("k", "m", 0, 2), ("d", "m", 1, 2)]
            txt = ", ".join(f"{a}-{b} {c[i, j]:+.3f}" for a, b, i, j in pairs if np.isfinite(c[i, j]))
            lines.append(f"  correlations: {txt}")
        gs = self.solver.get("group_std_apex_bottom")
        if gs and all(v is not None and math.isfinite(v) for v in gs):
            lines.append(f"  unweighted residual std: apex {gs[0] * 1e3:.3g} mm, bottom "
                         f"{gs[1] * 1e3:.3g} mm (groups weighted by their inverse)")
        lines.append(f"  residual std {self.sigma * 1e3:.3g} mm over {self.n_residuals} residuals; "
                     f"Ipopt: {self.solver['status']} in {self.solver['iterations']} iterations")
        if not self.solver.get("all_strides_valid", True):
            lines.append("  WARNING: the fitted model does not complete every stride")
        lines.append(f"  verdict: {self.verdict}")
        return "\n".join(lines)

    # -- JSON -----------------------------------------------------------------------
    def to_json(self, path: str | Path | None = None) -> str:
        """The result as JSON text (NaN written as null); also written to ``path`` atomically."""
        d = {f.name: _jsonable(getattr(self, f.name)) for f in fields(self)
             if not f.name.startswith("_")}
        d["units"] = PARAM_UNITS
        text = json.dumps(d, indent=2)
        if path is not None:
            _atomic_write_text(Path(path), text + "\n")
        return text

    @classmethod
    def from_json(cls, text: str) -> "IdentificationResult":
        """Inverse of :meth:`to_json` (text, or a path to a JSON file)."""
        if not text.lstrip().startswith("{"):
            text = Path(text).read_text()
        d = json.loads(text)
        d.pop("units", None)
        for key in ("stderr", "ci95", "cov", "corr"):
            d[key] = _unjson(d[key])
        for key in ("k", "d", "m", "condition_number", "sigma", "ssr"):
            d[key] = math.nan if d[key] is None else float(d[key])
        return cls(**{f.name: d[f.name] for f in fields(cls) if not f.name.startswith("_")})

    # -- plot -----------------------------------------------------------------------
    def plot(self, path: str | Path, stride: int = 0):
        """Measured vs fitted heights over one stride, apex and bottom marked (Fig. 4.10/4.11).

        Parameters
        ----------
        path : str or pathlib.Path
            PNG (or any matplotlib format) to write; written atomically.
        stride : int
            Index into :attr:`strides`.
        """
        from .plotting import plot_stride

        return plot_stride(self, path, stride)


def _atomic_write_text(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(prefix=path.name, suffix=".tmp", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise

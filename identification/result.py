"""The result of :func:`slipcas.identification.identify`: estimates, intervals, verdict."""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, fields
from pathlib import Path

import numpy as np

from slipcas.atomic import replacing
from slipcas.figures import short_repr

from . import plotting
from .log_io import read_hop_log
from .plotting import plot_stride
from .segmentation import segment

__all__ = ["IdentificationResult", "assess_labels", "PARAM_NAMES", "PARAM_UNITS",
           "RATIO_NAMES"]

PARAM_NAMES = ("k", "d", "m")
RATIO_NAMES = ("k/m", "d/m", "r")
PARAM_UNITS = {"k": "N/m", "d": "N s/m", "m": "kg", "k/m": "1/s^2", "d/m": "1/s", "r": "-"}
#: A parameter counts as identified when its 95 % interval is within +-5 % of the estimate.
HALF_WIDTH_GOOD = 0.05
#: ... and as not determined by the data when the half-width exceeds 50 %.
HALF_WIDTH_BAD = 0.5


def _half_width(v: float, lo: float, hi: float) -> float:
    """Largest relative distance of an interval end from the estimate."""
    if not (math.isfinite(v) and v and math.isfinite(lo) and math.isfinite(hi)):
        return math.inf
    return max(v - lo, hi - v) / abs(v)


def assess_labels(prob, theta, ci95, ratios, cond, ref, mass_ref) -> dict:
    """Per-quantity labels: ``identified`` (95 % interval within +-5 %), ``poorly
    determined``, ``not determined by these data`` (beyond +-50 %), ``given``,
    ``not identifiable`` (no mass given with ``m_leg = 0``)."""
    def label(v, lo, hi):
        half = _half_width(v, lo, hi)
        if not math.isfinite(half) or cond > 1e8:
            return "not identifiable (rank-deficient Jacobian)"
        if half < HALF_WIDTH_GOOD:
            return "identified"
        if half < HALF_WIDTH_BAD:
            return f"poorly determined (95 % interval +-{100 * half:.0f} %)"
        return f"not determined by these data (95 % interval +-{100 * half:.0f} %)"

    out = {}
    for name in RATIO_NAMES:
        v, _, lo, hi = ratios[name]
        out[name] = "given (m_leg = 0)" if name == "r" and not prob.fit_r else label(v, lo, hi)
    if ref is None:
        why = ("not identifiable: with m_leg = 0 the heights determine k/m and d/m only; "
               "give the body mass (m=..., CLI --mass)")
        out.update({"k": why, "d": why, "m": why})
        return out
    for i, name in enumerate(PARAM_NAMES):
        if name == "m" and ref == "m":
            out[name] = "given" if mass_ref[1] == 0 else f"given (+- {mass_ref[1]:g} kg)"
        else:
            out[name] = label(theta[i], *ci95[i])
    return out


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


def _nan_list(v):
    return [math.nan if x is None else x for x in v]


@dataclass
class IdentificationResult:
    """Estimates with 95 % intervals and a verdict.

    What the heights determine is in :attr:`ratios`: ``"k/m"`` (1/s^2), ``"d/m"`` (1/s)
    and ``"r"`` = m/(m + m_leg) (-), each ``[value, stderr, lo95, hi95]``.  Absolute
    ``k`` (N/m), ``d`` (N s/m), ``m`` (kg) use the given mass (:attr:`mass_reference`
    ``"m_leg"`` or ``"m"``; its standard deviation is in the intervals) and are NaN when
    no mass is given and ``m_leg = 0``.  ``stderr``, ``ci95`` (``(3, 2)``; from the
    log-parameters, so always positive and asymmetric), ``cov`` and ``corr`` (of the
    logs) are in the order ``k, d, m``.

    :attr:`identified` is False when the fit cannot be trusted; :attr:`reasons` then
    says why and :attr:`verdict` starts with ``"not identified"``.  :attr:`excluded`
    lists the spans of the logs the segmentation left out (``log``, ``t_start``,
    ``t_end`` in s, ``reason``).  ``strides`` holds per stride the measured and fitted
    bottom and next-apex heights and their residuals (m).  :attr:`m_leg` is the leg mass
    the model uses (given, or implied by a given ``m`` and the fitted ``r``).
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
    identified: bool = True
    reasons: list = field(default_factory=list)
    excluded: list = field(default_factory=list)
    noise: dict = field(default_factory=dict)
    mass_reference: str | None = None
    m_leg_given: list | None = None
    m_sd: float | None = None
    phi: list = field(default_factory=list)
    cov_phi: np.ndarray | None = None
    read_options: dict = field(default_factory=dict)
    segment_options: dict = field(default_factory=dict)
    _segmentations: list | None = field(default=None, repr=False, compare=False)

    @property
    def theta(self) -> np.ndarray:
        """``[k, d, m]`` (N/m, N s/m, kg)."""
        return np.array([self.k, self.d, self.m])

    @property
    def residuals(self) -> np.ndarray:
        """``(n_strides, 2)`` per-stride (apex, bottom) residuals, model minus measured, m."""
        return np.array([[s["r_apex"], s["r_bottom"]] for s in self.strides])

    def model_theta(self) -> tuple[np.ndarray, float]:
        """``([k/m, d/m, 1], m_leg/m)``: the fitted model per kg of body (always defined)."""
        r = self.ratios["r"][0]
        return (np.array([self.ratios["k/m"][0], self.ratios["d/m"][0], 1.0]),
                (1 - r) / r if r < 1 else 0.0)

    def with_verdict(self) -> "IdentificationResult":
        """Set :attr:`verdict` from :attr:`reasons` and :attr:`identifiable`; returns self."""
        if self.reasons:
            self.verdict = "not identified: " + "; ".join(self.reasons)
            return self
        labels = self.identifiable
        if self.mass_reference is None:
            rk, rd = self.ratios["k/m"], self.ratios["d/m"]
            self.verdict = (
                f"identified k/m = {rk[0]:.6g} 1/s^2 and d/m = {rd[0]:.6g} 1/s only: k, d and m "
                f"are not separately identifiable (m_leg = 0). Give the mass with m=... "
                f"(CLI --mass).")
            return self
        bad = [n for n in (*PARAM_NAMES, "k/m", "d/m", "r")
               if not labels[n].startswith(("identified", "given"))]
        if not bad:
            self.verdict = "identified: all 95 % intervals within +-5 %"
        else:
            self.verdict = "identified, but " + "; ".join(f"{n}: {labels[n]}" for n in bad)
            if "m" in bad and not self.use_bottom and self.fit == "heights":
                self.verdict += ". Apex heights alone determine m poorly; fit with bottom heights."
            if self.mass_reference == "m_leg" and self.m_leg_given and self.m_leg_given[1] > 0:
                self.verdict += (f" (k, d, m include the +- {self.m_leg_given[1]:g} kg "
                                 f"uncertainty of m_leg)")
        return self

    def __repr__(self) -> str:
        return short_repr(self, ["k", "d", "m", "identified", "n_strides"])

    def summary(self) -> str:
        """A human-readable table of estimates, intervals, excluded spans and the verdict."""
        mode = ("trajectory (all samples)" if self.fit == "trajectory" else
                "apex + bottom heights" if self.use_bottom else "apex heights only")
        lines = [
            f"Vertical-hop identification: {self.n_strides} strides from {self.n_logs} log(s), "
            f"fit: {mode}",
            f"  rho0 = {self.rho0:g} m, {self._mass_text()}, g = {self.g:g} m/s^2, "
            f"liftoff = {self.liftoff}",
        ]
        lines += self._table_lines() + self._diagnostic_lines() + self._excluded_lines()
        if not self.solver.get("all_strides_valid", True):
            lines.append("  WARNING: the fitted model does not complete every stride")
        if self.identified:
            lines.append(f"  verdict: {self.verdict}")
        else:
            lines.append("  verdict: NOT IDENTIFIED (numbers above for diagnosis only):")
            lines.extend(f"    - {r}" for r in self.reasons)
        return "\n".join(lines)

    def _mass_text(self) -> str:
        if self.mass_reference == "m_leg":
            ml = self.m_leg_given
            assert ml is not None  # the m_leg reference is the given m_leg
            return f"m_leg = {ml[0]:g}" + (f" +- {ml[1]:g}" if ml[1] else "") + " kg (given)"
        if self.mass_reference == "m":
            return (f"m = {self.m_given:g}" + (f" +- {self.m_sd:g}" if self.m_sd else "")
                    + f" kg (given), implied m_leg = {self.m_leg:.4g} kg")
        return "m_leg = 0 (no mass given)"

    def _table_lines(self) -> list[str]:
        """The estimates table: ratios, absolute values, correlations."""
        lines = [f"  {'quantity':<9}{'estimate':>12}{'std.err':>11}{'95 % interval':>26}  unit",
                 "  determined by the heights:"]

        def row(n, v, se, lo, hi, label):
            u = PARAM_UNITS[n]
            if not math.isfinite(v):
                return f"  {n:<9}{'--':>12}{'--':>11}{'not identifiable':>26}  {u}"
            if label.startswith("given") and se == 0:
                return f"  {n:<9}{v:>12.6g}{'(given)':>11}{'':>26}  {u}"
            return f"  {n:<9}{v:>12.6g}{se:>11.3g}{f'[{lo:.5g}, {hi:.5g}]':>26}  {u}"

        for n in RATIO_NAMES:
            v, se, lo, hi = self.ratios[n]
            lines.append(row(n, v, se, lo, hi, self.identifiable.get(n, "")))
        lines.append("  absolute (scaled by the given mass):")
        for i, n in enumerate(PARAM_NAMES):
            lo, hi = self.ci95[i]
            lines.append(row(n, self.theta[i], self.stderr[i], lo, hi, self.identifiable.get(n, "")))
        if math.isfinite(self.k) and np.all(np.isfinite(self.corr[:2, :2])):
            c = self.corr
            pairs = [("k", "d", 0, 1), ("k", "m", 0, 2), ("d", "m", 1, 2)]
            txt = ", ".join(f"{a}-{b} {c[i, j]:+.3f}" for a, b, i, j in pairs if np.isfinite(c[i, j]))
            lines.append(f"  correlations (of the logs): {txt}")
        return lines

    def _diagnostic_lines(self) -> list[str]:
        """Residual spreads, the noise the flight parabolas explain, the solver."""
        lines = []
        gs = self.solver.get("group_std_apex_bottom")
        if gs and all(v is not None and math.isfinite(v) for v in gs):
            lines.append(f"  unweighted residual std: apex {gs[0] * 1e3:.3g} mm, bottom "
                         f"{gs[1] * 1e3:.3g} mm (groups weighted by their inverse)")
        q = self.noise.get("stamp_resolution")
        if q:
            lines.append(f"  time stamps rounded to {q * 1e3:g} ms: flight samples weighted by "
                         f"their effective variance sigma^2 + zdot^2 q^2/12")
        ne = self.noise.get("apex_expected_std")
        if ne is not None and math.isfinite(ne):
            lines.append(f"  apex residuals {self.noise['apex_rms'] * 1e3:.3g} mm rms vs "
                         f"{ne * 1e3:.3g} mm expected from the flight-parabola noise")
        lines.append(f"  residual std {self.sigma * 1e3:.3g} mm over {self.n_residuals} residuals; "
                     f"{self.solver.get('name', 'lm')}: {self.solver['status']} in "
                     f"{self.solver['iterations']} iterations")
        return lines

    def _excluded_lines(self) -> list[str]:
        """Every excluded span, in log-relative seconds (epoch stamps: absolute beside)."""
        if not self.excluded:
            return []
        lines = [f"  excluded from the fit ({len(self.excluded)} span(s)):"]
        for e in self.excluded:
            t0 = float(e.get("t0", 0.0))
            at = f" (at {e['t_start']:.3f} s in the log)" if t0 else ""
            lines.append(f"    {Path(str(e['log'])).name}: {e['t_start'] - t0:.3f}-{e['t_end'] - t0:.3f} s"
                         f"{at}  {e['reason']}")
        return lines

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
    def from_json(cls, text: str | Path) -> "IdentificationResult":
        """Inverse of :meth:`to_json` (text, or a path to a JSON file)."""
        if isinstance(text, Path) or not str(text).lstrip().startswith("{"):
            text = Path(text).read_text()
        d = json.loads(text)
        d.pop("units", None)
        for key in ("stderr", "ci95", "cov", "corr", "cov_phi"):
            if d.get(key) is not None:
                d[key] = _unjson(d[key])
        for key in ("k", "d", "m", "condition_number", "sigma", "ssr", "m_leg"):
            d[key] = math.nan if d[key] is None else float(d[key])
        d["ratios"] = {k: _nan_list(v) for k, v in d["ratios"].items()}
        d["noise"] = {k: (math.nan if v is None else v) for k, v in d.get("noise", {}).items()}
        if d.get("phi") is not None:
            d["phi"] = _nan_list(d["phi"])
        return cls(**{f.name: d[f.name] for f in fields(cls)
                      if not f.name.startswith("_") and f.name in d})

    # -- plot -----------------------------------------------------------------------
    def plot(self, path: str | Path, stride: int = 0, overview: bool = True) -> list[str]:
        """Measured vs fitted heights over one stride (Fig. 4.10/4.11) and, beside it, the
        whole-log overview of every log (``<stem>_overview.png``, or
        ``<stem>_overview_<i>.png`` with several logs).

        Parameters
        ----------
        path : str or pathlib.Path
            PNG (or any matplotlib format) of the stride plot; written atomically.
        stride : int
            Index into :attr:`strides`.
        overview : bool
            Also write the overview plots.

        Returns
        -------
        list of str
            The files written, the stride plot first.
        """
        self._ensure_segmentations()
        if not 0 <= stride < self.n_strides:
            raise IndexError(f"stride {stride} out of range (0..{self.n_strides - 1})")
        out = [plot_stride(self, path, stride)]
        if overview:
            out += self.plot_overview(path)
        return out

    def overview_paths(self, path: str | Path) -> list[Path]:
        """Where :meth:`plot` writes the overview plots for stride plot ``path``."""
        p = Path(path)
        suffix = p.suffix or ".png"
        if self.n_logs == 1:
            return [p.with_name(f"{p.stem}_overview{suffix}")]
        return [p.with_name(f"{p.stem}_overview_{i}{suffix}") for i in range(self.n_logs)]

    def plot_overview(self, path: str | Path) -> list[str]:
        """Write the whole-log overview plot of every log with the fitted model overlaid."""
        segs = self._ensure_segmentations()
        if np.all(np.isfinite(self.theta)):  # absolute values: the same model curves
            theta, ml = self.theta, self.m_leg
        else:  # ratios only (m_leg = 0, no mass): per kg of body mass
            theta, ml = self.model_theta()
        out = []
        for seg, target in zip(segs, self.overview_paths(path)):
            fn = getattr(plotting, "plot_overview", None)
            if fn is None:  # pragma: no cover - until the data side lands
                continue
            out.append(str(fn(seg, target, theta=theta, m_leg=ml, g=self.g, rho0=self.rho0,
                              liftoff=self.liftoff, m_given=self.m_given if self.mass_reference == "m" else None)))
        return out

    def _ensure_segmentations(self) -> list:
        """The segmentations (re-read and re-segmented from the log files after
        :meth:`from_json`, with the same read and segmentation options)."""
        if self._segmentations is None:

            segs = []
            for p in self.logs:
                if not Path(str(p)).is_file():
                    raise ValueError(f"cannot re-read log {p!r} to plot: it was not a file "
                                     f"(arrays or data frames are not stored in the JSON)")
                segs.append(segment(read_hop_log(p, **self.read_options), self.rho0, g=self.g,
                                    **self.segment_options))
            self._segmentations = segs
        return self._segmentations


def _atomic_write_text(path: Path, text: str) -> None:
    with replacing(path) as tmp:
        Path(tmp).write_text(text)

"""Segmenting a hop log into strides by physics: flights are ballistic, the rest is excluded.

A real drop-test log holds more than hops: the robot held still before it is let go,
carried up by hand between drops, resting on its leg at the end, sensor glitches.
:func:`segment` keeps only what the stride model describes and reports the rest.

1. **Noise and outliers.**  The noise level ``sigma`` (m) is estimated from the second
   differences of the raw heights (median absolute deviation).  A sample is an outlier
   when it departs from the running median of its 11 neighbours by more than
   ``10 sigma + a_max * (3 dt)**2 / 2`` (``a_max`` = :data:`MAX_ACCELERATION`, far
   beyond the stance acceleration of a hopper), i.e. by more than any physical motion
   can explain.  Runs of outliers are reported as glitches and replaced by interpolation
   for the low-pass filter; they never enter a fit.
2. **Units.**  The curvature of the log's flights is measured without assuming units
   (:func:`flight_curvature`: concave peaks whose top fits a parabola to the noise
   level).  If it disagrees with ``g`` by more than 10 % the units are wrong and
   :class:`~.log_io.UnitError` names the likely error ("is the time column in ms?").
   Otherwise ``g`` is the flights' curvature below, or the measured one (``g_eff``) if it
   differs from ``g`` by more than 1 % (a counterweighted boom, say).
3. **Flights.**  Each run of the (zero-phase Butterworth, ``cutoff`` Hz) filtered height
   above the touchdown height ``rho0`` is tested: a flight is a span whose raw samples fit
   ``z = h - g_eff/2 (t - t_apex)**2`` to the noise level (RMS and largest residual) and
   whose free-curvature parabola agrees with ``g_eff``.  When the whole run fails (held
   then released, carried and dropped), the ballistic part is grown from the touchdown
   end backwards (and from the liftoff end forwards) while the samples still fit.  The
   apex ``(t_apex, h)`` is the vertex of the fixed-curvature parabola.
4. **Stances** are the runs below ``rho0`` between a flight that ends there (touchdown)
   and one that starts there (liftoff).  The bottom is refined by a quartic through the
   raw samples near the filtered minimum.
5. **Strides** are apex -> stance -> apex with both apexes at least ``min_hop`` above
   ``rho0``; a stride containing an outlier or a sample gap in its stance is dropped.
   Hopping bouts separated by excluded parts are numbered ``Stride.sequence``.
6. **Everything else is excluded** and reported in :attr:`Segmentation.excluded` with
   its time span and reason: held still, hand lift / hand motion (with its curvature),
   resting on the leg, hops lower than ``min_hop``, glitches, dropped strides.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from scipy.ndimage import median_filter
from scipy.signal import butter, find_peaks, sosfiltfilt

from .log_io import TIME_UNITS, HopLog, HopLogError, UnitError, log_origin

if TYPE_CHECKING:  # (the running package builds on this module)
    from .running.log_io import RunLog

__all__ = [
    "Stride",
    "Flight",
    "Exclusion",
    "Segmentation",
    "lowpass",
    "segment",
    "noise_level",
    "find_outliers",
    "flight_curvature",
    "check_units",
    "HopLogError",
    "UnitError",
    "MIN_STANCE_SAMPLES",
    "MAX_ACCELERATION",
    "CURVATURE_TOLERANCE",
    "stamp_resolution",
]

#: A stance must span at least this many samples to be resolved.
MIN_STANCE_SAMPLES = 10
#: Largest acceleration a sample may imply relative to its neighbours, m/s^2 (about 10 g;
#: the thesis robot's stance peaks near 6 g).  Beyond it a sample is an outlier.
MAX_ACCELERATION = 100.0
#: Relative disagreement of the flights' curvature with g that is taken as a unit error.
CURVATURE_TOLERANCE = 0.10
_MEDIAN_WIDTH = 11  # running median for outliers: glitches up to 5 samples long
_SEED = 12  # samples next to touchdown/liftoff that seed the ballistic growth
_RESID_RMS = 2.0  # flight residual RMS limit, in sigma
_RESID_MAX = 5.5  # flight largest residual limit, in sigma
_GROW_BAD = 4.0  # a sample departs from the flight parabola beyond this many sigma
_MIN_FLIGHT_SAMPLES = 8  # a flight must span this many samples ...
_MIN_FLIGHT_TIME = 0.015  # ... and this long, s
_STILL_SPEED = 0.03  # m/s: slower than this (filtered) counts as still
_MIN_PART = 0.05  # s: shorter excluded sub-parts are merged into their neighbours
_REST_MIN = 0.25  # s: a dip below rho0 at least this long (or oscillating) is resting
_LIFT_MIN = 0.2  # s: shorter motions above rho0 are pushes, not hand lifts


@dataclass
class Stride:
    """One measured stride (SI units; indices into the log's samples).

    ``t_apex``, ``h``: start apex (s, m); ``t_bottom``, ``z_bottom``: the stance's lowest
    point; ``t_next``, ``h_next``: next apex; ``t_touchdown``, ``t_liftoff``: filtered
    height crossing ``rho0``; ``i_apex``, ``i_next``: first sample at or after each
    apex / last sample at or before the next apex; ``sequence``: the hopping bout it
    belongs to, 0, 1, ... in the order of the log - a new one starts after every held,
    hand-moved, pushed or resting part, so each drop is its own sequence (a dropped
    stride does not start a new one).
    """

    t_apex: float
    h: float
    t_bottom: float
    z_bottom: float
    t_next: float
    h_next: float
    t_touchdown: float
    t_liftoff: float
    i_apex: int
    i_next: int
    sequence: int = 0

    @property
    def t_stance(self) -> float:
        """Measured stance duration (filtered height below rho0), s."""
        return self.t_liftoff - self.t_touchdown


@dataclass(frozen=True)
class Exclusion:
    """A part of the log that no stride uses, or a dropped stride.

    Attributes
    ----------
    t_start, t_end : float
        Time span, s.
    reason : str
        Human-readable reason, e.g. ``"held still (no ballistic motion)"``.
    kind : str
        One of ``held``, ``lift``, ``motion``, ``rest``, ``small_hops``, ``no_apex``,
        ``glitch``, ``stride`` (a dropped stride), ``no_stride``.
    """

    t_start: float
    t_end: float
    reason: str
    kind: str = ""


@dataclass
class Flight:
    """A ballistic span of the log (indices ``[i0, i1)``, SI units).

    ``t_apex``, ``h``: vertex of the fitted parabola of curvature ``g_eff``;
    ``curvature``: free-fit curvature magnitude (m/s^2) and its standard error
    ``curvature_se``; ``rms``: residual RMS of the fixed-curvature fit, m;
    ``touchdown``/``liftoff``: the span reaches the stance that follows / starts at the
    stance before; ``has_apex``: the vertex lies within the span; ``h_se``: standard
    error of ``h`` (m), from the fit's residuals and its per-sample weights.
    """

    i0: int
    i1: int
    t_start: float
    t_end: float
    t_apex: float
    h: float
    curvature: float
    curvature_se: float
    rms: float
    touchdown: bool
    liftoff: bool
    has_apex: bool
    h_se: float = math.nan


@dataclass
class Segmentation:
    """Result of :func:`segment`.

    Attributes
    ----------
    log : HopLog
    z_filtered, zd_filtered : numpy.ndarray
        Low-passed height (m) and its derivative (m/s), outliers interpolated.
    strides : list of Stride
        The usable strides.
    cutoff : float
        Low-pass cut-off, Hz.
    excluded : list of Exclusion
        Every excluded part and dropped stride, sorted by start time.
    flights : list of Flight
        Every ballistic span found.
    outliers : numpy.ndarray
        Indices of the samples removed as outliers.
    noise : float
        Estimated measurement noise, m.
    g_eff : float
        Curvature the flights are fitted with, m/s^2: ``g``, or the measured one when
        it differs from ``g`` by more than 1 %.
    curvature_measured : float
        Median curvature of the log's flights as measured by the unit check, m/s^2
        (NaN when none could be measured or ``check=False``).
    gaps : list of (float, float)
        Sample gaps longer than 3 median sample intervals: ``(t_before, t_after)``, s.
    rho0, g, min_hop : float
        The arguments.
    """

    log: HopLog
    z_filtered: np.ndarray
    zd_filtered: np.ndarray
    strides: list
    cutoff: float
    excluded: list = field(default_factory=list)
    flights: list = field(default_factory=list)
    outliers: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    noise: float = math.nan
    g_eff: float = math.nan
    rho0: float = math.nan
    g: float = 9.81
    min_hop: float = 0.005
    curvature_measured: float = math.nan
    gaps: list = field(default_factory=list)

    @property
    def n_sequences(self) -> int:
        """Number of hopping bouts that gave strides."""
        return len({s.sequence for s in self.strides})


# ------------------------------------------------------------------------ basics
def lowpass(t: np.ndarray, z: np.ndarray, cutoff: float = 30.0, order: int = 4) -> np.ndarray:
    """Zero-phase Butterworth low-pass of ``z`` (any unit) sampled at times ``t`` (s).

    ``cutoff`` (Hz) is limited to 40 % of the Nyquist frequency. Second-order sections,
    stable at any sample rate (in transfer-function form a 30 Hz filter at 1 MHz has
    coefficients that cancel to rounding noise).
    """
    fs = 1.0 / float(np.median(np.diff(t)))
    wn = min(cutoff / (0.5 * fs), 0.4)
    sos = butter(order, wn, output="sos")
    return sosfiltfilt(sos, z, padlen=min(3 * (2 * len(sos) + 1), len(z) - 1))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open index ranges ``[i0, i1)`` where ``mask`` is True."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    dm = np.diff(m)
    return list(zip(np.flatnonzero(dm == 1).tolist(), np.flatnonzero(dm == -1).tolist()))


def _merge_runs(runs: list[tuple[int, int]], gap: int) -> list[tuple[int, int]]:
    """Merge index runs separated by at most ``gap`` samples."""
    out: list[list[int]] = []
    for a, b in runs:
        if out and a - out[-1][1] <= gap:
            out[-1][1] = b
        else:
            out.append([a, b])
    return [(a, b) for a, b in out]


def _crossing(t, zf, i, level):
    """Interpolated time at which ``zf`` crosses ``level`` between samples i-1 and i."""
    if i <= 0 or i >= len(t):
        return float(t[min(max(i, 0), len(t) - 1)])
    z0, z1 = zf[i - 1] - level, zf[i] - level
    frac = z0 / (z0 - z1) if z0 != z1 else 0.5
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def noise_level(z: np.ndarray) -> float:
    """Measurement noise (same unit as ``z``) from the MAD of second differences.

    Floored by the quantisation step (smallest height change / sqrt(12)).
    """
    d2 = z[2:] - 2 * z[1:-1] + z[:-2]
    s = 1.4826 * float(np.median(np.abs(d2 - np.median(d2)))) / math.sqrt(6.0)
    dz = np.abs(np.diff(z))
    scale = float(np.median(np.abs(z))) or 1.0
    step = dz[dz > 1e-9 * scale]
    q = float(step.min()) if step.size else 0.0
    return max(s, q / math.sqrt(12.0), 1e-12 * scale)


def find_outliers(t: np.ndarray, z: np.ndarray, sigma: float,
                  max_acceleration: float = MAX_ACCELERATION) -> np.ndarray:
    """Boolean mask of samples inconsistent with their neighbours beyond any physical motion.

    A sample is an outlier when it departs from the running median of
    :data:`_MEDIAN_WIDTH` samples by more than ``10 sigma + a dt3**2 / 2``, with
    ``dt3`` the time to its third neighbour (so gaps widen the allowance).
    """
    n = z.size
    if n < _MEDIAN_WIDTH:
        return np.zeros(n, bool)
    med = median_filter(z, size=_MEDIAN_WIDTH, mode="nearest")
    r = np.abs(z - med)
    k = 3
    tp = np.concatenate([np.full(k, t[0]), t, np.full(k, t[-1])])
    span = np.maximum(tp[2 * k:] - t, t - tp[:n])
    thr = 10.0 * sigma + 0.5 * max_acceleration * span**2
    return r > thr


# ------------------------------------------------------------------------ units
def flight_curvature(t: np.ndarray, z: np.ndarray, sigma: float) -> tuple[float, int]:
    """Median curvature magnitude of the log's flights, in the log's units (z/t^2).

    Unit-free: concave peaks (prominence > 20 sigma) whose top 60 % fits a parabola to
    the noise level.  Returns ``(curvature, number of peaks used)`` (NaN, 0 if none).
    """
    n = z.size
    if n < 20:
        return math.nan, 0
    zs = median_filter(z, size=5, mode="nearest")
    prom = max(20.0 * sigma, 0.02 * float(np.ptp(zs)))
    peaks, props = find_peaks(zs, prominence=prom)
    if peaks.size:  # the large hops: small peaks may be stance oscillations (resting)
        keep = props["prominences"] >= 0.25 * props["prominences"].max()
        peaks = peaks[keep]
        props = {k: v[keep] for k, v in props.items()}
    curv, weight = [], []
    for p, P, lb, rb in zip(peaks, props["prominences"], props["left_bases"], props["right_bases"]):
        level = zs[p] - 0.6 * P
        lo = p
        while lo > lb and zs[lo - 1] > level:
            lo -= 1
        hi = p
        while hi < rb and zs[hi + 1] > level:
            hi += 1
        sel = slice(lo, hi + 1)
        if hi - lo + 1 < 9:
            continue
        tt = t[sel] - t[p]
        c = np.polyfit(tt, z[sel], 2)
        res = z[sel] - np.polyval(c, tt)
        if c[0] >= 0 or np.sqrt(np.mean(res**2)) > 3.0 * sigma:
            continue
        curv.append(-2.0 * c[0])
        weight.append(P)
    if not curv:
        return math.nan, 0
    order = np.argsort(curv)
    cw = np.cumsum(np.asarray(weight)[order])
    return float(np.asarray(curv)[order][np.searchsorted(cw, 0.5 * cw[-1])]), len(curv)


_T_NAMES = {1.0: "s", 1e-3: "ms", 1e-6: "us"}
_Z_NAMES = {1.0: "m", 1e-3: "mm"}


def _unit_diagnosis(a: float, g: float, t_unit: str, z_unit: str) -> str:
    """Which factor of 1e+-3 / 1e+-6 on time or height explains curvature ``a`` vs ``g``."""
    ratio = g / a  # needed fz / ft**2
    ts = TIME_UNITS.get(t_unit, 1.0)
    zs = {"m": 1.0, "mm": 1e-3}.get(z_unit)
    found = []
    for ft in (1.0, 1e-3, 1e-6, 1e3, 1e6):
        for fz in (1.0, 1e-3, 1e3):
            if ft == 1.0 and fz == 1.0:
                continue
            if abs(fz / ft**2 / ratio - 1) <= CURVATURE_TOLERANCE:
                found.append(((ft != 1.0) + (fz != 1.0), ft, fz))
    if not found:
        return ("no factor of 1000 on the time or height column explains it; check both "
                "columns' units and scale (counts_per_m) and that the log holds free flights. "
                "Set the units with time_unit=/height_unit= (CLI --time-unit/--height-unit).")
    found.sort()
    best = found[0][0]
    parts, fixes = [], []
    for _, ft, fz in (f for f in found if f[0] == best):
        bits = []
        if ft != 1.0:
            real = _T_NAMES.get(round(ts * ft, 12))
            bits.append(f"is the time column in {real} (read as {t_unit})?" if real else
                        f"is the time column scaled by {ft:g}?")
            if real:
                fixes.append((f"time_unit='{real}' (CLI --time-unit {real})", f"'time [{real}]'"))
        if fz != 1.0:
            real = _Z_NAMES.get(round(zs * fz, 12)) if zs else None
            bits.append(f"is the height column in {real} (read as {z_unit})?" if real else
                        f"is the height column scaled by {fz:g} (counts_per_m)?")
            if real:
                fixes.append((f"height_unit='{real}' (CLI --height-unit {real})", f"'z [{real}]'"))
        parts.append(" and ".join(bits))
    fix = (f" Then give {' and '.join(a for a, _ in fixes)} or write the unit in the column "
           f"header, e.g. {fixes[0][1]}." if fixes else " Check the scale (counts_per_m).")
    return " Or: ".join(parts) + fix


def check_units(log: HopLog | RunLog, g: float = 9.81, sigma: float | None = None) -> tuple[float, int]:
    """Raise :class:`UnitError` if the flights' curvature disagrees with ``g`` by > 10 %.

    Returns ``(curvature m/s^2, number of flights measured)``; ``(nan, 0)`` when no
    flight can be measured (nothing is checked then).
    """
    sigma = noise_level(log.z) if sigma is None else sigma
    a, n = flight_curvature(log.t, log.z, sigma)
    if n == 0 or abs(a / g - 1) <= CURVATURE_TOLERANCE:
        return a, n
    t_unit = log.meta.get("time_unit", "s")
    z_unit = log.meta.get("height_unit", "m")
    why = _unit_diagnosis(a, g, t_unit, z_unit)
    raise UnitError(
        log.path, None,
        f"flights curve at {a:.3g} m/s², not g = {g:g} m/s² ({a / g:.3g} g, {n} flight(s) "
        f"measured): {why}",
        log.row_label,
    )


# ------------------------------------------------------------------------ flights
def stamp_resolution(t: np.ndarray) -> float:
    """Resolution ``q`` (s) of irregular, rounded time stamps; 0 for exact stamps.

    A logger that stores ``millis()`` rounds every sample time to whole ms, so all stamp
    differences are integer multiples of 1 ms while the samples themselves fall anywhere
    inside their ms.  ``q`` is the largest decimal step (1 s down to 1 ns) of which every
    positive stamp difference is an integer multiple, provided the differences take at
    least two values (irregular sampling); a log whose differences are all equal is
    sampled on its clock's ticks and its stamps are taken as exact (``q = 0``), as are
    stamps of no common decimal step.
    """
    d = np.diff(np.asarray(t, float))
    d = d[d > 0]
    if d.size < 2:
        return 0.0
    scale = max(float(np.max(np.abs(t))), float(np.max(d)))
    for k in range(10):
        q = 10.0 ** -k
        if q > np.min(d) + 1e-9 * scale:
            continue
        tol = max(1e-3, 64 * np.finfo(float).eps * scale / q)
        if _multiples(d[:4096], q, tol) and _multiples(d, q, tol):  # a cheap test first
            return q if np.ptp(np.round(d / q)) > 0 else 0.0
    return 0.0


def _multiples(d, q, tol) -> bool:
    """Every entry of ``d`` within ``tol`` steps of a positive integer multiple of ``q``."""
    steps = np.round(d / q)
    return bool(np.all(steps >= 1) and np.max(np.abs(d / q - steps)) <= tol)


def _sample_sd(s, B, g, sigma, q):
    """Per-sample height standard deviation (m) of a flight whose stamps are rounded to
    ``q`` (s): ``sqrt(sigma^2 + zdot^2 q^2/12)`` with ``zdot = B - g s`` (effective
    variance: a stamp error ``dt`` moves the sample by ``zdot dt``)."""
    return np.sqrt(sigma**2 + (B - g * s) ** 2 * (q * q / 12.0))


def _fixed_fit(tt, zz, g, sigma=1.0, q=0.0):
    """Fit ``z = A + B s - g s^2/2`` (s = t - mean): returns A, B, tc, residuals (m) and
    the per-sample standard deviations (m) they are weighted by.

    With a stamp resolution ``q > 0`` the fit is weighted least squares with the
    effective variance of :func:`_sample_sd` (refined twice from the fit's own slope);
    with ``q = 0`` it is the ordinary fit and every standard deviation is ``sigma``.
    """
    tc = float(tt.mean())
    s = tt - tc
    y = zz + 0.5 * g * s**2
    B, A = np.polyfit(s, y, 1) if s.size > 1 else (0.0, float(y[0]))
    sd = np.full(s.size, float(sigma))
    if q > 0 and s.size > 1:
        for _ in range(3):
            sd = _sample_sd(s, B, g, sigma, q)
            B, A = np.polyfit(s, y, 1, w=1.0 / sd)
    return A, B, tc, y - (A + B * s), sd


def _free_curvature(tt, zz, sd=None):
    """Free parabola curvature magnitude (m/s^2) and its standard error; weighted by the
    per-sample standard deviations ``sd`` (m) when given."""
    s = tt - tt.mean()
    if s.size < 5:
        return math.nan, math.inf
    w = np.ones_like(s) if sd is None else 1.0 / np.asarray(sd)
    X = np.column_stack([s**2, s, np.ones_like(s)]) * w[:, None]
    coef, *_ = np.linalg.lstsq(X, zz * w, rcond=None)
    r = zz * w - X @ coef
    dof = max(s.size - 3, 1)
    s2 = float(r @ r) / dof
    try:
        cov = s2 * np.linalg.inv(X.T @ X)
    except np.linalg.LinAlgError:
        return math.nan, math.inf
    return float(-2 * coef[0]), float(2 * math.sqrt(max(cov[0, 0], 0.0)))


def _vertex_se(s, res, sd, B, g) -> float:
    """Standard error (m) of the vertex height ``A + B^2/(2 g)`` of the (weighted) fit
    :func:`_fixed_fit` with residuals ``res`` and weights ``1/sd^2`` at ``s = t - tc``
    (s); the weights' scale is estimated from the residuals (``n - 2`` degrees of
    freedom), so with equal weights this is the ordinary least-squares standard error."""
    if s.size < 5:
        return math.nan
    w = 1.0 / sd**2
    X = np.column_stack([np.ones_like(s), s])
    try:
        inv = np.linalg.inv(X.T @ (X * w[:, None]))
    except np.linalg.LinAlgError:
        return math.nan
    grad = np.array([1.0, B / g])
    scale = float(w @ res**2) / (s.size - 2)
    return float(math.sqrt(max(scale * (grad @ inv @ grad), 0.0)))


@dataclass
class _Ballistic:
    """The flight tests on one span: the fixed-curvature fit, its residual RMS (m), the
    free-fit curvature and standard error (m/s^2), and the first failed test (or None)."""

    A: float
    B: float
    tc: float
    rms: float
    curvature: float
    curvature_se: float
    failed: str | None


def _ballistic(tt, zz, g, sigma, q) -> _Ballistic:
    """Test whether samples ``(tt, zz)`` are a flight of curvature ``g``: the residuals of
    the fixed-curvature parabola within :data:`_RESID_RMS` (RMS) and :data:`_RESID_MAX`
    (largest) standard deviations, and the free-fit curvature within 5 standard errors
    + 3 % of ``g``.  A failed test is stated with its numbers."""
    A, B, tc, res, sd = _fixed_fit(tt, zz, g, sigma, q)
    u = res / sd
    urms, umax = float(np.sqrt(np.mean(u**2))), float(np.max(np.abs(u)))
    noise = f"sd {1e3 * sigma:.2g} mm noise" + (f" + {1e3 * q:g} ms stamp rounding" if q else "")
    a, se = _free_curvature(tt, zz, sd if q > 0 else None)
    failed = None
    if urms > _RESID_RMS:
        failed = (f"residuals of the parabola of curvature -g = {-g:.4g} m/s² are {urms:.3g} sd "
                  f"rms, limit {_RESID_RMS:g} sd ({noise})")
    elif umax > _RESID_MAX:
        failed = (f"largest residual of the parabola of curvature -g = {-g:.4g} m/s² is "
                  f"{umax:.3g} sd, limit {_RESID_MAX:g} sd ({noise})")
    elif math.isfinite(a) and abs(a - g) > 5 * se + 0.03 * g:
        failed = (f"free-fit curvature {-a:.3g} +- {se:.2g} m/s² differs from -g = {-g:.4g} "
                  f"m/s² by {abs(a - g):.2g} m/s², more than 5 standard errors + 3 % of g "
                  f"({5 * se + 0.03 * g:.2g} m/s²)")
    if failed and math.isfinite(a) and not failed.startswith("free-fit"):
        failed += f"; free-fit curvature {-a:.3g} +- {se:.2g} m/s²"
    rms = float(np.sqrt(np.mean(res**2)))
    return _Ballistic(A, B, tc, rms, a, se, failed)


def _grow(t, z, idx, g, sigma, backward, q=0.0):
    """Ballistic part of ``idx`` grown from its end (``backward``) or start; index array or None."""
    m = idx.size
    if m < 6:
        return None
    k = min(_SEED, m)
    lo, hi = (m - k, m) if backward else (0, k)
    for _ in range(60):
        sel = idx[lo:hi]
        A, B, tc, res, _ = _fixed_fit(t[sel], z[sel], g, sigma, q)
        if lo == 0 and hi == m:
            break
        other = idx[:lo][::-1] if backward else idx[hi:]
        s = t[other] - tc
        lim = _GROW_BAD * _sample_sd(s, B, g, sigma, q)
        bad = np.abs(z[other] - (A + B * s - 0.5 * g * s**2)) > lim
        cnt = bad[:-2].astype(int) + bad[1:-1] + bad[2:] if bad.size >= 3 else bad.astype(int) * 2
        stop = np.flatnonzero(cnt >= 2)
        ok = int(stop[0]) if stop.size else other.size
        ok = min(ok, hi - lo + 8)  # grow at most by doubling per refit
        if ok == 0:
            break
        if backward:
            lo -= ok
        else:
            hi += ok
    sel = idx[lo:hi]
    _, _, _, res, sd = _fixed_fit(t[sel], z[sel], g, sigma, q)
    u = res / sd
    if np.sqrt(np.mean(u**2)) > _RESID_RMS or np.max(np.abs(u)) > _RESID_MAX:
        return None
    return sel


def _flight_from(t, z, sel, g, sigma, touchdown, liftoff, q=0.0) -> Flight | None:
    """The flight on samples ``sel``, or None if they are not ballistic (:func:`_ballistic`).

    The residual and curvature tests use all of ``sel``.  The apex is then fitted on the
    ballistic samples only: a flight that does not start at a liftoff (released from
    the hand) is surely ballistic only after its apex, so samples before it are left out
    of the apex fit (held samples next to the release are within noise of the parabola
    but all above it, and would bias the apex up); likewise after the apex for a flight
    that does not end at a touchdown (caught).  Stamps rounded to ``q`` (s) weight every
    fit by the effective variance (:func:`_sample_sd`).
    """
    tt = t[sel]
    bal = _ballistic(tt, z[sel], g, sigma, q)
    if bal.failed:
        return None
    A, B, tc = bal.A, bal.B, bal.tc
    fit = sel
    for _ in range(4):
        ta = tc + B / g
        keep = np.ones(fit.size, bool)
        if not liftoff:
            keep &= t[fit] >= ta
        if not touchdown:
            keep &= t[fit] <= ta
        if keep.all() or keep.sum() < _MIN_FLIGHT_SAMPLES:
            break
        fit = fit[keep]
        A, B, tc, *_ = _fixed_fit(t[fit], z[fit], g, sigma, q)
    A, B, tc, res, sd = _fixed_fit(t[fit], z[fit], g, sigma, q)
    ta = tc + B / g
    h = A + B**2 / (2 * g)
    tol = 0.025
    has_apex = bool(tt[0] - tol <= ta <= tt[-1] + tol)
    return Flight(i0=int(sel[0]), i1=int(sel[-1]) + 1, t_start=float(tt[0]), t_end=float(tt[-1]),
                  t_apex=float(ta), h=float(h), curvature=bal.curvature,
                  curvature_se=bal.curvature_se, rms=bal.rms,
                  touchdown=touchdown, liftoff=liftoff, has_apex=has_apex,
                  h_se=_vertex_se(t[fit] - tc, res, sd, B, g))


def _flights_in_run(t, z, good, i0, i1, n, g, sigma, q=0.0) -> list[Flight]:
    """Ballistic spans of the above-rho0 run ``[i0, i1)`` (stamps rounded to ``q``, s)."""
    idx = np.arange(i0, i1)
    idx = idx[good[i0:i1]]
    starts_at_stance = i0 > 0
    ends_at_stance = i1 < n
    # drop the transition samples at rho0 (filter smear), not at the ends of the log
    inner = idx[int(starts_at_stance):idx.size - int(ends_at_stance)] if idx.size > 4 else idx
    if inner.size < _MIN_FLIGHT_SAMPLES or t[inner[-1]] - t[inner[0]] < _MIN_FLIGHT_TIME:
        return []
    f = _flight_from(t, z, inner, g, sigma, ends_at_stance, starts_at_stance, q)
    if f is not None:
        return [f]
    out = []
    pre = _grow(t, z, inner, g, sigma, False, q) if starts_at_stance else None
    suf = _grow(t, z, inner, g, sigma, True, q) if ends_at_stance else None
    if pre is not None and suf is not None and pre[-1] >= suf[0]:
        suf = np.union1d(pre, suf)
        pre = None
        f = _flight_from(t, z, suf, g, sigma, True, True, q)
        return [f] if f is not None else []
    if pre is not None:
        f = _flight_from(t, z, pre, g, sigma, pre[-1] == inner[-1] and ends_at_stance, True, q)
        if f is not None:
            out.append(f)
    if suf is not None:
        f = _flight_from(t, z, suf, g, sigma, True, suf[0] == inner[0] and starts_at_stance, q)
        if f is not None:
            out.append(f)
    return out


# ------------------------------------------------------------------------ bottoms
def _bottom(t, z, zf, i0, i1, rho0):
    """Refined bottom ``(t_bottom, z_bottom)`` of the stance run ``[i0, i1)``."""
    jm = i0 + int(np.argmin(zf[i0:i1]))
    depth = rho0 - zf[jm]
    sel = np.arange(i0, i1)[zf[i0:i1] < zf[jm] + 0.3 * depth]
    if sel.size < 7:
        sel = np.arange(max(i0, jm - 3), min(i1, jm + 4))
    deg = 4 if sel.size >= 7 else 2
    tc = t[jm]
    tt = t[sel] - tc
    p = np.polyfit(tt, z[sel], deg)
    dense = np.linspace(tt[0], tt[-1], 2001)
    vals = np.polyval(p, dense)
    q = int(np.argmin(vals))
    dp, ddp = np.polyder(p), np.polyder(p, 2)
    s = dense[q]
    for _ in range(3):
        curv = np.polyval(ddp, s)
        if curv <= 0:
            break
        s_new = s - np.polyval(dp, s) / curv
        if not (tt[0] <= s_new <= tt[-1]):
            break
        s = s_new
    return float(tc + s), float(np.polyval(p, s))


# ------------------------------------------------------------------------ exclusions
def _merged_parts(t, zf, zdf, a, b, rho0) -> list[list[int]]:
    """Parts ``[p0, p1, label]`` of ``[a, b)`` (label 0 below rho0, 1 still above, 2 moving
    above), parts shorter than :data:`_MIN_PART` merged into their neighbours."""
    below = zf[a:b] < rho0
    still = np.abs(zdf[a:b]) < _STILL_SPEED
    lab = np.where(below, 0, np.where(still, 1, 2))
    cuts = np.concatenate([[0], np.flatnonzero(np.diff(lab)) + 1, [b - a]])
    parts = [[int(c0), int(c1), int(lab[c0])] for c0, c1 in zip(cuts[:-1], cuts[1:])]
    merged: list[list[int]] = []
    for p in parts:
        dur = t[a + p[1] - 1] - t[a + p[0]]
        if merged and (dur < _MIN_PART or merged[-1][2] == p[2]):
            merged[-1][1] = p[1]
        else:
            merged.append(p)
    if len(merged) > 1 and t[a + merged[0][1] - 1] - t[a + merged[0][0]] < _MIN_PART:
        merged[1][0] = merged[0][0]
        merged.pop(0)
    return merged


def _below_part(t0, t1, n_min, rho0, first_after_touchdown) -> Exclusion:
    """A part below ``rho0`` lasting ``t1 - t0`` (s) with ``n_min`` minima."""
    dur = t1 - t0
    if dur >= _REST_MIN or n_min > 1:
        why = ("resting on the leg (no liftoff)" if first_after_touchdown else "resting on the leg")
        test = (f"{dur:.2f} s below rho0 = {rho0:g} m, a stance lasts less than {_REST_MIN:g} s"
                if dur >= _REST_MIN else
                f"{n_min} minima below rho0 = {rho0:g} m, a stance has one")
        return Exclusion(t0, t1, f"{why}: {test}", "rest")
    return Exclusion(t0, t1, f"stance next to a non-ballistic flight: {dur:.2f} s below rho0 = "
                     f"{rho0:g} m with one minimum, but the flight beside it failed the flight "
                     f"tests (see the span next to it)", "motion")


def _moving_part(t, z, zf, i, j, g, sigma, q) -> Exclusion:
    """A part above ``rho0`` in motion, samples ``[i, j)``: the flight test it fails."""
    t0, t1 = float(t[i]), float(t[j - 1])
    rise = float(zf[j - 1] - zf[i])
    if t1 - t0 < _LIFT_MIN:
        what, kind = "pushed or not ballistic", "motion"
    else:
        what = ("hand lift" if rise > 0.01 else "lowered by hand" if rise < -0.01 else
                "moved by hand")
        kind = "lift" if what == "hand lift" else "motion"
    if j - i < 5:
        test = f"{j - i} samples, too few for the flight tests (5)"
    else:
        test = _ballistic(t[i:j], z[i:j], g, sigma, q).failed or (
            f"ballistic only in parts shorter than {1e3 * _MIN_FLIGHT_TIME:g} ms or "
            f"{_MIN_FLIGHT_SAMPLES} samples, or not reaching rho0 at either end")
    dur = f"{t1 - t0:.2f} s, shorter than {_LIFT_MIN:g} s; " if kind == "motion" and \
        what.startswith("pushed") else ""
    return Exclusion(t0, t1, f"{what} ({dur}{1e3 * rise:+.0f} mm): not a flight: {test}", kind)


def _classify(t, z, zf, zdf, a, b, rho0, sigma, g=9.81, q=0.0,
              final_touchdown: bool = False) -> list[Exclusion]:
    """Split the excluded sample range ``[a, b)`` into held / lift / motion / rest parts,
    each reason stating the test that excluded it and its numbers."""
    if b <= a:
        return []
    out = []
    for k, (p0, p1, lb) in enumerate(_merged_parts(t, zf, zdf, a, b, rho0)):
        i, j = a + p0, a + p1
        t0, t1 = float(t[i]), float(t[j - 1])
        if lb == 0:
            n_min = int(np.sum((zdf[i:j - 1] < 0) & (zdf[i + 1:j] >= 0)))
            out.append(_below_part(t0, t1, n_min, rho0, final_touchdown and k == 0))
        elif lb == 1:
            out.append(Exclusion(t0, t1, f"held still (no ballistic motion): filtered speed "
                                 f"below {_STILL_SPEED:g} m/s for {t1 - t0:.2f} s", "held"))
        else:
            out.append(_moving_part(t, z, zf, i, j, g, sigma, q))
    return out


def _glitches(t, z, med_ref, mask) -> list[Exclusion]:
    out = []
    dt = float(np.median(np.diff(t)))
    for i0, i1 in _runs(mask):
        jump = float(np.max(np.abs(z[i0:i1] - med_ref[i0:i1])))
        n = i1 - i0
        out.append(Exclusion(float(t[i0]), float(t[i1 - 1]),
                             f"glitch: {jump:.2g} m jump for {1e3 * n * dt:.0f} ms ({n} sample"
                             f"{'s' if n > 1 else ''}) at t={t[i0]:.3f} s", "glitch"))
    return out


# ------------------------------------------------------------------------ segment
@dataclass
class _Samples:
    """The log prepared for segmentation (SI units): raw and outlier-free heights."""

    t: np.ndarray
    z_raw: np.ndarray
    z: np.ndarray  # outliers replaced by interpolation
    zf: np.ndarray  # low-passed z
    zdf: np.ndarray  # its derivative, m/s
    out_mask: np.ndarray
    med_ref: np.ndarray
    sigma: float
    g_eff: float
    curvature: float
    q: float = 0.0  # stamp resolution, s (0: exact stamps)

    @property
    def n(self) -> int:
        return len(self.t)


@dataclass
class _Stance:
    """A below-rho0 run ``[j0, j1)`` between the flight that ends there and the one that
    starts there."""

    j0: int
    j1: int
    before: Flight
    after: Flight


def _prepare(log: HopLog, g: float, cutoff: float, check: bool,
             max_acceleration: float) -> _Samples:
    """Noise level, outliers, unit check and the low-passed height."""
    t, z_raw = log.t, log.z
    sigma = noise_level(z_raw)
    out_mask = find_outliers(t, z_raw, sigma, max_acceleration)
    good = ~out_mask
    z = z_raw.copy()
    if out_mask.any():
        z[out_mask] = np.interp(t[out_mask], t[good], z_raw[good])
    g_eff, a = g, math.nan
    if check:
        a, n_fl = check_units(HopLog(log.path, t, z, log.rows, log.meta, log.row_label), g, sigma)
        if n_fl and abs(a / g - 1) > 0.01:  # the rig's flights really curve differently
            g_eff = a
    zf = lowpass(t, z, cutoff)
    return _Samples(t=t, z_raw=z_raw, z=z, zf=zf, zdf=np.gradient(zf, t), out_mask=out_mask,
                    med_ref=median_filter(z_raw, size=_MEDIAN_WIDTH, mode="nearest"),
                    sigma=sigma, g_eff=g_eff, curvature=a, q=stamp_resolution(t))


def _find_flights(log: HopLog, sm: _Samples, rho0: float):
    """The above-rho0 runs and the ballistic flights in them, sorted by start."""
    above = _runs(sm.zf > rho0)
    if not above:
        j = int(np.argmax(sm.zf))
        raise log.error(
            j, f"apex below rho0: the highest point of the log is z={sm.zf[j]:.4g} m, below "
               f"rho0={rho0:g} m, so the robot never leaves the ground (wrong rho0 or a "
               f"height offset in the log?)")
    good = ~sm.out_mask
    sig_t = max(sm.sigma, 1e-6)
    flights: list[Flight] = []
    for i0, i1 in above:
        flights.extend(_flights_in_run(sm.t, sm.z_raw, good, i0, i1, sm.n, sm.g_eff, sig_t, sm.q))
    flights.sort(key=lambda f: f.t_start)
    return above, flights


def _n_minima(zdf: np.ndarray, j0: int, j1: int) -> int:
    """Number of local minima of the height on ``[j0, j1)`` (speed turning upward)."""
    return int(np.sum((zdf[j0:j1 - 1] < 0) & (zdf[j0 + 1:j1] >= 0)))


def _find_stances(sm: _Samples, rho0: float, above, flights) -> list[_Stance]:
    """Below-rho0 runs with one compression and one rebound between two flights."""
    run_end_flight, run_start_flight = {}, {}
    for i0, i1 in above:
        cands = [f for f in flights if i0 <= f.i0 < i1]
        if cands:
            if cands[-1].touchdown:
                run_end_flight[i1] = cands[-1]
            if cands[0].liftoff:
                run_start_flight[i0] = cands[0]
    stances = []
    for j0, j1 in _runs(sm.zf <= rho0):
        fb, fa = run_end_flight.get(j0), run_start_flight.get(j1)
        # a single minimum: resting on the leg oscillates several times
        if fb is not None and fa is not None and _n_minima(sm.zdf, j0, j1) <= 1:
            stances.append(_Stance(j0, j1, fb, fa))
    return stances


class _Usable:
    """Whether a flight ends a stride: an apex in its span, at least ``min_hop`` above
    ``rho0``, and next to a stance."""

    def __init__(self, stances: list[_Stance], rho0: float, min_hop: float):
        self.in_chain = {id(f) for st in stances for f in (st.before, st.after)}
        self.rho0, self.min_hop = rho0, min_hop

    def __call__(self, f: Flight) -> bool:
        return f.has_apex and f.h - self.rho0 >= self.min_hop and id(f) in self.in_chain


def _dropped_reason(sm: _Samples, st: _Stance, dt_med: float) -> str | None:
    """Why the stride over ``st`` cannot be used (outlier, sample gap), or None."""
    t = sm.t
    ta, tn = st.before.t_apex, st.after.t_apex
    out_idx = np.flatnonzero(sm.out_mask)
    bad_out = out_idx[(t[out_idx] >= ta) & (t[out_idx] <= tn)]
    if bad_out.size:
        return f"stride dropped: contains outlier at t={t[bad_out[0]]:.3f} s"
    lo = max(st.j0 - 1, 0)
    gaps = np.flatnonzero(np.diff(t[lo:st.j1 + 1]) > 3 * dt_med)
    if gaps.size:
        k = lo + int(gaps[0])
        return (f"stride dropped: {1e3 * (t[k + 1] - t[k]):.0f} ms sample gap in stance at "
                f"t={t[k]:.3f} s")
    return None


def _build_strides(log: HopLog, sm: _Samples, rho0: float, stances: list[_Stance],
                   usable: _Usable):
    """Strides over every stance between two usable flights; the dropped ones reported.

    Returns ``(strides, dropped exclusions, mask of the samples of used stances)``.
    """
    t, zf = sm.t, sm.zf
    strides: list[Stride] = []
    dropped: list[Exclusion] = []
    stance_used = np.zeros(sm.n, bool)
    dt_med = float(np.median(np.diff(t)))
    for st in stances:
        if not (usable(st.before) and usable(st.after)):
            continue
        if st.j1 - st.j0 < MIN_STANCE_SAMPLES:
            raise log.error(
                st.j0, f"sample rate {log.sample_rate:.4g} Hz too low to resolve stance: the "
                       f"stance starting here spans only {st.j1 - st.j0} samples (need >= "
                       f"{MIN_STANCE_SAMPLES}); log at a higher rate")
        ta, tn = st.before.t_apex, st.after.t_apex
        why = _dropped_reason(sm, st, dt_med)
        if why is not None:
            dropped.append(Exclusion(ta, tn, why, "stride"))
            continue
        tb, zb = _bottom(t, sm.z, zf, st.j0, st.j1, rho0)
        strides.append(Stride(
            t_apex=ta, h=st.before.h, t_bottom=tb, z_bottom=zb, t_next=tn, h_next=st.after.h,
            t_touchdown=_crossing(t, zf, st.j0, rho0), t_liftoff=_crossing(t, zf, st.j1, rho0),
            i_apex=int(np.searchsorted(t, ta)), i_next=int(np.searchsorted(t, tn, side="right")) - 1,
        ))
        stance_used[st.j0:st.j1] = True
    return strides, dropped, stance_used


def _label_samples(sm: _Samples, rho0: float, flights, stances, usable: _Usable,
                   stance_used, dropped):
    """Masks of the samples of hops lower than min_hop and of the other unused samples."""
    t, zf, n = sm.t, sm.zf, sm.n
    in_use = stance_used.copy()
    for f in flights:
        if usable(f):
            in_use[f.i0:f.i1] = True
    for ex in dropped:  # dropped strides are reported as such, not classified again
        in_use[(t >= ex.t_start) & (t <= ex.t_end)] = True
    small = np.zeros(n, bool)
    for f in flights:
        if not usable(f) and f.has_apex and id(f) in usable.in_chain:
            small[f.i0:f.i1] = True
    for st in stances:
        if not stance_used[st.j0:st.j1].any() and not (usable(st.before) and usable(st.after)):
            small[st.j0:st.j1] = True
    small &= ~in_use
    other = ~in_use & ~small
    for f in flights:  # reported as ballistic without an apex
        if not f.has_apex:
            other[f.i0:f.i1] = False
    _claim_flight_edges(other, zf, rho0, flights)
    return small, other


def _claim_flight_edges(other, zf, rho0, flights) -> None:
    """Clear ``other`` on the ends of each flight up to its rho0 crossings (in place)."""
    n = other.size
    for f in flights:
        lo = f.i0
        while lo > 0 and other[lo - 1] and zf[lo - 1] > rho0 and f.liftoff:
            lo -= 1
            other[lo] = False
        hi = f.i1
        while hi < n and other[hi] and zf[hi] > rho0 and f.touchdown:
            other[hi] = False
            hi += 1


def _other_parts(sm: _Samples, rho0: float, flights, other) -> list[Exclusion]:
    """Held / lift / motion / rest parts of the unused samples.

    A held part that a ballistic flight follows ends at that flight's apex (the
    release from rest).
    """
    t = sm.t
    touchdown_ends = {f.i1 for f in flights if f.touchdown}
    flight_starts = {f.i0: f for f in flights}
    out: list[Exclusion] = []
    for i0, i1 in _runs(other):
        if i1 - i0 < 3 or t[i1 - 1] - t[i0] < 0.01:  # flight edge samples, not a part
            continue
        parts = _classify(t, sm.z, sm.zf, sm.zdf, i0, i1, rho0, sm.sigma, sm.g_eff, sm.q,
                          final_touchdown=any(abs(i0 - e) <= 3 for e in touchdown_ends))
        nxt = flight_starts.get(i1)
        if (parts and parts[-1].kind == "held" and nxt is not None and nxt.has_apex
                and parts[-1].t_end < nxt.t_apex <= nxt.t_end):
            last = parts[-1]
            parts[-1] = Exclusion(last.t_start, nxt.t_apex, last.reason, last.kind)
        out.extend(parts)
    return out


def _exclusions(sm: _Samples, rho0: float, min_hop: float, flights, small, other,
                dropped) -> list[Exclusion]:
    """Every excluded part and dropped stride, sorted by start time."""
    t = sm.t
    excluded = list(dropped)
    for i0, i1 in _merge_runs(_runs(small), 3):
        excluded.append(Exclusion(float(t[i0]), float(t[i1 - 1]),
                                  f"hops lower than min_hop = {1e3 * min_hop:g} mm above rho0 "
                                  f"(settling)", "small_hops"))
    excluded.extend(_other_parts(sm, rho0, flights, other))
    for f in flights:
        if not f.has_apex:
            excluded.append(Exclusion(f.t_start, f.t_end, "ballistic but no apex in the span "
                                      "(thrown or pushed down; not usable as a stride end)",
                                      "no_apex"))
    excluded.extend(_glitches(t, sm.z_raw, sm.med_ref, sm.out_mask))
    excluded.sort(key=lambda e: (e.t_start, e.t_end))
    return excluded


_BREAKS = ("held", "lift", "motion", "rest", "no_apex")


def _number_sequences(strides: list[Stride], excluded: list[Exclusion]) -> None:
    """Number the hopping bouts: a non-hopping part between two strides starts a new one."""
    breaks = sorted(e.t_start for e in excluded if e.kind in _BREAKS)
    seq, prev = 0, None
    for s in strides:
        if prev is not None and any(prev.t_next <= b <= s.t_apex for b in breaks):
            seq += 1
        s.sequence = seq
        prev = s


def _no_stride_error(log: HopLog, rho0: float, min_hop: float, flights, stances,
                     usable: _Usable, excluded) -> HopLogError:
    """The error for a log without a complete stride, with what was found and excluded."""
    t0 = log_origin(log.t)
    summary = "; ".join(f"{e.reason} [{e.t_start - t0:.2f}-{e.t_end - t0:.2f} s"
                        f"{' from the first sample' if t0 else ''}]" for e in excluded[:6])
    return log.error(
        None,
        f"no complete stride (apex, stance, apex) in {log.row_label}s {log.rows[0]}-{log.rows[-1]}: "
        f"{len(flights)} ballistic flight(s) above rho0={rho0:g} m, "
        f"{sum(usable(f) for f in flights)} with an apex at "
        f"least {min_hop * 1e3:g} mm above rho0, {len(stances)} stance(s) between flights"
        + (f"; excluded: {summary}" if summary else ""))


def segment(
    log: HopLog,
    rho0: float,
    cutoff: float = 30.0,
    min_hop: float = 0.005,
    *,
    g: float = 9.81,
    check: bool = True,
    max_acceleration: float = MAX_ACCELERATION,
) -> Segmentation:
    """Find the strides of a hop log and report everything excluded.

    Parameters
    ----------
    log : HopLog
        From :func:`~.log_io.read_hop_log` or :meth:`~.log_io.HopLog.from_arrays`.
    rho0 : float
        Leg rest length = touchdown and liftoff height, m.
    cutoff : float
        Low-pass cut-off, Hz.
    min_hop : float
        Smallest usable apex above ``rho0``, m.
    g : float
        Gravity, m/s^2.
    check : bool
        Check the units by the flights' curvature (raise :class:`UnitError`).
    max_acceleration : float
        A sample implying a larger acceleration against its neighbours is an outlier,
        m/s^2.

    Returns
    -------
    Segmentation

    Raises
    ------
    UnitError
        The flights curve at more than 10 % from ``g`` (the message names the likely
        unit error).
    HopLogError
        Fewer than 20 samples; every apex below ``rho0``; a sample rate too low to
        resolve a stance (fewer than :data:`MIN_STANCE_SAMPLES` samples); no complete
        stride (the message lists what was excluded).
    """
    n = len(log.t)
    if n < 20:
        raise log.error(None, f"only {n} samples: no complete stride")
    sm = _prepare(log, g, cutoff, check, max_acceleration)
    above, flights = _find_flights(log, sm, rho0)
    stances = _find_stances(sm, rho0, above, flights)
    usable = _Usable(stances, rho0, min_hop)
    strides, dropped, stance_used = _build_strides(log, sm, rho0, stances, usable)
    small, other = _label_samples(sm, rho0, flights, stances, usable, stance_used, dropped)
    excluded = _exclusions(sm, rho0, min_hop, flights, small, other, dropped)
    _number_sequences(strides, excluded)
    if not strides:
        raise _no_stride_error(log, rho0, min_hop, flights, stances, usable, excluded)
    t = sm.t
    dt_med = float(np.median(np.diff(t)))
    return Segmentation(log=log, z_filtered=sm.zf, zd_filtered=sm.zdf, strides=strides,
                        cutoff=cutoff, excluded=excluded, flights=flights,
                        outliers=np.flatnonzero(sm.out_mask), noise=sm.sigma, g_eff=sm.g_eff,
                        rho0=rho0, g=g, min_hop=min_hop, curvature_measured=sm.curvature,
                        gaps=[(float(t[i]), float(t[i + 1]))
                              for i in np.flatnonzero(np.diff(t) > 3 * dt_med)])

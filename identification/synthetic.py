"""Synthetic vertical-hop logs: the drop experiment of thesis section 4.2.1.

The robot is released moving upwards (thrown up) at ``apex0 - 0.05 m`` and hops on its
own until it stands: each stance follows (4.1); liftoff is at ``rho0`` (or by the
force condition) with the stopper collision loss (4.3); once the rebound cannot reach
liftoff the body stays on the ground (damped oscillation to rest).  Options make the
session look like a real drop test: held still and released from rest (``hold``),
several drops with the robot resting and carried up by hand between them (``apex0`` a
sequence), sensor glitches, sample-time jitter, dropped samples, encoder-count output.

This simulator is written independently of :mod:`.hop_model` (numpy closed form of the
stance, event times by ``scipy.optimize.brentq``), so tests can check one against the
other.

Measurement chain (the planarizer): the true height ``z`` is perturbed by Gaussian
sensor noise (boom vibration, std ``noise`` m), converted to a boom angle
``phi = asin((z - pivot_height)/boom_length)``, quantised by a quadrature encoder of
``encoder_cpr`` counts per revolution with ``decoding``-times edge decoding (default
x4, what the thesis' HCTL-2032 counter chip does) mounted on a ``1:pulley_ratio`` pulley
(encoder turns ``pulley_ratio`` times per boom turn), and converted back to height.
With the defaults (2048 cpr, x4, 1:6, 1.67 m boom) one count is
``2 pi 1.67 / (2048*4*6) = 0.213 mm`` of height.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
from scipy.optimize import brentq

from slipcas.atomic import replacing

__all__ = ["SyntheticHopLog", "synthesize_hop_log", "height_resolution", "write_hop_csv"]


@dataclass
class SyntheticHopLog:
    """A simulated hop log and the truth behind it (SI units).

    Attributes
    ----------
    t, z : numpy.ndarray
        Sample times (s) and measured (noisy, quantised) heights (m).
    z_true : numpy.ndarray
        Noise-free heights at the sample times, m.
    apexes : numpy.ndarray
        ``(n, 2)`` true apex times (s) and heights (m), the release apex first.
    bottoms : numpy.ndarray
        ``(n, 2)`` true bottom times and heights, one per stance (the last one standing).
    params : dict
        Every argument the log was generated with.
    path : str or None
        The CSV written, if any.
    excluded : list of (t_start, t_end, kind)
        True non-hopping parts (s, s, ``held``/``lift``/``rest``/``glitch``); ``rest``
        starts at the touchdown that no liftoff follows.
    read_options : dict
        Keyword arguments :func:`read_hop_log` needs for the CSV (encoder counts).
    """

    t: np.ndarray
    z: np.ndarray
    z_true: np.ndarray
    apexes: np.ndarray
    bottoms: np.ndarray
    params: dict = field(default_factory=dict)
    path: str | None = None
    excluded: list = field(default_factory=list)
    read_options: dict = field(default_factory=dict)

    @property
    def log(self):
        """The measured samples as a :class:`~.log_io.HopLog` (SI units)."""
        from .log_io import HopLog

        return HopLog.from_arrays(self.t, self.z, name=self.path or "<synthetic>")


def height_resolution(encoder_cpr: int = 2048, decoding: int = 4, pulley_ratio: float = 6.0,
                      boom_length: float = 1.67) -> float:
    """Height per encoder count at a horizontal boom, m."""
    return 2 * math.pi * boom_length / (encoder_cpr * decoding * pulley_ratio)


class _Ballistic:
    def __init__(self, t0, z0, v0, g):
        self.t0, self.z0, self.v0, self.g = t0, z0, v0, g

    def __call__(self, t):
        s = t - self.t0
        return self.z0 + self.v0 * s - 0.5 * self.g * s**2


class _Stance:
    def __init__(self, t0, zd_td, k, d, m, rho0, g):
        self.t0 = t0
        self.a = d / (2 * m)
        self.w = math.sqrt(4 * m * k - d**2) / (2 * m)
        self.c1 = m * g / k
        self.c2 = (zd_td + self.a * self.c1) / self.w  # u'(0) = zd_td
        self.base = rho0 - self.c1
        self.k, self.d = k, d

    def u(self, s):
        return np.exp(-self.a * s) * (self.c1 * np.cos(self.w * s) + self.c2 * np.sin(self.w * s))

    def ud(self, s):
        a, w, c1, c2 = self.a, self.w, self.c1, self.c2
        return np.exp(-a * s) * ((w * c2 - a * c1) * np.cos(w * s) - (a * c2 + w * c1) * np.sin(w * s))

    def __call__(self, t):
        return self.base + self.u(t - self.t0)


def _simulate(k, d, m, rho0, m_leg, g, apex0, liftoff, max_hops=200, t0=0.0, thrown=True):
    """Piecewise segments ``[(t_start, fun), ...]``, apexes, bottoms, end time, last touchdown.

    ``thrown``: released moving up 5 cm below ``apex0`` (the thesis' experiment);
    else released from rest at ``apex0`` at ``t0``.
    """
    if 4 * m * k <= d**2:
        raise ValueError("overdamped stance (d**2 >= 4 m k): no hopping to simulate")
    if thrown:
        lift = 0.05 if apex0 - 0.05 > rho0 else 0.5 * (apex0 - rho0)
        z0, v0 = apex0 - lift, math.sqrt(2 * g * lift)
    else:
        z0, v0 = apex0, 0.0
    segs = [(t0, _Ballistic(t0, z0, v0, g))]
    apexes, bottoms = [(t0 + v0 / g, apex0)], []
    t_seg, z_seg, v_seg = t0, z0, v0
    mu = m / (m + m_leg)
    for _ in range(max_hops):
        t_td = t_seg + (v_seg + math.sqrt(v_seg**2 + 2 * g * (z_seg - rho0))) / g
        zd_td = v_seg - g * (t_td - t_seg)
        st = _Stance(t_td, zd_td, k, d, m, rho0, g)
        segs.append((t_td, st))
        half = math.pi / st.w
        s_b = brentq(st.ud, 1e-12, half, xtol=1e-15, rtol=1e-15)
        bottoms.append((t_td + s_b, st.base + st.u(s_b)))
        if st.u(s_b + half) <= st.c1:  # cannot rise back to rho0: stands
            return segs, np.array(apexes), np.array(bottoms), t_td + s_b + 3 * half, t_td
        s_stop = brentq(lambda s: st.u(s) - st.c1, s_b, s_b + half, xtol=1e-15, rtol=1e-15)
        if liftoff == "force" and d > 0:
            force = lambda s: st.k * (st.c1 - st.u(s)) - st.d * st.ud(s)  # noqa: E731
            s_lo = brentq(force, s_b, s_stop, xtol=1e-15, rtol=1e-15)
            z_lo, v_lo = st.base + st.u(s_lo), st.ud(s_lo)
            v2 = v_lo**2 - 2 * g * (rho0 - z_lo)
            if v2 <= 0:
                return segs, np.array(apexes), np.array(bottoms), t_td + s_lo + 0.5, t_td
            segs.append((t_td + s_lo, _Ballistic(t_td + s_lo, z_lo, v_lo, g)))
            t_c = t_td + s_lo + (v_lo - math.sqrt(v2)) / g
            v_c = math.sqrt(v2)
        else:
            t_c, v_c = t_td + s_stop, float(st.ud(s_stop))
        v_up = mu * v_c
        segs.append((t_c, _Ballistic(t_c, rho0, v_up, g)))
        apexes.append((t_c + v_up / g, rho0 + v_up**2 / (2 * g)))
        t_seg, z_seg, v_seg = t_c, rho0, v_up
    return segs, np.array(apexes), np.array(bottoms), t_seg + 1.0, t_seg


class _Hold:
    def __init__(self, h):
        self.h = h

    def __call__(self, t):
        return np.full(np.shape(t), self.h, dtype=float)


class _HandLift:
    """Minimum-jerk blend from the resting motion ``f_from`` to height ``h`` over ``dur`` s."""

    def __init__(self, f_from, t0, dur, h):
        self.f_from, self.t0, self.dur, self.h = f_from, t0, dur, h

    def __call__(self, t):
        s = np.clip((t - self.t0) / self.dur, 0.0, 1.0)
        b = s**3 * (10 - 15 * s + 6 * s**2)
        return (1 - b) * self.f_from(t) + b * self.h


def write_hop_csv(path, t, z, time_unit="s", height_unit="m", meta=None, counts_per_m=None,
                  height_offset=0.0, columns=("time", "z")) -> str:
    """Write a hop log CSV atomically (temporary file, then rename).

    Parameters
    ----------
    path : str or pathlib.Path
        Destination.
    t, z : array_like
        Times (s) and heights (m); converted to ``time_unit`` / ``height_unit``.
    time_unit : {"s", "ms", "us"}
    height_unit : {"m", "mm", "counts"}
    meta : dict, optional
        Written as ``# key: value`` comment lines.
    counts_per_m, height_offset : float
        For ``height_unit="counts"``: written counts are ``round((z - height_offset) *
        counts_per_m)``.
    columns : (str, str)
        Names of the time and height columns (the unit is appended in brackets).
    """
    tscale = {"s": 1.0, "ms": 1e3, "us": 1e6}[time_unit]
    tdec = {"s": 6, "ms": 3, "us": 0}[time_unit]
    lines = [f"# {k}: {v}" for k, v in (meta or {}).items()]
    lines.append(f"{columns[0]} [{time_unit}],{columns[1]} [{height_unit}]")
    tt = np.asarray(t) * tscale
    if height_unit == "counts":
        if not counts_per_m:
            raise ValueError("height_unit='counts' needs counts_per_m")
        cc = np.round((np.asarray(z) - height_offset) * counts_per_m).astype(np.int64)
        body = "\n".join(f"{a:.{tdec}f},{c:d}" for a, c in zip(tt, cc))
    else:
        zscale = {"m": 1.0, "mm": 1e3}[height_unit]
        zdec = {"m": 7, "mm": 4}[height_unit]
        arr = np.column_stack([tt, np.asarray(z) * zscale])
        body = "\n".join(f"{a:.{tdec}f},{b:.{zdec}f}" for a, b in arr)
    path = Path(path)
    with replacing(path) as tmp:
        Path(tmp).write_text("\n".join(lines) + "\n" + body + "\n")
    return str(path)


def _check_pairs(name, v, width):
    out = []
    for item in v:
        vals = tuple(float(x) for x in item)
        if len(vals) != width or not all(math.isfinite(x) for x in vals):
            raise ValueError(f"{name} entries must be {width} finite numbers, got {item!r}")
        out.append(vals)
    return tuple(out)


def synthesize_hop_log(
    path: str | Path | None = None,
    *,
    k: float = 2350.0,
    d: float = 6.09,
    m: float = 2.58,
    rho0: float = 0.225,
    m_leg: float = 0.5,
    g: float = 9.81,
    apex0: float | Sequence[float] = 0.40,
    liftoff: str = "stopper",
    sample_rate: float = 1000.0,
    noise: float = 2e-4,
    encoder_cpr: int = 2048,
    decoding: int = 4,
    pulley_ratio: float = 6.0,
    boom_length: float = 1.67,
    pivot_height: float = 0.30,
    settle: float = 0.5,
    seed: int | None = None,
    time_unit: str = "s",
    height_unit: str = "m",
    hold: float = 0.0,
    rest: float = 0.8,
    lift: float = 0.8,
    glitches: int | Sequence[tuple[float, float, float]] = (),
    jitter: float = 0.0,
    gaps: int | Sequence[tuple[float, float]] = (),
    counts_per_m: float | None = None,
    columns: tuple[str, str] = ("time", "z"),
) -> SyntheticHopLog:
    """Simulate a drop-test session and its measurement; optionally write the CSV.

    By default one throw as in the thesis (released moving up 5 cm below ``apex0``).
    Realistic sessions: ``hold > 0`` holds the robot still at ``apex0`` for ``hold`` s
    and releases it from rest; a sequence ``apex0`` gives several drops in one log, the
    robot resting ``rest`` s on its leg, carried up by hand for ``lift`` s (smooth, not
    ballistic) and held (``hold`` s, at least 0.3 s) before each further release.

    Parameters
    ----------
    path : str or pathlib.Path, optional
        Where to write the CSV (format of :func:`read_hop_log`); nothing written if None.
    k, d, m : float
        True spring (N/m), damping (N s/m) and body mass (kg).
    rho0 : float
        Leg rest length, m.
    m_leg : float
        Leg mass picked up at liftoff (4.3), kg.
    g : float
        Gravity, m/s^2.
    apex0 : float or sequence of float
        Release (apex) height of each drop, m.
    liftoff : {"stopper", "force"}
        Liftoff event of the simulated robot.
    sample_rate : float
        Logging rate, Hz (sampling phase randomised by ``seed``).
    noise : float
        Standard deviation of the height noise before quantisation, m.
    encoder_cpr, decoding, pulley_ratio, boom_length, pivot_height
        Encoder counts per revolution, edge decoding factor (4 = x4 quadrature),
        pulley ratio (encoder turns per boom turn), boom length (m) and the height of
        the boom pivot (m; the boom is horizontal at this height).
    settle : float
        Time logged after the last liftoff failed (standing), s, at least.
    seed : int, optional
        Random seed for noise, sampling phase, jitter and random glitches/gaps.
    time_unit : {"s", "ms", "us"}
        Unit of the CSV's time column.
    height_unit : {"m", "mm", "counts"}
        Unit of the CSV's height column.  ``"counts"`` writes the counts of a linear
        encoder of ``counts_per_m`` (default ``1/height_resolution(...)``) zeroed at
        ``pivot_height`` (read back with ``counts_per_m=..., height_offset=pivot_height``);
        the heights are then quantised linearly instead of through the boom geometry.
    hold : float
        Held still before each release, s (0: the first drop is thrown).
    rest : float
        Resting on the leg before the hand lift to the next drop, s.
    lift : float
        Duration of each hand lift, s.
    glitches : int or sequence of (t, duration, jump)
        Sensor glitches added to the measured height: ``(s, s, m)`` tuples, or a number of
        +0.11 m, 1 ms glitches placed at random in flights.
    jitter : float
        Standard deviation of the sample-time jitter, s.
    gaps : int or sequence of (t, duration)
        Dropped samples: ``(s, s)`` tuples, or a number of 20 ms gaps placed at random in
        flights.
    counts_per_m : float, optional
        Encoder scale for ``height_unit="counts"``, counts per m.
    columns : (str, str)
        Names of the CSV's time and height columns (``read_options`` then names them
        when they are not the default aliases).

    Returns
    -------
    SyntheticHopLog
        With the true excluded spans in ``excluded`` and the options
        :func:`read_hop_log` needs in ``read_options``.
    """
    heights = tuple(float(h) for h in np.atleast_1d(np.asarray(apex0, dtype=float)))
    params: dict[str, Any] = dict(k=k, d=d, m=m, rho0=rho0, m_leg=m_leg, g=g, apex0=apex0, liftoff=liftoff,
                                  sample_rate=sample_rate, noise=noise, encoder_cpr=encoder_cpr,
                                  decoding=decoding, pulley_ratio=pulley_ratio, boom_length=boom_length,
                                  pivot_height=pivot_height, seed=seed)
    _check_session(params, heights, hold=hold, rest=rest, lift=lift, jitter=jitter, time_unit=time_unit,
                   height_unit=height_unit, counts_per_m=counts_per_m)
    rng = np.random.default_rng(seed)
    ses = _session(k, d, m, rho0, m_leg, g, heights, liftoff, hold, rest, lift, settle)
    ts = _sample_times(rng, ses.t_end, sample_rate, jitter)
    # flights (apex +- 40 % of the fall) for random glitches and gaps
    flights = [(a - 0.4 * math.sqrt(2 * (hh - rho0) / g), a + 0.4 * math.sqrt(2 * (hh - rho0) / g))
               for a, hh in ses.hop_apexes if hh - rho0 > 0.02]
    if isinstance(gaps, (int, np.integer)):
        picks = rng.choice(len(flights), size=min(int(gaps), len(flights)), replace=False)
        gaps = [(float(rng.uniform(*flights[j])), 0.02) for j in sorted(picks)]
    gap_spans = _check_pairs("gaps", gaps, 2)
    keep = np.ones(ts.size, bool)
    for tg, dur in gap_spans:
        keep &= ~((ts >= tg) & (ts < tg + dur))
    ts = ts[keep]
    z_true = _true_heights(ses.segs, ts)
    z_noisy = z_true + noise * rng.standard_normal(ts.size)
    glitch_spans = _glitch_spans(rng, glitches, flights, ts)
    for tg, dur, jump in glitch_spans:
        z_noisy[(ts >= tg) & (ts < tg + max(dur, 1e-9))] += jump
        ses.excluded.append((tg, tg + dur, "glitch"))
    z_meas, read_options, extra = _measure(z_noisy, height_unit, columns, counts_per_m, encoder_cpr, decoding,
                                           pulley_ratio, boom_length, pivot_height)
    params.update(extra)
    params.update(hold=hold, rest=rest, lift=lift, jitter=jitter, gaps=gap_spans, glitches=glitch_spans)
    out = SyntheticHopLog(t=ts, z=z_meas, z_true=z_true, apexes=ses.apexes, bottoms=ses.bottoms,
                          params=params, excluded=sorted(ses.excluded), read_options=read_options)
    if path is not None:
        meta = _csv_meta(params, heights, read_options, height_unit)
        out.path = write_hop_csv(path, ts, z_meas, time_unit, height_unit, meta,
                                 counts_per_m=read_options.get("counts_per_m"),
                                 height_offset=read_options.get("height_offset", 0.0),
                                 columns=columns)
    return out


def _check_session(params: dict, heights: tuple, *, hold, rest, lift, jitter, time_unit, height_unit,
                   counts_per_m) -> None:
    """ValueError naming the first bad argument of :func:`synthesize_hop_log`."""
    for name in ("k", "m", "rho0", "g", "sample_rate", "boom_length"):
        v = params[name]
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive finite number, got {v!r}")
    if not (params["d"] >= 0 and params["m_leg"] >= 0 and params["noise"] >= 0):
        raise ValueError("d, m_leg and noise must be >= 0")
    if not heights:
        raise ValueError("apex0 must hold at least one height")
    for h in heights:
        if not (math.isfinite(h) and h > params["rho0"]):
            raise ValueError(f"apex0={h} must be above rho0={params['rho0']}")
    for name, v in (("hold", hold), ("rest", rest), ("lift", lift), ("jitter", jitter)):
        if not (math.isfinite(v) and v >= 0):
            raise ValueError(f"{name} must be >= 0 (s), got {v!r}")
    if len(heights) > 1 and (rest <= 0 or lift <= 0):
        raise ValueError("several drops need rest > 0 and lift > 0 (s)")
    _check_units(time_unit, height_unit, counts_per_m)


def _check_units(time_unit, height_unit, counts_per_m) -> None:
    """ValueError for a unit or encoder scale of the CSV that :func:`write_hop_csv` cannot write."""
    if time_unit not in ("s", "ms", "us"):
        raise ValueError(f"time_unit must be 's', 'ms' or 'us', got {time_unit!r}")
    if height_unit not in ("m", "mm", "counts"):
        raise ValueError(f"height_unit must be 'm', 'mm' or 'counts', got {height_unit!r}")
    if counts_per_m is not None and not (math.isfinite(counts_per_m) and counts_per_m > 0):
        raise ValueError(f"counts_per_m must be positive, got {counts_per_m!r}")


@dataclass
class _Session:
    """The simulated session: height pieces ``segs`` (start time, function of t), the
    apexes and bottoms of every drop, the excluded spans, the apexes between two stances
    and the end of the log (s)."""

    segs: list
    apexes: np.ndarray
    bottoms: np.ndarray
    excluded: list
    hop_apexes: list
    t_end: float


def _session(k, d, m, rho0, m_leg, g, heights, liftoff, hold, rest, lift, settle) -> _Session:
    """The session: (held) release, hops, rest, hand lift, held, release, ..."""
    segs: list[tuple[float, Any]] = []  # (start time s, the height function from then on)
    excluded: list[tuple[float, float, str]] = []
    apexes, bottoms, hop_apexes = [], [], []
    t = 0.0
    t_rest = t_end = math.nan  # (set by the first drop's stride simulation)
    for i, h in enumerate(heights):
        thrown = i == 0 and hold <= 0
        if i > 0:
            t_lift = t_rest + rest
            excluded.append((t_rest, t_lift, "rest"))
            segs.append((t_lift, _HandLift(segs[-1][1], t_lift, lift, h)))
            excluded.append((t_lift, t_lift + lift, "lift"))
            t = t_lift + lift
        if not thrown:
            dur = hold if i == 0 else max(hold, 0.3)
            segs.append((t, _Hold(h)))
            excluded.append((t, t + dur, "held"))
            t += dur
        sg, ap, bt, t_end, t_rest = _simulate(k, d, m, rho0, m_leg, g, h, liftoff, t0=t,
                                              thrown=thrown)
        segs.extend(sg)
        apexes.append(ap)
        bottoms.append(bt)
        hop_apexes.extend(ap[1:])  # apexes between two stances (not the release)
    t_end += settle
    excluded.append((t_rest, t_end, "rest"))
    return _Session(segs, np.vstack(apexes), np.vstack(bottoms), excluded, hop_apexes, t_end)


def _sample_times(rng, t_end: float, sample_rate: float, jitter: float) -> np.ndarray:
    """Sample times from a random phase to ``t_end`` (s), jittered (sorted, kept in range)."""
    t0 = rng.uniform(0, 1 / sample_rate)
    ts = t0 + np.arange(int(math.floor((t_end - t0) * sample_rate)) + 1) / sample_rate
    if jitter > 0:
        ts = np.sort(ts + rng.normal(0.0, jitter, ts.size))
        ts = ts[(ts >= 0) & (ts <= t_end)]
    return ts


def _true_heights(segs: list, ts: np.ndarray) -> np.ndarray:
    """The true height at ``ts``: each sample from the piece it falls in."""
    starts = np.array([st for st, _ in segs])
    idx = np.searchsorted(starts, ts, side="right") - 1
    z_true = np.empty_like(ts)
    for i, (_, fun) in enumerate(segs):
        sel = idx == i
        if sel.any():
            z_true[sel] = fun(ts[sel])
    return z_true


def _glitch_spans(rng, glitches, flights: list, ts: np.ndarray) -> tuple:
    """The glitches as checked ``(t, duration, jump)`` triples; a number of glitches is
    placed on samples in random flights (+0.11 m for 1 ms)."""
    if isinstance(glitches, (int, np.integer)):
        picks = rng.choice(len(flights), size=min(int(glitches), len(flights)), replace=False)
        glitches = []
        for j in sorted(picks):  # on a sample, so that the glitch is in the data
            i = min(int(np.searchsorted(ts, rng.uniform(*flights[j]))), ts.size - 1)
            glitches.append((float(ts[i]) - 1e-7, 1e-3, 0.11))
    return _check_pairs("glitches", glitches, 3)


def _measure(z_noisy, height_unit, columns, counts_per_m, encoder_cpr, decoding, pulley_ratio, boom_length,
             pivot_height) -> tuple[np.ndarray, dict, dict]:
    """``(z_meas, read_options, params)``: the logged height (linear-encoder counts or the
    boom encoder's quantisation), the options :func:`read_hop_log` needs for the CSV and
    the parameters the measurement adds."""
    read_options: dict = {}
    extra: dict = {}
    if height_unit == "counts":
        cpm = counts_per_m or 1.0 / height_resolution(encoder_cpr, decoding, pulley_ratio, boom_length)
        counts = np.round((z_noisy - pivot_height) * cpm)
        z_meas = counts / cpm + pivot_height
        read_options = {"counts_per_m": float(cpm), "height_offset": float(pivot_height)}
        extra["counts_per_m"] = float(cpm)
    else:
        dphi = 2 * math.pi / (encoder_cpr * decoding * pulley_ratio)
        phi = np.arcsin(np.clip((z_noisy - pivot_height) / boom_length, -1, 1))
        z_meas = pivot_height + boom_length * np.sin(np.round(phi / dphi) * dphi)
    if columns[0].lower() not in ("time", "t", "timestamp"):
        read_options["time_column"] = columns[0]
    if columns[1].lower() not in ("z", "height"):
        read_options["height_column"] = columns[1]
    return z_meas, read_options, extra


def _csv_meta(params: dict, heights: tuple, read_options: dict, height_unit: str) -> dict:
    """The ``# key: value`` lines of the CSV: the truth and the session's recipe."""
    meta: dict[str, Any] = {"source": "slipcas.identification.synthesize_hop_log (synthetic)"}
    meta.update({f"true_{n}": params[n] for n in ("k", "d", "m", "rho0", "m_leg", "g")})
    meta.update({n: params[n] for n in ("liftoff", "sample_rate", "noise", "encoder_cpr",
                                        "decoding", "pulley_ratio", "boom_length", "seed")})
    hold, glitches, gaps, jitter = params["hold"], params["glitches"], params["gaps"], params["jitter"]
    if len(heights) > 1 or hold > 0:
        meta.update(drops=len(heights), hold=hold)
    if glitches:
        meta["glitches"] = "; ".join(f"t={a:.4f} s {c:+.3f} m for {1e3 * b:.1f} ms"
                                     for a, b, c in glitches)
    if gaps:
        meta["gaps"] = "; ".join(f"t={a:.4f} s for {1e3 * b:.1f} ms" for a, b in gaps)
    if jitter:
        meta["jitter"] = jitter
    if height_unit == "counts":
        meta.update(counts_per_m=read_options["counts_per_m"],
                    height_offset=read_options["height_offset"])
    return meta


#: Recipe of the shipped example logs (``identification/data``): Table 4.2 values,
#: ``m_leg = 0.3 kg`` (our assumption), five throws from 0.36 to 0.44 m, 1 kHz, 0.2 mm noise.
EXAMPLE_RECIPE: list[dict[str, Any]] = [
    dict(k=2350.0, d=6.09, m=2.58, rho0=0.225, m_leg=0.3, apex0=0.36 + 0.02 * i, seed=4200 + i) for i in range(5)]

#: Recipe of the shipped raw-logger examples: the same robot dropped by hand as on a real
#: rig - held still, let go, resting, carried up again; a glitch, jitter, a gap.
RAW_EXAMPLE_RECIPE: dict[str, dict[str, Any]] = {
    # 500 Hz logger, ms and mm columns, 4 drops, 50 us jitter, a 20 ms gap, one glitch
    "raw_drops_500hz.csv": dict(k=2350.0, d=6.09, m=2.58, rho0=0.225, m_leg=0.3,
                                apex0=(0.40, 0.37, 0.43, 0.39), hold=0.6, sample_rate=500.0,
                                jitter=5e-5, gaps=1, glitches=1, time_unit="ms",
                                height_unit="mm", seed=4300),
    # 1 kHz, microsecond timestamps, raw encoder counts (5000 counts/m, zero at 0.30 m)
    "raw_encoder_counts.csv": dict(k=2350.0, d=6.09, m=2.58, rho0=0.225, m_leg=0.3,
                                   apex0=(0.41, 0.38, 0.42), hold=0.8, sample_rate=1000.0,
                                   glitches=1, time_unit="us", height_unit="counts",
                                   counts_per_m=5000.0, columns=("timestamp", "encoder"),
                                   seed=4301),
}


def write_example_logs(directory: str | Path, raw: bool = True) -> list[str]:
    """Regenerate the shipped example logs in ``directory``: ``hop_table42_<i>.csv`` and
    (``raw=True``) the raw-logger files of :data:`RAW_EXAMPLE_RECIPE`."""
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    out = [str(synthesize_hop_log(directory / f"hop_table42_{i}.csv", **kw).path)
           for i, kw in enumerate(EXAMPLE_RECIPE)]
    if raw:
        out += [str(synthesize_hop_log(directory / name, **kw).path) for name, kw in RAW_EXAMPLE_RECIPE.items()]
    return out

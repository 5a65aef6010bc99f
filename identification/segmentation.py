"""Segmenting a hop log into strides: filtering, apex and bottom detection.

1. Zero-phase low-pass: 4th-order Butterworth run forwards and backwards
   (``scipy.signal.filtfilt``, as the thesis), cut-off ``cutoff`` Hz.
2. Flight phases: runs of the filtered height above ``rho0``.  The apex of a flight
   phase is located at the downward zero crossing of the filtered velocity and refined
   by a least-squares parabola through the *raw* samples of that flight phase (flight is
   ballistic, so the parabola is the exact model and the refinement is unbiased).
3. Stance phases: runs below ``rho0`` between two flight phases.  The bottom is refined
   by a least-squares quartic through the raw samples near the filtered minimum (those
   within 30 % of the compression depth of it).
4. A stride is apex -> stance -> apex.  Hops lower than ``min_hop`` above ``rho0`` end
   the usable part of the log (the robot is settling).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.signal import butter, filtfilt

from .log_io import HopLog, HopLogError

__all__ = ["Stride", "Segmentation", "lowpass", "segment", "MIN_STANCE_SAMPLES"]

#: A stance must span at least this many samples to be resolved.
MIN_STANCE_SAMPLES = 10


@dataclass
class Stride:
    """One measured stride (SI units; indices into the log's samples)."""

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

    @property
    def t_stance(self) -> float:
        """Measured stance duration (filtered height below rho0), s."""
        return self.t_liftoff - self.t_touchdown


@dataclass
class Segmentation:
    """Result of :func:`segment`."""

    log: HopLog
    z_filtered: np.ndarray
    zd_filtered: np.ndarray
    strides: list
    cutoff: float


def lowpass(t: np.ndarray, z: np.ndarray, cutoff: float = 30.0, order: int = 4) -> np.ndarray:
    """Zero-phase Butterworth low-pass of ``z`` (any unit) sampled at times ``t`` (s).

    ``cutoff`` (Hz) is limited to 40 % of the Nyquist frequency.
    """
    fs = 1.0 / float(np.median(np.diff(t)))
    wn = min(cutoff / (0.5 * fs), 0.4)
    b, a = butter(order, wn)
    return filtfilt(b, a, z, padlen=min(3 * max(len(a), len(b)), len(z) - 1))


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open index ranges ``[i0, i1)`` where ``mask`` is True."""
    m = np.concatenate([[False], mask, [False]]).astype(np.int8)
    dm = np.diff(m)
    return list(zip(np.flatnonzero(dm == 1), np.flatnonzero(dm == -1)))


def _crossing(t, zf, i, level):
    """Interpolated time at which ``zf`` crosses ``level`` between samples i-1 and i."""
    if i <= 0 or i >= len(t):
        return float(t[min(max(i, 0), len(t) - 1)])
    z0, z1 = zf[i - 1] - level, zf[i] - level
    frac = z0 / (z0 - z1) if z0 != z1 else 0.5
    return float(t[i - 1] + frac * (t[i] - t[i - 1]))


def _apex(t, z, zf, zdf, i0, i1):
    """Refined apex ``(t_apex, h, i_apex)`` of the flight run ``[i0, i1)`` or None."""
    j = np.flatnonzero((zdf[i0:i1 - 1] > 0) & (zdf[i0 + 1:i1] <= 0))
    if j.size == 0:
        return None
    ja = i0 + int(j[np.argmax(zf[i0 + j])])
    lo, hi = i0 + 1, i1 - 1  # drop the transition samples at both ends
    if hi - lo < 5 or not (lo < ja < hi - 1):
        return None
    tc = t[ja]
    c2, c1, c0 = np.polyfit(t[lo:hi] - tc, z[lo:hi], 2)
    if c2 >= 0:
        return None
    ta = -c1 / (2 * c2)
    if not (t[lo] - tc <= ta <= t[hi - 1] - tc):
        return None
    return float(tc + ta), float(c0 - c1**2 / (4 * c2)), ja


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
    # polish the dense-grid minimum with Newton on p'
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


def segment(
    log: HopLog,
    rho0: float,
    cutoff: float = 30.0,
    min_hop: float = 0.005,
) -> Segmentation:
    """Find the strides of a hop log.

    Parameters
    ----------
    log : HopLog
        From :func:`read_hop_log`.
    rho0 : float
        Leg rest length = touchdown and liftoff height, m.
    cutoff : float
        Low-pass cut-off, Hz.
    min_hop : float
        Smallest usable apex above ``rho0``, m.

    Returns
    -------
    Segmentation

    Raises
    ------
    HopLogError
        Every apex below ``rho0``; a sample rate too low to resolve a stance
        (fewer than :data:`MIN_STANCE_SAMPLES` samples); no complete stride.
    """
    t, z = log.t, log.z
    if len(t) < 20:
        raise HopLogError(log.path, None, f"only {len(t)} samples: no complete stride")
    zf = lowpass(t, z, cutoff)
    zdf = np.gradient(zf, t)
    fs = log.sample_rate

    flights = [r for r in _runs(zf > rho0) if r[1] - r[0] >= 3]
    if not flights:
        j = int(np.argmax(zf))
        raise HopLogError(
            log.path, int(log.rows[j]),
            f"apex below rho0: the highest point of the log is z={zf[j]:.4g} m, below "
            f"rho0={rho0:g} m, so the robot never leaves the ground (wrong rho0 or a "
            f"height offset in the log?)",
        )
    apexes = []
    for i0, i1 in flights:
        a = _apex(t, z, zf, zdf, i0, i1)
        if a is not None and a[1] - rho0 < min_hop:
            a = None
        apexes.append(a)

    strides = []
    for n in range(len(flights) - 1):
        s0, s1 = flights[n][1], flights[n + 1][0]
        if apexes[n] is None or apexes[n + 1] is None:
            continue
        if s1 - s0 < MIN_STANCE_SAMPLES:
            raise HopLogError(
                log.path, int(log.rows[s0]),
                f"sample rate {fs:.4g} Hz too low to resolve stance: the stance starting "
                f"here spans only {s1 - s0} samples (need >= {MIN_STANCE_SAMPLES}); log at "
                f"a higher rate",
            )
        tb, zb = _bottom(t, z, zf, s0, s1, rho0)
        ta, h, ia = apexes[n]
        tn, hn, inx = apexes[n + 1]
        strides.append(Stride(
            t_apex=ta, h=h, t_bottom=tb, z_bottom=zb, t_next=tn, h_next=hn,
            t_touchdown=_crossing(t, zf, s0, rho0), t_liftoff=_crossing(t, zf, s1, rho0),
            i_apex=ia, i_next=inx,
        ))
    if not strides:
        n_ok = sum(a is not None for a in apexes)
        raise HopLogError(
            log.path, None,
            f"no complete stride (apex, stance, apex) in rows {log.rows[0]}-{log.rows[-1]}: "
            f"{len(flights)} flight phase(s) above rho0={rho0:g} m, {n_ok} with an apex at "
            f"least {min_hop * 1e3:g} mm above rho0",
        )
    return Segmentation(log=log, z_filtered=zf, zd_filtered=zdf, strides=strides, cutoff=cutoff)

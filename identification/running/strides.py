"""Events and strides of a running log: apex, touchdown, bottom, liftoff; the rest excluded.

1. **Units.**  The flights' curvature is measured without assuming units
   (:func:`slipcas.identification.segmentation.check_units`); a log whose flights do not
   curve at ``g`` raises :class:`~slipcas.identification.UnitError` naming the likely
   factor ("is the time column in ms?").
2. **Contact.**  From the ``contact`` column when logged; else from the leg-length
   column (``rho`` shorter than its flight value by more than ``margin``); else, as the
   thesis does, from the toe height ``z - rho0 cos(theta)`` (below ``margin``: stance).
   Runs shorter than 3 samples are merged into their neighbours.
3. **Flights** are the runs off the ground; two samples next to each contact are
   dropped and the rest fitted with :func:`slipcas.estimation.apex_from_flight`, which
   gives the apex state ``[z, ydot]``, its time and covariance, and rejects a span that
   is not ballistic.  A flight whose apex lies outside its samples cannot start or end a
   stride.
4. **Stances** between two fitted flights with their apexes are strides: touchdown is
   where the descending flight's parabola reaches ``L_td cos(theta_td)`` (``L_td``: the
   logged leg length in flight, else ``rho0``), liftoff the middle of the sample interval
   where the contact ends, bottom the vertex of a parabola through the leg lengths
   (``rho`` column, else ``z / cos(theta)``, thesis (4.5)) near their minimum.
5. **Excluded** (with time span, 1-based rows and reason, as in the hop logs): the start
   before the first apex, the stop after the last, flights that are not ballistic,
   stances that are too long (resting), reach below ``fall_height`` (a fall) or are not
   framed by two apexes.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from slipcas.estimation import ApexEstimate, FlightFitError, apex_from_flight

from ..log_io import UnitError
from ..segmentation import Exclusion, check_units, noise_level
from .log_io import RunLog, RunLogError

__all__ = ["RunStride", "RunSegmentation", "segment_run", "NoStrides", "MAX_STANCE_TIME"]

#: A contact longer than this (s) is not a running stance (resting, standing).
MAX_STANCE_TIME = 0.6
_EDGE = 2  # flight samples dropped next to each contact


class NoStrides(RunLogError):
    """A running log in which no stride (apex, stance, apex) could be found."""


@dataclass
class RunStride:
    """One measured stride, apex to apex (SI units; times on the log's clock).

    Attributes
    ----------
    apex, apex_next : ApexEstimate
        Flight fits before and after the stance (``.X = [z, ydot]``, ``.cov``, ``.t_apex``).
    t_td, t_b, t_lo : float
        Touchdown, bottom (shortest leg) and liftoff times, s.
    rho_min : float
        Shortest leg length in stance, m.
    theta_td, theta_lo : float
        Leg angle at touchdown and liftoff, rad.
    rho_td, rho_lo : float
        Logged leg length before touchdown and at liftoff, m (NaN without a ``rho`` column).
    t_stance_samples, tau_samples : numpy.ndarray
        Stance sample times (s from touchdown) and logged hip torques (N m; empty without a
        ``tau`` column).
    i_td, i_lo : int
        First and last stance sample.
    sequence : int
        Running bout the stride belongs to (a new one after every excluded span).
    var_theta_td, var_rho : float
        Variance of ``theta_td`` (rad^2: encoder quantisation ``q^2/12``, or the scatter of the
        held samples if larger) and of a logged leg length (m^2, ``q^2/12``).
    """

    apex: ApexEstimate
    apex_next: ApexEstimate
    t_td: float
    t_b: float
    t_lo: float
    rho_min: float
    theta_td: float
    theta_lo: float
    rho_td: float
    rho_lo: float
    t_stance_samples: np.ndarray
    tau_samples: np.ndarray
    i_td: int
    i_lo: int
    sequence: int = 0
    var_theta_td: float = 0.0
    var_rho: float = 0.0

    @property
    def t_stance(self) -> float:
        """Stance duration, s."""
        return self.t_lo - self.t_td

    @property
    def period(self) -> float:
        """Apex to apex, s."""
        return self.apex_next.t_apex - self.apex.t_apex


@dataclass
class RunSegmentation:
    """Result of :func:`segment_run`: strides, exclusions and what was measured."""

    log: RunLog
    strides: list
    excluded: list
    contact: np.ndarray
    flights: list  # (i0, i1, ApexEstimate or None, reason)
    noise: float
    rho0: float
    g: float
    contact_source: str
    curvature: float = math.nan
    extra: dict = field(default_factory=dict)

    @property
    def n_sequences(self) -> int:
        return len({s.sequence for s in self.strides})


def _runs(mask: np.ndarray) -> list[tuple[int, int, bool]]:
    """Maximal runs ``(i0, i1, value)`` (``[i0, i1)``) of a boolean array."""
    if mask.size == 0:
        return []
    edges = np.flatnonzero(np.diff(mask.astype(int))) + 1
    starts = np.r_[0, edges]
    ends = np.r_[edges, mask.size]
    return [(int(a), int(b), bool(mask[a])) for a, b in zip(starts, ends)]


def _clean(mask: np.ndarray, shortest: int = 3) -> np.ndarray:
    """Flip runs shorter than ``shortest`` samples (sensor chatter) to their neighbours."""
    m = mask.copy()
    for a, b, v in _runs(m):
        if b - a < shortest and a > 0 and b < m.size:
            m[a:b] = not v
    return m


def _fmt(t: float) -> str:
    return f"{t:.3f} s"


def _contact(log: RunLog, rho0: float, margin: float) -> tuple[np.ndarray, str]:
    if log.contact is not None:
        return log.contact > 0.5, "contact column"
    if log.rho is not None:
        rho_fl = float(np.percentile(log.rho, 90))
        return log.rho < rho_fl - margin, "leg length column"
    return log.z - rho0 * np.cos(log.theta) < margin, "toe height z - rho0 cos(theta)"


def _bottom(t: np.ndarray, L: np.ndarray) -> tuple[float, float]:
    """Vertex of a parabola through the leg lengths near their minimum."""
    j = int(np.argmin(L))
    a, b = max(j - 8, 0), min(j + 9, L.size)
    if b - a >= 5:
        s = t[a:b] - t[j]
        c = np.polyfit(s, L[a:b], 2)
        if c[0] > 0:
            sv = -c[1] / (2 * c[0])
            if abs(sv) <= max(abs(s[0]), abs(s[-1])):
                return float(t[j] + sv), float(np.polyval(c, sv))
    return float(t[j]), float(L[j])


def segment_run(
    log: RunLog,
    rho0: float,
    g: float = 9.81,
    *,
    margin: float | None = None,
    fall_height: float | None = None,
    check: bool = True,
) -> RunSegmentation:
    """Find the strides of a running log and exclude what is not running.

    Parameters
    ----------
    log : RunLog
    rho0 : float
        Leg rest length, m.
    g : float
        Gravity, m/s^2.
    margin : float, optional
        Contact threshold on the toe height or the leg shortening, m (default
        ``max(4 noise, 1 mm)``).
    fall_height : float, optional
        A stance whose hip goes below this height (m) is a fall (default ``0.4 rho0``).
    check : bool
        Check the units from the flights' curvature first.

    Returns
    -------
    RunSegmentation

    Raises
    ------
    UnitError
        The flights do not curve at ``g`` (units off by a factor of 1000, say).
    NoStrides
        No stride found (the message says what the log holds instead).
    ValueError
        ``rho0`` or ``g`` not positive.
    """
    for name, v in (("rho0", rho0), ("g", g)):
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a positive number, got {v!r}")
    sigma = noise_level(log.z)
    margin = max(4 * sigma, 1e-3) if margin is None else float(margin)
    fall_height = 0.4 * rho0 if fall_height is None else float(fall_height)
    curv = math.nan
    if check:
        try:
            curv, _ = check_units(log, g=g, sigma=sigma)
        except UnitError as exc:  # name the row where the log's samples start
            raise UnitError(log.path, int(log.rows[0]), f"from this row on, the {exc.reason}",
                            log.row_label) from None
    contact, source = _contact(log, rho0, margin)
    contact = _clean(contact)
    runs = _runs(contact)
    excl = _Exclusions(log)
    fits, flights = _fit_flights(log, runs, g, excl)
    strides = _strides(log, runs, fits, rho0, g, fall_height, excl)
    _start_stop(log.t, strides, excl)
    excluded = [e for e in excl.spans if not _covered(e, excl.spans)]
    excluded.sort(key=lambda e: e.t_start)
    seg = RunSegmentation(log=log, strides=strides, excluded=excluded, contact=contact, flights=flights,
                          noise=sigma, rho0=float(rho0), g=float(g), contact_source=source, curvature=curv)
    if not strides:
        n_fl = sum(1 for f in flights if f[2] is not None)
        n_st = sum(1 for r in runs if r[2])
        kinds = sorted({e.kind for e in excluded})
        raise NoStrides(log.path, int(log.rows[0]),
                        f"no strides found (apex, stance, apex): {n_fl} ballistic flight(s), {n_st} "
                        f"contact span(s) by the {source}; excluded: {', '.join(kinds) or 'nothing'}. "
                        f"Is rho0 = {rho0:g} m the leg length, and does the log hold running?",
                        log.row_label)
    return seg


class _Exclusions:
    """The excluded spans of a log, each named by its rows."""

    def __init__(self, log: RunLog):
        self.log = log
        self.spans: list[Exclusion] = []

    def __call__(self, i0: int, i1: int, reason: str, kind: str) -> None:
        """Exclude samples ``i0`` to ``i1 - 1``."""
        t, log = self.log.t, self.log
        i1 = max(i1 - 1, i0)
        self.spans.append(Exclusion(float(t[i0]), float(t[i1]),
                                    f"{reason} ({log.row_label}s {log.rows[i0]}-{log.rows[i1]})", kind))


def _fit_flights(log: RunLog, runs, g: float, excl: _Exclusions) -> tuple[dict, list]:
    """The apex fit of every flight (its edge samples dropped): ``(fits by run index,
    [(a, b, estimate or None, why not)])``; a flight that is not ballistic is excluded."""
    t, y, z = log.t, log.y, log.z
    fits: dict[int, ApexEstimate | None] = {}
    flights = []
    for k, (a, b, on) in enumerate(runs):
        if on:
            continue
        a2 = a + (_EDGE if a > 0 else 0)
        b2 = b - (_EDGE if b < t.size else 0)
        est, why = None, ""
        if b2 - a2 >= 6:
            try:
                est = apex_from_flight(t[a2:b2], y[a2:b2], z[a2:b2], g)
            except FlightFitError as exc:
                why = str(exc)
        else:
            why = f"only {max(b2 - a2, 0)} flight samples"
        fits[k] = est
        flights.append((a, b, est, why))
        if est is None:
            excl(a, b, f"flight not ballistic: {why}", "not_ballistic")
    return fits, flights


def _apex_in_flight(t: np.ndarray, runs, fits: dict, k: int) -> ApexEstimate | None:
    """The fit of flight ``k`` when its apex lies in the flight (to a tolerance), else None."""
    est = fits.get(k)
    if est is None:
        return None
    a, b, _ = runs[k]
    tol = 0.05 * (t[b - 1] - t[a]) + 3 * (t[min(b, t.size - 1)] - t[b - 1] if b < t.size else t[1] - t[0])
    return est if t[a] - tol <= est.t_apex <= t[b - 1] + tol else None


def _quantum(a: np.ndarray) -> float:
    """The smallest non-zero step between samples (the sensor's resolution)."""
    d = np.abs(np.diff(a))
    d = d[d > 1e-12 * max(1.0, float(np.max(np.abs(a))))]
    return float(d.min()) if d.size else 0.0


def _strides(log: RunLog, runs, fits: dict, rho0: float, g: float, fall_height: float,
             excl: _Exclusions) -> list[RunStride]:
    """Every stance between two fitted apexes as a stride; the other stances excluded
    (fall, rest, edge of the log, no apex). Consecutive strides share a ``sequence``."""
    t, z = log.t, log.z
    q_th = _quantum(log.theta)
    var_rho = _quantum(log.rho) ** 2 / 12 if log.rho is not None else 0.0
    strides: list[RunStride] = []
    seq, last_ok = 0, None
    for k, (a, b, on) in enumerate(runs):
        if not on:
            continue
        dur = t[b - 1] - t[a]
        low = float(np.min(z[a:b]))
        if low < fall_height:
            excl(a, b, f"fall: hip down to {low:.3f} m (< {fall_height:.3f} m)", "fall")
            continue
        if dur > MAX_STANCE_TIME:
            excl(a, b, f"standing or resting: contact for {dur:.2f} s (> {MAX_STANCE_TIME:g} s)", "rest")
            continue
        if k == 0 or k == len(runs) - 1:
            excl(a, b, "contact at the edge of the log", "edge")
            continue
        before, after = _apex_in_flight(t, runs, fits, k - 1), _apex_in_flight(t, runs, fits, k + 1)
        if before is None or after is None:
            which = "before" if before is None else "after"
            excl(a, b, f"stance without a fitted apex {which} it", "no_apex")
            continue
        if last_ok is not None and last_ok != k - 2:
            seq += 1
        last_ok = k
        strides.append(_stride(log, runs, k, before, after, rho0, g, q_th, var_rho, seq))
    return strides


def _stride(log: RunLog, runs, k: int, before: ApexEstimate, after: ApexEstimate, rho0: float, g: float,
            q_th: float, var_rho: float, seq: int) -> RunStride:
    """The stride of stance ``k``: touchdown where the flight parabola reaches the leg's
    touchdown height, bottom from the leg lengths, liftoff between the samples."""
    t, z, th = log.t, log.z, log.theta
    a, b, _ = runs[k]
    fa, fb, _ = runs[k - 1]
    n_set = max(min(5, (fb - fa) // 3), 1)
    theta_td = float(np.median(th[fb - n_set:fb]))
    var_th = max(q_th**2 / 12, float(np.var(th[fb - n_set:fb])) / n_set)
    rho_td = float(np.median(log.rho[fb - n_set:fb])) if log.rho is not None else math.nan
    L_td = rho_td if log.rho is not None else rho0
    z_td = L_td * math.cos(theta_td)
    drop = before.X[0] - z_td
    t_td = before.t_apex + math.sqrt(2 * drop / g) if drop > 0 else float(t[a])
    if not (t[a - 1] - 2e-3 <= t_td <= t[a] + 5 * (t[a] - t[a - 1])):
        t_td = 0.5 * (t[a - 1] + t[a])
    t_lo = 0.5 * (t[b - 1] + t[b])
    L = log.rho[a:b] if log.rho is not None else z[a:b] / np.cos(th[a:b])
    t_b, rho_min = _bottom(t[a:b], L)
    st = t[a:b] - t_td
    taus = log.tau[a:b].copy() if log.tau is not None else np.zeros(0)
    return RunStride(
        apex=before, apex_next=after, t_td=float(t_td), t_b=t_b, t_lo=float(t_lo), rho_min=rho_min,
        theta_td=theta_td, theta_lo=float(th[b - 1]), rho_td=rho_td,
        rho_lo=float(log.rho[b - 1]) if log.rho is not None else math.nan,
        t_stance_samples=st, tau_samples=taus, i_td=a, i_lo=b - 1, sequence=seq,
        var_theta_td=var_th, var_rho=var_rho)


def _start_stop(t: np.ndarray, strides: list[RunStride], excl: _Exclusions) -> None:
    """Exclude the log before the first stride's apex and after the last one's."""
    if not strides:
        return
    i_first = int(np.searchsorted(t, strides[0].apex.t_apex))
    if i_first > 0:
        excl(0, i_first, "start: before the first apex of a stride", "start")
    i_last = int(np.searchsorted(t, strides[-1].apex_next.t_apex))
    if i_last < t.size - 1:
        excl(i_last, t.size, "stop: after the last apex of a stride", "stop")


def _covered(e: Exclusion, excluded: list[Exclusion]) -> bool:
    """A start/stop span that a fall or a rest already reports."""
    return e.kind in ("start", "stop") and any(
        o is not e and o.kind not in ("start", "stop")
        and min(o.t_end, e.t_end) - max(o.t_start, e.t_start) >= 0.9 * (e.t_end - e.t_start)
        for o in excluded)

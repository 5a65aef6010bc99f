"""Reference vertical-hop drop-test logs, written apart from ``slipcas.identification``.

Nothing here imports the package's model, simulator or segmentation: the hop is
integrated with ``scipy.integrate.solve_ivp`` (rtol 1e-10, events), the scenario
(held, released, hopping, resting, carried up by hand, held again, ...) is assembled
piecewise, and the log is sampled and written like a real logger would.  Tests use it
as the independent truth for segmentation and identification.

Physics (thesis 4.2, the package's ``liftoff="stopper"`` model, implemented anew):

- flight: ``zdd = -g``;
- touchdown when ``z`` falls through ``rho0``; stance (4.1)
  ``m zdd = k (rho0 - z) - d zd - m g`` while ``z < rho0``;
- liftoff when ``z`` rises back through ``rho0``; there the stopper picks up the leg
  (4.3): momentum shared, ``zd+ = zd- m/(m + m_leg)``;
- a rebound that turns (``zd = 0``) below ``rho0`` never lifts off: the body stays on
  the leg and its oscillation decays (resting on the leg).

Measurement: sample times ``t0 + i/rate`` plus optional Gaussian jitter, optional
dropped-sample gaps, Gaussian noise, quantisation to encoder counts, optional glitches
(a jump of the height for a short time), written as CSV with the chosen units
(s/ms/us, m/mm/counts) and column names.

``make_case(name, seed)`` gives ready cases (:data:`CASES`); :class:`Truth` holds the true
excluded spans (held, lift, rest, glitch), apexes, bottoms, touchdowns and the read
options a user would have to give.
"""
from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

__all__ = ["ROBOT", "Span", "Truth", "Scenario", "CASES", "make_case", "simulate_hops"]

#: Thesis Table 4.2 robot and the leg mass of the package's examples (kg).
ROBOT = dict(k=2350.0, d=6.09, m=2.58, rho0=0.225, m_leg=0.3, g=9.81)

RTOL, ATOL = 1e-10, 1e-12


@dataclass(frozen=True)
class Span:
    """A true part of the log that is not hopping: ``kind`` in held, lift, rest, glitch."""

    t_start: float
    t_end: float
    kind: str


@dataclass
class Truth:
    """What really happened (SI units: s, m)."""

    params: dict
    spans: list  # list[Span], sorted by t_start
    apexes: np.ndarray  # (n, 2) t, h of every apex (release apexes included)
    release_apex: np.ndarray  # bool (n,): apex at a release from the hand (zero speed)
    bottoms: np.ndarray  # (n, 2) t, z of every stance bottom (also the failed last one)
    touchdowns: np.ndarray  # times, s
    liftoffs: np.ndarray  # times, s
    drops: list  # per drop: dict(t_release, h_release, t_rest)
    t: np.ndarray = field(repr=False, default=None)  # sample times written (s)
    z: np.ndarray = field(repr=False, default=None)  # measured heights written (m)
    z_true: np.ndarray = field(repr=False, default=None)  # true heights at t (m)
    read_options: dict = field(default_factory=dict)
    noise: float = 0.0
    resolution: float = 0.0  # m per count
    gaps: tuple = ()  # (t, duration) of dropped samples, s

    def spans_of(self, kind: str) -> list:
        return [s for s in self.spans if s.kind == kind]

    def merged_spans(self, gap: float = 1e-9) -> list:
        """Contiguous non-glitch excluded spans merged: ``[(t_start, t_end, kinds)]``."""
        out = []
        for s in sorted((s for s in self.spans if s.kind != "glitch"), key=lambda s: s.t_start):
            if out and s.t_start <= out[-1][1] + gap:
                a, b, kinds = out[-1]
                out[-1] = (a, max(b, s.t_end), kinds | {s.kind})
            else:
                out.append((s.t_start, s.t_end, {s.kind}))
        return out


# --------------------------------------------------------------------------- physics
def _flight_rhs(t, x, g):
    return [x[1], -g]


def _stance_rhs(t, x, k, d, m, rho0, g):
    return [x[1], (k * (rho0 - x[0]) - d * x[1]) / m - g]


def simulate_hops(t0, z0, v0, t_stop, k, d, m, rho0, m_leg, g, rest_for=math.inf):
    """Hop from ``(z0, v0)`` at ``t0`` until ``t_stop``.

    Returns ``pieces`` (list of ``(t_a, t_b, sol)`` with ``sol(t) -> [z, zd]``), apexes
    ``[(t, h)]``, bottoms, touchdowns, liftoffs and the time the body stopped lifting off
    (``t_rest``: the last touchdown, or None if it still hops at ``t_stop``).
    """
    pieces, apexes, bottoms, tds, los = [], [], [], [], []
    r = m / (m + m_leg)
    t, x = t0, np.array([z0, v0], float)
    in_flight = z0 > rho0 or (z0 == rho0 and v0 > 0)
    if abs(v0) < 1e-15 and in_flight:
        apexes.append((t0, z0))
    t_rest = None
    while t < t_stop - 1e-12:
        if in_flight:
            def touchdown(t, x):
                return x[0] - rho0
            touchdown.terminal, touchdown.direction = True, -1

            def apex(t, x):
                return x[1]
            apex.direction = -1
            sol = solve_ivp(lambda t, x: _flight_rhs(t, x, g), (t, t_stop), x, events=(touchdown, apex),
                            rtol=RTOL, atol=ATOL, dense_output=True, method="DOP853")
            pieces.append((t, sol.t[-1], sol.sol))
            apexes.extend((float(ta), float(za[0])) for ta, za in zip(sol.t_events[1], sol.y_events[1])
                          if ta > t + 1e-9)
            if sol.status != 1:
                break
            t, x = float(sol.t_events[0][0]), sol.y_events[0][0].copy()
            x[0] = rho0
            tds.append(t)
            in_flight = False
        else:
            def liftoff(t, x):
                return x[0] - rho0
            liftoff.terminal, liftoff.direction = True, 1

            def bottom(t, x):
                return x[1]
            bottom.direction = 1

            def turn(t, x):  # rebound turns below rho0: no liftoff
                return x[1]
            turn.terminal, turn.direction = True, -1
            events = (liftoff, bottom, turn) if t_rest is None else (bottom,)
            sol = solve_ivp(lambda t, x: _stance_rhs(t, x, k, d, m, rho0, g), (t, t_stop), x, events=events,
                            rtol=RTOL, atol=ATOL, dense_output=True, method="DOP853",
                            )
            pieces.append((t, sol.t[-1], sol.sol))
            if t_rest is None:
                bottoms.extend((float(tb), float(xb[0])) for tb, xb in zip(sol.t_events[1], sol.y_events[1]))
            if t_rest is None and len(sol.t_events) > 2 and sol.t_events[2].size:
                t_rest = tds[-1]
                t, x = float(sol.t_events[2][0]), sol.y_events[2][0].copy()
                t_stop = min(t_stop, t_rest + rest_for)
                continue
            if sol.status != 1:
                break
            t, x = float(sol.t_events[0][0]), sol.y_events[0][0].copy()
            x[0] = rho0
            los.append(t)
            x[1] *= r  # stopper collision (4.3)
            in_flight = True
    if t_rest is None and tds and (not los or los[-1] < tds[-1]):
        t_rest = tds[-1]
    return pieces, apexes, bottoms, tds, los, t_rest


def _min_jerk(s):
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s**2)


# --------------------------------------------------------------------------- scenario
@dataclass
class Scenario:
    """A drop-test session.

    ``drops`` lists the release heights (m), in order.  The first drop starts after a
    hold of ``hold_first`` s at its height (or, with ``hold_first=0``, it is thrown up
    from 5 cm below its apex like the thesis' experiment); each later one after resting
    ``rest`` s, a hand lift of ``lift`` s (minimum-jerk, blended from the resting
    motion) and a hold of ``hold`` s.  After the last drop the robot rests ``rest_end``
    s.  ``glitches`` are ``(t, duration, jump)`` (s, s, m); ``gaps`` are ``(t, duration)``
    of dropped samples.
    """

    drops: tuple = (0.40,)
    hold_first: float = 0.6
    rest: float = 0.8
    lift: float = 0.8
    hold: float = 0.5
    rest_end: float = 1.0
    hop_time: float = 3.0
    rate: float = 1000.0
    jitter: float = 0.0  # s, standard deviation of the sample-time jitter
    noise: float = 2e-4  # m
    resolution: float = 2.13e-4  # m per count
    glitches: tuple = ()
    gaps: tuple = ()
    tremor: float = 0.0  # m amplitude of an 7 Hz hand tremor while held
    params: dict = field(default_factory=lambda: dict(ROBOT))


def build(sc: Scenario, seed: int = 0):
    """Simulate and sample the scenario; returns :class:`Truth` (with ``t``, ``z``)."""
    rng = np.random.default_rng(seed)
    p = sc.params
    k, d, m, rho0, m_leg, g = (p[n] for n in ("k", "d", "m", "rho0", "m_leg", "g"))
    funcs = []  # (t_a, f(t) -> z): f is used from t_a until the next entry's t_a
    spans, apexes, release, bottoms, tds, los, drops = [], [], [], [], [], [], []
    t = 0.0
    f_rest = t_rest = None
    for i, h in enumerate(sc.drops):
        if i == 0 and sc.hold_first > 0:
            funcs.append((t, _hold(h, t, sc.tremor)))
            spans.append(Span(t, t + sc.hold_first, "held"))
            t += sc.hold_first
            z0, v0 = h, 0.0
        elif i == 0:  # thrown up from 5 cm below the apex, as in the thesis
            z0, v0 = h - 0.05, math.sqrt(2 * g * 0.05)
        else:  # rest, then a hand lift blended out of the resting motion, then a hold
            t_lift0 = t_rest + sc.rest
            spans.append(Span(t_rest, t_lift0, "rest"))
            funcs.append((t_lift0, _lift(f_rest, t_lift0, sc.lift, h)))
            spans.append(Span(t_lift0, t_lift0 + sc.lift, "lift"))
            t = t_lift0 + sc.lift
            funcs.append((t, _hold(h, t, sc.tremor)))
            spans.append(Span(t, t + sc.hold, "held"))
            t += sc.hold
            z0, v0 = h, 0.0
        last = i == len(sc.drops) - 1
        rest_for = (sc.rest_end if last else sc.rest + sc.lift) + 0.01
        t_stop = t + sc.hop_time + rest_for
        pieces, ap, bt, td, lo, t_rest = simulate_hops(t, z0, v0, t_stop, k, d, m, rho0, m_leg, g,
                                                       rest_for)
        if t_rest is None:
            raise RuntimeError(f"drop {i} still hops after {t_stop - t:.1f} s")
        drops.append(dict(t_release=t, h_release=h, t_rest=t_rest, apex_index=len(apexes)))
        apexes.extend(ap)
        release.extend([v0 == 0.0 and j == 0 for j in range(len(ap))])
        bottoms.extend(bt)
        tds.extend(td)
        los.extend(lo)
        for a, _, sol in pieces:
            funcs.append((a, _ode_z(sol)))
        f_rest = _ode_z(pieces[-1][2])
    t_end = t_rest + sc.rest_end
    spans.append(Span(t_rest, t_end, "rest"))

    # sample
    dt = 1.0 / sc.rate
    t0 = rng.uniform(0, dt)
    ts = t0 + np.arange(int((t_end - t0) / dt)) * dt
    if sc.jitter > 0:
        ts = ts + rng.normal(0, sc.jitter, ts.size)
        ts = np.sort(ts)
        ts = ts[(ts >= 0) & (ts <= t_end)]
    keep = np.ones(ts.size, bool)
    for tg, dur in sc.gaps:
        keep &= ~((ts >= tg) & (ts < tg + dur))
    ts = ts[keep]
    z_true = np.empty_like(ts)
    starts = np.array([a for a, _ in funcs])
    idx = np.clip(np.searchsorted(starts, ts, side="right") - 1, 0, len(funcs) - 1)
    for j, (_, f) in enumerate(funcs):
        sel = idx == j
        if sel.any():
            z_true[sel] = f(ts[sel])
    z = z_true + sc.noise * rng.standard_normal(ts.size)
    for tg, dur, jump in sc.glitches:
        z[(ts >= tg) & (ts < tg + dur)] += jump
        spans.append(Span(tg, tg + dur, "glitch"))
    if sc.resolution > 0:
        z = np.round(z / sc.resolution) * sc.resolution
    spans.sort(key=lambda s: s.t_start)
    return Truth(params=dict(p), spans=spans, apexes=np.array(apexes), release_apex=np.array(release),
                 bottoms=np.array(bottoms), touchdowns=np.array(tds), liftoffs=np.array(los),
                 drops=drops, t=ts, z=z, z_true=z_true, noise=sc.noise, resolution=sc.resolution,
                 gaps=tuple(sc.gaps))


def _ode_z(sol):
    return lambda t: np.asarray(sol(t))[0]


def _hold(h, t0, tremor):
    if tremor == 0:
        return lambda t: np.full(np.shape(t), h, dtype=float)
    return lambda t: h + tremor * np.sin(2 * np.pi * 7.0 * (t - t0)) * np.minimum(1, (t - t0) / 0.1)


def _lift(f_from, t0, dur, h):
    def f(t):
        b = _min_jerk((t - t0) / dur)
        return (1 - b) * f_from(t) + b * h
    return f


# --------------------------------------------------------------------------- writing
TIME_SCALE = {"s": 1.0, "ms": 1e3, "us": 1e6}


def write_csv(path, truth: Truth, time_unit="s", height_unit="m", counts_per_m=None,
              height_offset=0.0, time_column="time", height_column="z", brackets=True,
              extra_column=True) -> str:
    """Write ``truth.t, truth.z`` as a logger would; sets ``truth.read_options``."""
    ts = truth.t * TIME_SCALE[time_unit]
    if height_unit == "counts":
        zs = np.round((truth.z - height_offset) * counts_per_m).astype(np.int64)
        zfmt = [str(int(v)) for v in zs]
    else:
        zs = (truth.z - height_offset) * (1e3 if height_unit == "mm" else 1.0)
        zfmt = [f"{v:.7f}" if height_unit == "m" else f"{v:.4f}" for v in zs]
    tfmt = [f"{v:.7f}" if time_unit == "s" else f"{v:.4f}" if time_unit == "ms" else f"{v:.0f}"
            for v in ts]
    hn = f"{height_column} [{height_unit}]" if brackets else height_column
    tn = f"{time_column} [{time_unit}]" if brackets else time_column
    cols = [tn, "motor_current [A]", hn] if extra_column else [tn, hn]
    lines = ["# logger: reference drop rig (tests/hoplog_reference.py)", ",".join(cols)]
    for i, (a, b) in enumerate(zip(tfmt, zfmt)):
        lines.append(f"{a},{0.1 * (i % 7):.1f},{b}" if extra_column else f"{a},{b}")
    Path(path).write_text("\n".join(lines) + "\n")
    opts = {}
    if not brackets:
        opts.update(time_unit=time_unit, height_unit=height_unit)
    if time_column not in ("time", "t", "timestamp"):
        opts["time_column"] = time_column
    if height_column not in ("z", "height"):
        opts["height_column"] = height_column
    if height_unit == "counts":
        opts.update(counts_per_m=counts_per_m)
    if height_offset:
        opts["height_offset"] = height_offset
    truth.read_options = opts
    return str(path)


# --------------------------------------------------------------------------- cases
CASES = ("held_release", "multi_drop", "glitch", "ms_mm", "counts", "jitter_gap", "rest_end",
         "gap_in_stance")


def _scenario(name: str, rng) -> tuple[Scenario, dict]:
    h = float(rng.uniform(0.37, 0.43))
    if name == "held_release":
        return Scenario(drops=(h,), hold_first=float(rng.uniform(0.5, 1.0))), {}
    if name == "multi_drop":
        hs = tuple(float(v) for v in rng.uniform(0.36, 0.44, 3))
        return Scenario(drops=hs, hold_first=0.5, rest=float(rng.uniform(0.6, 1.0)),
                        lift=float(rng.uniform(0.6, 1.0)), hold=float(rng.uniform(0.4, 0.8)),
                        tremor=1e-4), {}
    if name == "glitch":
        return Scenario(drops=(h,), hold_first=0.5), {"glitch": True}
    if name == "ms_mm":
        return Scenario(drops=(h,), hold_first=0.5), dict(time_unit="ms", height_unit="mm")
    if name == "counts":
        return Scenario(drops=(h,), hold_first=0.5, resolution=1 / 5000.0), dict(
            time_unit="us", height_unit="counts", counts_per_m=5000.0, height_offset=0.2,
            time_column="timestamp", height_column="encoder", brackets=False)
    if name == "jitter_gap":
        return Scenario(drops=(h,), hold_first=0.5, rate=500.0, jitter=5e-5), {"gap": True}
    if name == "gap_in_stance":
        return Scenario(drops=(h,), hold_first=0.5, rate=500.0, jitter=5e-5), {"gap_stance": True}
    if name == "rest_end":
        return Scenario(drops=(h,), hold_first=0.0, rest_end=2.5), {}
    raise ValueError(f"unknown case {name!r}; one of {CASES}")


def make_case(name: str, seed: int = 0, directory=None, write: bool = True,
              drops: int | None = None):
    """One reference log: ``(csv_path, truth)`` (or ``((t, z), truth)`` with ``write=False``).

    ``truth.read_options`` are the keyword arguments ``read_hop_log`` needs for the file.
    ``drops`` makes the log hold that many drops (hand lifts between; default 1, and 3
    for ``multi_drop``): one drop gives about 5 strides.
    """
    rng = np.random.default_rng([seed, CASES.index(name) if name in CASES else 99])
    sc, opts = _scenario(name, rng)
    if drops is not None and drops != len(sc.drops):
        if drops < 1:
            raise ValueError(f"drops must be >= 1, got {drops}")
        extra = tuple(float(v) for v in rng.uniform(0.36, 0.44, max(drops - len(sc.drops), 0)))
        sc.drops = (tuple(sc.drops) + extra)[:drops]
    glitch = opts.pop("glitch", False)
    gap = opts.pop("gap", False)
    gap_stance = opts.pop("gap_stance", False)
    if glitch or gap or gap_stance:
        # place it in the hopping part: simulate once to know when the hops are
        probe = build(sc, seed)
        fl = [(a, b) for a, b in zip(probe.liftoffs[:-1], probe.touchdowns[1:]) if b > a]
        if glitch:
            a, b = fl[1]  # second flight
            tg = a + float(rng.uniform(0.2, 0.8)) * (b - a)
            sc.glitches = ((tg, 1e-3, 0.11),)
        if gap:
            a, b = fl[2]
            tg = a + float(rng.uniform(0.1, 0.6)) * (b - a)
            sc.gaps = ((tg, 0.02),)
        if gap_stance:
            a, b = probe.touchdowns[1], probe.liftoffs[1]
            sc.gaps = ((a + float(rng.uniform(0.3, 0.6)) * (b - a), 0.012),)
    truth = build(sc, seed)
    if not write:
        return (truth.t, truth.z), truth
    directory = Path(directory or tempfile.mkdtemp(prefix="hoplog_ref_"))
    directory.mkdir(parents=True, exist_ok=True)
    path = write_csv(directory / f"{name}_{seed}.csv", truth, **opts)
    return path, truth

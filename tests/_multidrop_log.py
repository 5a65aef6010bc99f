"""Multi-drop logs with hand catches and hand lifts, written apart from ``slipcas.identification``.

A lab session as it happens: the hopper is released by hand from rest, hops a given
number of strides, is caught by hand in the flight after its last counted apex, and is
lifted by hand to the next release height.  Nothing here imports the package: the hops
come from ``tests/hoplog_reference.simulate_hops`` (``scipy.integrate.solve_ivp`` with
touchdown / liftoff / apex events, rtol 1e-10) and the hand motion is written in closed
form:

- **catch**: at ``t_c`` on the descent the hand takes the body and decelerates it at a
  constant ``a_catch`` (0.3-0.6 g) until it stops (non-ballistic: the acceleration jumps
  from -g to +a_catch);
- **hold** (``"hold"``): still, with a 7 Hz hand tremor, then a minimum-jerk lift to the
  next release height, a hold with tremor, and the release (a flight from rest);
- **move** (``"move"``): no still part; the body is carried up at once with a
  minimum-jerk lift plus a 1.5 Hz wobble of a centimetre, then held briefly and released;
- **midflight** (``"midflight"``): caught soon after the apex (30 % of the latest catch
  that stops above rho0), so the flight that ends in the hand holds little of its descent;
- **ground** (``"ground"``): not caught in flight but picked up from the leg at the
  bottom of the stance after the last counted apex (minimum-jerk lift from there).

The other catches come at 75-95 % of that latest time: the hand stops the body 8 mm or
more above ``rho0``, so no hand motion is mistaken for a stance.

A stride is apex -> stance -> apex; the release is the first apex of each drop, so a
drop of ``strides`` strides has ``strides + 1`` apexes and ``strides`` stances before
its catch.  Measurement: stamps ``t0 + i/rate`` with optional Gaussian jitter, Gaussian
noise, encoder quantisation.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from hoplog_reference import ROBOT, _min_jerk, _ode_z, simulate_hops

CATCHES = ("hold", "move", "midflight", "ground")


@dataclass
class MultiDropTruth:
    """What happened (SI units).  ``strides``: ``(t_apex, h, t_next, h_next)`` rows of
    every complete stride; ``lifts``: ``(t_catch, t_release, catch kind)`` of every hand
    span between two drops (and after the last); ``t``, ``z``: the samples."""

    params: dict
    strides: np.ndarray
    lifts: list
    apexes: np.ndarray
    releases: list
    t: np.ndarray = field(repr=False, default=None)
    z: np.ndarray = field(repr=False, default=None)
    noise: float = 0.0
    resolution: float = 0.0


def _catch(t_c, z_c, v_c, a_c):
    """Constant deceleration from ``(z_c, v_c < 0)``: ``(f, t_stop, z_stop)``."""
    dur = -v_c / a_c
    z_stop = z_c + v_c * dur + 0.5 * a_c * dur**2

    def f(t):
        s = np.clip(t - t_c, 0.0, dur)
        return z_c + v_c * s + 0.5 * a_c * s**2
    return f, t_c + dur, z_stop


def _still(z0, t0, tremor):
    return lambda t: z0 + tremor * np.sin(2 * np.pi * 7.0 * (t - t0)) * np.minimum(1, (t - t0) / 0.1)


def _lift(z0, z1, t0, dur, wobble=0.0):
    def f(t):
        s = (t - t0) / dur
        return z0 + (z1 - z0) * _min_jerk(s) + wobble * np.sin(np.pi * 3.0 * np.clip(s, 0, 1) * dur)**2
    return f


def _hops(t, h, strides, p):
    """Hops released from rest at ``h`` (m) at ``t`` (s), integrated no further than the
    stance after the last counted apex: ``(pieces, apexes, bottoms, touchdowns)``."""
    span = 0.42 * (strides + 1) + 0.2
    while True:
        pieces, ap, bts, tds, _, _ = simulate_hops(t, h, 0.0, t + span, p["k"], p["d"], p["m"],
                                                   p["rho0"], p["m_leg"], p["g"])
        if min(len(ap), len(tds), len(bts)) >= strides + 1 or span > 6.0:
            break
        span += 0.3
    if min(len(ap), len(tds), len(bts)) < strides + 1:
        raise RuntimeError(f"the drop from {h:.3f} m gives only {len(ap) - 1} apexes")
    return pieces, ap[:strides + 1], bts, tds


def _catch_in_flight(kind, apex, t_touchdown, p, margin, rng):
    """The hand catch after ``apex`` = ``(t, h)``: ``(t_catch, f, t_stop, z_stop)``."""
    g, rho0 = p["g"], p["rho0"]
    t_last, h_last = apex
    a_c = float(rng.uniform(0.3, 0.6)) * g
    # the body stops ``margin`` above rho0: it falls g delay^2/2 (1 + g/a_c) at most
    room = h_last - rho0 - margin
    if room <= 0:
        raise RuntimeError(f"apex {h_last:.4f} m leaves no room for a catch")
    delay_max = math.sqrt(2 * room / (g * (1 + g / a_c)))
    delay = (0.3 if kind == "midflight" else float(rng.uniform(0.75, 0.95))) * delay_max
    t_c = t_last + delay
    if t_c >= t_touchdown:
        raise RuntimeError(f"the catch at {t_c:.3f} s comes after the touchdown")
    f, t_stop, z_stop = _catch(t_c, h_last - 0.5 * g * delay**2, -g * delay, a_c)
    return t_c, f, t_stop, z_stop


def _carry(kind, t_stop, z_stop, h_next, tremor, hold_top, rng, funcs):
    """Hold / lift / hold from the stop of a catch to the release; appends to ``funcs`` and
    returns the release time."""
    if kind == "move":
        dur = float(rng.uniform(0.7, 0.9))
        funcs.append((t_stop, _lift(z_stop, h_next, t_stop, dur, wobble=0.01)))
        t = t_stop + dur
        hold = 0.25 if hold_top is None else hold_top
    else:
        t_hold = float(rng.uniform(0.3, 0.5))
        funcs.append((t_stop, _still(z_stop, t_stop, tremor)))
        dur = float(rng.uniform(0.6, 0.9))
        funcs.append((t_stop + t_hold, _lift(z_stop, h_next, t_stop + t_hold, dur)))
        t = t_stop + t_hold + dur
        hold = float(rng.uniform(0.3, 0.5)) if hold_top is None else hold_top
    funcs.append((t, _still(h_next, t, tremor)))
    return t + hold


def _pickup(t_b, z_b, h_next, tremor, hold_top, rng, funcs):
    """Picked up from the leg at the stance bottom ``(t_b, z_b)``; returns the release time."""
    dur = float(rng.uniform(0.7, 0.9))
    funcs.append((t_b, _lift(z_b, h_next, t_b, dur)))
    t = t_b + dur
    funcs.append((t, _still(h_next, t, tremor)))
    return t + (float(rng.uniform(0.3, 0.5)) if hold_top is None else hold_top)


def _sample(funcs, t_end, rate, jitter, noise, resolution, rng):
    """Stamps and measured heights of the piecewise height ``funcs``: ``(t, z)``."""
    dt = 1.0 / rate
    ts = rng.uniform(0, dt) + np.arange(int(t_end * rate) - 1) * dt
    if jitter > 0:
        ts = np.sort(ts + rng.normal(0, jitter, ts.size))
        ts = ts[(ts >= 0) & (ts <= t_end)]
    z_true = np.empty_like(ts)
    starts = np.array([a for a, _ in funcs])
    idx = np.clip(np.searchsorted(starts, ts, side="right") - 1, 0, len(funcs) - 1)
    for j, (_, f) in enumerate(funcs):
        sel = idx == j
        if sel.any():
            z_true[sel] = f(ts[sel])
    z = z_true + noise * rng.standard_normal(ts.size)
    if resolution > 0:
        z = np.round(z / resolution) * resolution
    return ts, z


def build_multidrop(catches=("hold", "move", "midflight", "hold", "move"), strides=4,
                    heights=None, rate=1000.0, jitter=0.0, noise=2e-4, resolution=2.13e-4,
                    tremor=1e-4, seed=0, params=None, margin=0.008,
                    hold_top=None) -> MultiDropTruth:
    """Simulate and sample one log of ``len(catches)`` drops of ``strides`` strides each.

    ``catches[i]`` is how drop ``i`` ends (one of :data:`CATCHES`).  ``heights`` are the
    release heights (m; default drawn in 0.55-0.62 m); ``margin`` (m) is how far above
    ``rho0`` a catch stops the body at the latest; ``hold_top`` (s) overrides the hold
    before each release.
    """
    for kind in catches:
        if kind not in CATCHES:
            raise ValueError(f"catch {kind!r}: one of {CATCHES}")
    rng = np.random.default_rng(seed)
    p = dict(ROBOT if params is None else params)
    if heights is None:
        heights = rng.uniform(0.55, 0.62, len(catches) + 1)
    heights = [float(h) for h in heights]
    funcs = [(0.0, _still(heights[0], 0.0, tremor))]  # (t_a, f): height from t_a on
    rows, lifts, apexes, releases = [], [], [], []
    t = float(rng.uniform(0.4, 0.6))
    for i, kind in enumerate(catches):
        releases.append((t, heights[i]))
        pieces, ap, bts, tds = _hops(t, heights[i], strides, p)
        apexes.extend(ap)
        rows.extend((ap[j][0], ap[j][1], ap[j + 1][0], ap[j + 1][1]) for j in range(strides))
        if kind == "ground":
            t_c = t_end_hops = bts[strides][0]
        else:
            t_c, f, t_stop, z_stop = _catch_in_flight(kind, ap[-1], tds[strides], p, margin, rng)
            t_end_hops = t_c
        funcs.extend((a, _ode_z(sol)) for a, _, sol in pieces if a < t_end_hops)
        if kind == "ground":
            t = _pickup(*bts[strides], heights[i + 1], tremor, hold_top, rng, funcs)
            t_c = tds[strides]
        else:
            funcs.append((t_c, f))
            t = _carry(kind, t_stop, z_stop, heights[i + 1], tremor, hold_top, rng, funcs)
        lifts.append((t_c, t, kind))
    # the log ends held at the height of a drop that is not made
    ts, z = _sample(funcs, t, rate, jitter, noise, resolution, rng)
    return MultiDropTruth(params=p, strides=np.array(rows), lifts=lifts, apexes=np.array(apexes),
                          releases=releases, t=ts, z=z, noise=noise, resolution=resolution)


def apex_tolerance(truth: MultiDropTruth) -> float:
    """Apex height tolerance, m: two noise levels (quantisation included)."""
    return 2.0 * max(truth.noise, truth.resolution / math.sqrt(12))

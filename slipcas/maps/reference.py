"""An independent reference stride: scipy ``solve_ivp`` in *Cartesian* coordinates.

This module shares no code with the CasADi maps: the stance is written as Newton's law
for the hip relative to the toe (leg force along the leg, hip torque as a force
``tau/rho`` normal to it, gravity), integrated with DOP853 and terminal events, the
torque ramp split at its end. The tests and benchmarks use it as the peer the maps
are checked and timed against; it is also a ready-made plant for users who want a
simulator that is not the map they control with.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from slipcas.errors import (
    ApexBelowTouchdown,
    HipHitsGround,
    NoBottom,
    NoCompression,
    NoLiftoff,
    NoNextApex,
    Overdamped,
    SlipcasError,
    SolverFailed,
)

#: the leg collapsing below this fraction of rho0 counts as the hip reaching the ground
COLLAPSE_FRACTION = 0.05
#: default limits of one reference stride: right-hand-side evaluations and wall time, s
MAX_NFEV = 1_000_000
MAX_SECONDS = 60.0
#: a state or derivative this large squares to overflow in the integrator's error norm
_HUGE = 1e150


@dataclass
class ReferenceStride:
    """Result of :func:`reference_stride` (SI units, stance times from touchdown)."""

    X_next: np.ndarray
    t_td: float
    t_b: float
    t_lo: float
    t_stride: float
    x_b: np.ndarray  # [theta, theta_d, rho, rho_d] at bottom
    x_lo: np.ndarray  # same at liftoff
    E_damp: float  # J dissipated in the damper during stance
    W_hip: float  # J of work done by the hip torque
    nfev: int = 0
    stance: dict = field(default_factory=dict)  # dense t, y, z, ydot, zdot (toe at y = 0)


def _polar(s):
    y, z, yd, zd = s[0], s[1], s[2], s[3]
    rho = math.hypot(y, z)
    theta = math.atan2(y, z)
    rho_d = (y * yd + z * zd) / rho
    theta_d = (z * yd - y * zd) / rho**2
    return np.array([theta, theta_d, rho, rho_d])


def reference_stride(
    model,
    X,
    u,
    p,
    rtol: float = 1e-12,
    atol: float = 1e-12,
    method: str = "DOP853",
    dense: bool = False,
    max_nfev: int = MAX_NFEV,
    max_seconds: float = MAX_SECONDS,
) -> ReferenceStride:
    """One apex-to-apex stride of ``model`` (a :class:`~slipcas.Slip` or
    :class:`~slipcas.TdSlip`), integrated by scipy.

    Raises the :class:`~slipcas.StepError` subclass of a stride that cannot complete:
    the hip reaching the ground (``z = 0``, i.e. the leg angle at +-pi/2) or the leg
    collapsing below 5 % of ``rho0`` is :class:`~slipcas.HipHitsGround`; a leg that
    stops extending (``rho_d`` back to 0) before its force vanishes, or an overdamped
    leg (``d >= 2 sqrt(k m)``) that never lifts off, is :class:`~slipcas.Overdamped`.
    An event function that dips below zero inside one integrator step (a grazing
    liftoff force) is caught at its local minimum and its first root solved there.

    The integration is bounded: more than ``max_nfev`` right-hand-side evaluations or
    ``max_seconds`` s of wall time (stiff or absurd inputs, e.g. k = 1e200 N/m) raise
    :class:`~slipcas.SolverFailed` (status ``SOLVER_FAILED``) with the limit and the
    numbers reached. Non-finite or out-of-range numbers raise ``ValueError`` naming them.
    """
    m, g, rho0 = model.m, model.g, model.rho0
    for name, v, n in (("X", X, 2), ("u", u, 3), ("p", p, 2)):
        if len(v) != n:
            raise ValueError(f"{name} must hold {n} numbers, got {list(v)!r}")
    k, d = float(p[0]), float(p[1])
    if not (math.isfinite(k) and k > 0):
        raise ValueError(f"k must be positive and finite (N/m), got {k!r}")
    if not (math.isfinite(d) and d >= 0):
        raise ValueError(f"d must be non-negative and finite (N s/m), got {d!r}")
    for name, v in (("X", X), ("u", u)):
        if not all(math.isfinite(float(x)) for x in v):
            raise ValueError(f"{name} must be finite numbers, got {list(v)!r}")
    z_a, ydot_a = float(X[0]), float(X[1])
    if not (isinstance(max_nfev, (int, np.integer)) and max_nfev >= 1):
        raise ValueError(f"max_nfev must be a positive integer, got {max_nfev!r}")
    if not (math.isfinite(max_seconds) and max_seconds > 0) and max_seconds != math.inf:
        raise ValueError(f"max_seconds must be positive (s), got {max_seconds!r}")
    budget = _Budget(max_nfev, max_seconds)
    theta_td = float(u[0])
    uf = [float(v) for v in u]
    rho_td = float(model.touchdown_length(uf))
    latch = model.latch_length(uf)  # SLIP's rho_lo; None without a latch
    rho_lo = None if latch is None else float(latch)
    t_end = model.torque_end_time(uf)
    t_f = math.inf if t_end is None else float(t_end)

    drop = z_a - rho_td * math.cos(theta_td)
    if drop <= 0:
        raise ApexBelowTouchdown(values={"z": z_a, "z_td": z_a - drop})
    zdot_td = -math.sqrt(2 * g * drop)
    t_td = math.sqrt(2 * drop / g)
    # hip relative to the toe at touchdown
    s0 = np.array([rho_td * math.sin(theta_td), rho_td * math.cos(theta_td), ydot_a, zdot_td, 0.0, 0.0])
    if _polar(s0)[3] >= 0:
        raise NoCompression(values={"rho_d_td": _polar(s0)[3]})

    def rhs(t, s, torque_on):
        budget.spend()
        y, z, yd, zd = s[0], s[1], s[2], s[3]
        rho = math.sqrt(y * y + z * z)
        rho_d = (y * yd + z * zd) / rho
        theta_d = (z * yd - y * zd) / (rho * rho)
        F = k * (rho0 - rho) - d * rho_d
        tau = float(model.torque(t, uf)) if torque_on else 0.0
        ydd = (F * y / rho + tau * z / rho**2) / m
        zdd = (F * z / rho - tau * y / rho**2) / m - g
        out = [yd, zd, ydd, zdd, d * rho_d * rho_d, tau * theta_d]
        if not all(abs(v) < _HUGE for v in out):  # NaN or overflowing: the step control would shrink forever
            raise _OverBudget(f"range limit (a state or derivative beyond {_HUGE:g}, whose square overflows)")
        return out

    def ev_bottom(t, s, *_):
        return s[0] * s[2] + s[1] * s[3]

    ev_bottom.terminal = True
    ev_bottom.direction = 1

    def ev_force(t, s, *_):
        rho = math.hypot(s[0], s[1])
        return k * (rho0 - rho) - d * (s[0] * s[2] + s[1] * s[3]) / rho

    ev_force.terminal = True
    ev_force.direction = -1

    def ev_length(t, s, *_):
        return math.hypot(s[0], s[1]) - rho_lo

    ev_length.terminal = True
    ev_length.direction = 1

    def ev_ground(t, s, *_):
        return s[1]

    ev_ground.terminal = True
    ev_ground.direction = -1

    def ev_collapse(t, s, *_):
        return math.hypot(s[0], s[1]) - COLLAPSE_FRACTION * rho0

    ev_collapse.terminal = True
    ev_collapse.direction = -1

    def ev_extension_end(t, s, *_):
        return s[0] * s[2] + s[1] * s[3]  # rho*rho_d: the leg stops extending

    ev_extension_end.terminal = True
    ev_extension_end.direction = -1
    falls = [ev_ground, ev_collapse]

    def radial_rate(t, s, on):
        """d(rho*rho_d)/dt = rho_d**2 + rho*rho_dd."""
        a = rhs(t, s, on)
        return s[2] ** 2 + s[3] ** 2 + s[0] * a[2] + s[1] * a[3]

    def force_rate(t, s, on):
        """dF/dt = -k rho_d - d rho_dd."""
        rho = math.hypot(s[0], s[1])
        rho_d = (s[0] * s[2] + s[1] * s[3]) / rho
        rho_dd = (radial_rate(t, s, on) - rho_d**2) / rho
        return -k * rho_d - d * rho_dd

    # a terminal event is found only where its function changes sign between two steps;
    # a dip below zero inside one step is caught at the function's local minimum
    # (its rate rising through zero), and its first root then solved on the dense output
    dip_guards = {ev_force: force_rate, ev_extension_end: radial_rate}
    for ev, rate in dip_guards.items():
        rate.terminal = False
        rate.direction = 1

    t_cap = 50 * math.pi * math.sqrt(m / k)  # many natural periods: no event -> failure
    nfev = 0
    pieces = []

    def run(t0, s, events, t_end):
        """Integrate from t0 until an event or t_end, splitting at the ramp's end."""
        nonlocal nfev
        guards = [(events.index(ev), rate) for ev, rate in dip_guards.items() if ev in events]
        n_term = len(events) + len(falls)
        while True:
            on = t0 < t_f
            stop = min(t_end, t_f) if on else t_end
            sol = solve_ivp(rhs, (t0, stop), s, method=method, rtol=rtol, atol=atol,
                            events=events + falls + [rate for _, rate in guards], args=(on,), dense_output=dense)
            nfev += sol.nfev
            hit = [(te[0], i) for i, te in enumerate(sol.t_events[:n_term]) if len(te)]
            t_hit = min(hit)[0] if hit else math.inf
            # the first local minimum of a guarded event function at or below zero
            dips = [(te, g) for g, (j, _) in enumerate(guards)
                    for te, ye in zip(sol.t_events[n_term + g], sol.y_events[n_term + g])
                    if te < t_hit and events[j](te, ye) <= 0]
            if dips and events[guards[min(dips)[1]][0]](t0, s) > 0:
                te, g = min(dips)
                j = guards[g][0]
                fine = solve_ivp(rhs, (t0, te), s, method=method, rtol=rtol, atol=atol, args=(on,),
                                 dense_output=True)
                t_root = brentq(lambda tt: events[j](tt, fine.sol(tt)), t0, te, xtol=1e-15, rtol=1e-15)
                again = solve_ivp(rhs, (t0, t_root), s, method=method, rtol=rtol, atol=atol,
                                  args=(on,), dense_output=dense)
                nfev += fine.nfev + again.nfev
                if dense:
                    pieces.append(again)
                return t_root, again.y[:, -1], j
            if dense:
                pieces.append(sol)
            if hit:
                te, i = min(hit)
                return te, sol.y_events[i][0], i
            t0, s = sol.t[-1], sol.y[:, -1]
            if t0 >= t_end:
                return t0, s, None

    try:
        return _stance(run, t_cap, s0, ev_bottom, ev_force, ev_length, ev_extension_end, rho_lo, k, d, m,
                       g, model, t_td, pieces, dense, lambda: nfev)
    except _OverBudget as exc:
        raise SolverFailed(f"scipy reference stride stopped at its {exc.which}: stiff or absurd "
                           f"inputs (k = {k:g} N/m, d = {d:g} N s/m)",
                           values={"nfev": budget.nfev, "max_nfev": max_nfev, "seconds": budget.elapsed(),
                                   "max_seconds": max_seconds}) from None


class _OverBudget(SlipcasError):
    """Internal: the integration went past a limit (becomes SolverFailed)."""

    def __init__(self, which: str):
        self.which = which


class _Budget:
    """Counts right-hand-side evaluations and wall time; :meth:`spend` raises
    :class:`_OverBudget` past either limit (the clock is read every 256 evaluations)."""

    def __init__(self, max_nfev: int, max_seconds: float):
        self.max_nfev, self.max_seconds = int(max_nfev), float(max_seconds)
        self.nfev = 0
        self.t0 = time.perf_counter()

    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def spend(self) -> None:
        self.nfev += 1
        if self.nfev > self.max_nfev:
            raise _OverBudget("step limit (max_nfev right-hand-side evaluations)")
        if (self.nfev & 255) == 0 or self.nfev == 1:
            if self.elapsed() > self.max_seconds:
                raise _OverBudget("time limit (max_seconds)")


def _stance(run, t_cap, s0, ev_bottom, ev_force, ev_length, ev_extension_end, rho_lo, k, d, m, g, model,
            t_td, pieces, dense, nfev_now):
    """Bottom, liftoff and the next apex of a stride started at touchdown state ``s0``."""
    t_b, s_b, which = run(0.0, s0, [ev_bottom], t_cap)
    if which is not None and which >= 1:
        raise HipHitsGround(values={"t": t_b, "z": s_b[1], "rho": math.hypot(s_b[0], s_b[1])})
    if which != 0:
        raise NoBottom(values={"t": t_b})
    lo_events = [ev_force] + ([ev_length] if rho_lo is not None else [])
    if rho_lo is not None and math.hypot(s_b[0], s_b[1]) >= rho_lo:
        raise NoLiftoff(values={"rho_b": math.hypot(s_b[0], s_b[1]), "rho_lo": rho_lo})
    t_lo, s_lo, which = run(t_b, s_b, lo_events + [ev_extension_end], t_b + t_cap)
    overdamped = d * d >= 4 * k * m
    if which is not None and which > len(lo_events):
        if overdamped:
            raise Overdamped(values={"t": t_lo, "damping_ratio": d / (2 * math.sqrt(k * m))})
        raise HipHitsGround(values={"t": t_lo, "z": s_lo[1], "rho": math.hypot(s_lo[0], s_lo[1])})
    if which == len(lo_events) or (which is None and overdamped):
        # the leg stopped extending (or creeps overdamped) before its force vanished
        raise Overdamped(values={"t": t_lo, "damping_ratio": d / (2 * math.sqrt(k * m))})
    if which is None:
        raise NoLiftoff(values={"t": t_lo})
    ydot_lo, zdot_lo = s_lo[2], s_lo[3]
    m_leg = float(getattr(model, "m_leg", 0.0))
    if m_leg:
        # stopper collision (4.3), in Cartesian form: plastic along the leg's unit vector e
        # (momentum m v.e = (m + m_leg) v+.e), the velocity across the leg unchanged
        e = s_lo[:2] / math.hypot(s_lo[0], s_lo[1])
        v = np.array([ydot_lo, zdot_lo])
        v_r = float(v @ e)
        v = v - (m_leg / (m + m_leg)) * v_r * e
        ydot_lo, zdot_lo = float(v[0]), float(v[1])
    if zdot_lo <= 0:
        raise NoNextApex(values={"zdot_lo": zdot_lo, "t_lo": float(t_lo), "theta_lo": math.atan2(s_lo[0], s_lo[1])})
    z_next = s_lo[1] + zdot_lo**2 / (2 * g)
    stance = {}
    if dense:
        ts = np.concatenate([np.linspace(pc.t[0], pc.t[-1], 50) for pc in pieces])
        ts = ts[ts <= t_lo]
        ys = np.column_stack([next(pc for pc in pieces if pc.t[0] <= t <= pc.t[-1]).sol(t) for t in ts])
        stance = {"t": ts, "y": ys[0], "z": ys[1], "ydot": ys[2], "zdot": ys[3]}
    return ReferenceStride(
        X_next=np.array([z_next, ydot_lo]),
        t_td=t_td,
        t_b=float(t_b),
        t_lo=float(t_lo),
        t_stride=t_td + float(t_lo) + zdot_lo / g,
        x_b=_polar(s_b),
        x_lo=_polar(s_lo),
        E_damp=float(s_lo[4]),
        W_hip=float(s_lo[5]),
        nfev=nfev_now(),
        stance=stance,
    )


def central_differences(fn, p, rel: float = 1e-5) -> np.ndarray:
    """Jacobian of ``fn(p) -> X_next`` (2,) with respect to ``p`` (2,) by central
    differences with relative steps ``rel * p[j]`` (the thesis' numerical
    differentiation, section 3.1)."""
    p = np.asarray(p, dtype=float)
    J = np.zeros((2, p.size))
    for j in range(p.size):
        h = rel * p[j]
        pp, pm = p.copy(), p.copy()
        pp[j] += h
        pm[j] -= h
        J[:, j] = (np.ravel(np.asarray(fn(pp))) - np.ravel(np.asarray(fn(pm)))) / (2 * h)
    return J


def reference_jacobian(model, X, u, p, rel: float = 1e-5, **kw) -> np.ndarray:
    """``dX_next/dp`` of :func:`reference_stride` by central differences (4 strides)."""
    return central_differences(lambda q: reference_stride(model, X, u, q, **kw).X_next, p, rel)

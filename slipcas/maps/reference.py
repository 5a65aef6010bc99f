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

from slipcas.arguments import check_parameters
from slipcas.errors import (
    ApexBelowTouchdown,
    ArgumentError,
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
    numbers reached. Non-finite or out-of-range numbers raise
    :class:`~slipcas.ArgumentError` (a ``ValueError``) naming them.
    """
    k, d = _check_inputs(X, u, p, max_nfev, max_seconds)
    budget = _Budget(max_nfev, max_seconds)
    dyn = _CartesianStance(model, [float(v) for v in u], k, d, budget)
    t_td, s0 = _touchdown(model, X, dyn)
    integrator = _Integrator(dyn, rtol, atol, method, dense)
    try:
        return _stance(integrator, s0, t_td)
    except _OverBudget as exc:
        raise SolverFailed(f"scipy reference stride stopped at its {exc.which}: stiff or absurd "
                           f"inputs (k = {k:g} N/m, d = {d:g} N s/m)",
                           values={"nfev": budget.nfev, "max_nfev": max_nfev, "seconds": budget.elapsed(),
                                   "max_seconds": max_seconds}) from None


def _check_inputs(X, u, p, max_nfev, max_seconds) -> tuple[float, float]:
    """The stride's sizes, parameters ``(k, d)`` and limits checked; ``(k, d)`` as floats."""
    for name, v, n in (("X", X, 2), ("u", u, 3), ("p", p, 2)):
        if len(v) != n:
            raise ArgumentError(f"{name} must hold {n} numbers, got {list(v)!r}")
    k, d = check_parameters(p[0], p[1])
    for name, v in (("X", X), ("u", u)):
        if not all(math.isfinite(float(x)) for x in v):
            raise ArgumentError(f"{name} must be finite numbers, got {list(v)!r}")
    if not (isinstance(max_nfev, (int, np.integer)) and max_nfev >= 1):
        raise ArgumentError(f"max_nfev must be a positive integer, got {max_nfev!r}")
    if not (math.isfinite(max_seconds) and max_seconds > 0) and max_seconds != math.inf:
        raise ArgumentError(f"max_seconds must be positive (s), got {max_seconds!r}")
    return k, d


def _touchdown(model, X, dyn: "_CartesianStance") -> tuple[float, np.ndarray]:
    """Time of flight to touchdown (s) and the hip state relative to the toe there."""
    z_a, ydot_a = float(X[0]), float(X[1])
    theta_td, rho_td, g = dyn.u[0], dyn.rho_td, dyn.g
    drop = z_a - rho_td * math.cos(theta_td)
    if drop <= 0:
        raise ApexBelowTouchdown(values={"z": z_a, "z_td": z_a - drop})
    zdot_td = -math.sqrt(2 * g * drop)
    t_td = math.sqrt(2 * drop / g)
    s0 = np.array([rho_td * math.sin(theta_td), rho_td * math.cos(theta_td), ydot_a, zdot_td, 0.0, 0.0])
    if _polar(s0)[3] >= 0:
        raise NoCompression(values={"rho_d_td": _polar(s0)[3]})
    return t_td, s0


class _Event:
    """A scipy event function with its ``terminal`` and ``direction`` attributes."""

    def __init__(self, fn, direction: int, terminal: bool = True):
        self.fn, self.direction, self.terminal = fn, direction, terminal

    def __call__(self, t, s, *_):
        return self.fn(t, s, *_)


class _CartesianStance:
    """Newton's law for the hip relative to the toe, and the stance's event functions."""

    def __init__(self, model, uf: list, k: float, d: float, budget: "_Budget"):
        self.model, self.u, self.k, self.d, self.budget = model, uf, k, d, budget
        self.m, self.g, self.rho0 = model.m, model.g, model.rho0
        self.m_leg = float(getattr(model, "m_leg", 0.0))
        self.rho_td = float(model.touchdown_length(uf))
        latch = model.latch_length(uf)  # SLIP's rho_lo; None without a latch
        self.rho_lo = None if latch is None else float(latch)
        t_end = model.torque_end_time(uf)
        self.t_f = math.inf if t_end is None else float(t_end)
        self.t_cap = 50 * math.pi * math.sqrt(self.m / k)  # many natural periods: no event -> failure
        self.bottom = _Event(lambda t, s, *_: s[0] * s[2] + s[1] * s[3], 1)
        self.force = _Event(self._force, -1)
        latch_at = math.nan if self.rho_lo is None else self.rho_lo  # (the event is used only with a latch)
        self.length = _Event(lambda t, s, *_: math.hypot(s[0], s[1]) - latch_at, 1)
        # rho*rho_d: the leg stops extending
        self.extension_end = _Event(lambda t, s, *_: s[0] * s[2] + s[1] * s[3], -1)
        self.falls = [_Event(lambda t, s, *_: s[1], -1),
                      _Event(lambda t, s, *_: math.hypot(s[0], s[1]) - COLLAPSE_FRACTION * self.rho0, -1)]
        # a terminal event is found only where its function changes sign between two steps;
        # a dip below zero inside one step is caught at the function's local minimum
        # (its rate rising through zero), and its first root then solved on the dense output
        self.dip_guards = {self.force: _Event(self._force_rate, 1, terminal=False),
                           self.extension_end: _Event(self._radial_rate, 1, terminal=False)}

    def rhs(self, t, s, torque_on):
        self.budget.spend()
        k, d, m, g = self.k, self.d, self.m, self.g
        y, z, yd, zd = s[0], s[1], s[2], s[3]
        rho = math.sqrt(y * y + z * z)
        rho_d = (y * yd + z * zd) / rho
        theta_d = (z * yd - y * zd) / (rho * rho)
        F = k * (self.rho0 - rho) - d * rho_d
        tau = float(self.model.torque(t, self.u)) if torque_on else 0.0
        ydd = (F * y / rho + tau * z / rho**2) / m
        zdd = (F * z / rho - tau * y / rho**2) / m - g
        out = [yd, zd, ydd, zdd, d * rho_d * rho_d, tau * theta_d]
        if not all(abs(v) < _HUGE for v in out):  # NaN or overflowing: the step control would shrink forever
            raise _OverBudget(f"range limit (a state or derivative beyond {_HUGE:g}, whose square overflows)")
        return out

    def _force(self, t, s, *_):
        rho = math.hypot(s[0], s[1])
        return self.k * (self.rho0 - rho) - self.d * (s[0] * s[2] + s[1] * s[3]) / rho

    def _radial_rate(self, t, s, on):
        """d(rho*rho_d)/dt = rho_d**2 + rho*rho_dd."""
        a = self.rhs(t, s, on)
        return s[2] ** 2 + s[3] ** 2 + s[0] * a[2] + s[1] * a[3]

    def _force_rate(self, t, s, on):
        """dF/dt = -k rho_d - d rho_dd."""
        rho = math.hypot(s[0], s[1])
        rho_d = (s[0] * s[2] + s[1] * s[3]) / rho
        rho_dd = (self._radial_rate(t, s, on) - rho_d**2) / rho
        return -self.k * rho_d - self.d * rho_dd

    @property
    def overdamped(self) -> bool:
        return self.d * self.d >= 4 * self.k * self.m

    def damping_ratio(self) -> float:
        return self.d / (2 * math.sqrt(self.k * self.m))


class _Integrator:
    """solve_ivp over stance segments: split at the torque ramp's end, stopped at the first
    terminal event, with the dip guards of :class:`_CartesianStance`; counts evaluations and
    keeps the dense pieces."""

    def __init__(self, dyn: _CartesianStance, rtol: float, atol: float, method: str, dense: bool):
        self.dyn, self.rtol, self.atol, self.method, self.dense = dyn, rtol, atol, method, dense
        self.nfev = 0
        self.pieces: list = []

    def _solve(self, t0, stop, s, on, events=None, dense=None):
        return solve_ivp(self.dyn.rhs, (t0, stop), s, method=self.method, rtol=self.rtol, atol=self.atol,
                         events=events, args=(on,), dense_output=self.dense if dense is None else dense)

    def run(self, t0, s, events, t_end):
        """Integrate from t0 until an event or t_end, splitting at the ramp's end; returns the
        time, the state and the index of the event in ``events`` (past them: a fall; None:
        no event before ``t_end``)."""
        dyn = self.dyn
        guards = [(events.index(ev), rate) for ev, rate in dyn.dip_guards.items() if ev in events]
        n_term = len(events) + len(dyn.falls)
        while True:
            on = t0 < dyn.t_f
            stop = min(t_end, dyn.t_f) if on else t_end
            sol = self._solve(t0, stop, s, on, events + dyn.falls + [rate for _, rate in guards])
            self.nfev += sol.nfev
            hit = [(te[0], i) for i, te in enumerate(sol.t_events[:n_term]) if len(te)]
            dip = self._first_dip(sol, events, guards, n_term, min(hit)[0] if hit else math.inf, t0, s)
            if dip is not None:
                return self._solve_dip(t0, s, on, events, *dip)
            if self.dense:
                self.pieces.append(sol)
            if hit:
                te, i = min(hit)
                return te, sol.y_events[i][0], i
            t0, s = sol.t[-1], sol.y[:, -1]
            if t0 >= t_end:
                return t0, s, None

    @staticmethod
    def _first_dip(sol, events, guards, n_term, t_hit, t0, s):
        """``(time, event index)`` of the first local minimum of a guarded event function at
        or below zero before ``t_hit``, when the function started above zero; else None."""
        dips = [(te, g) for g, (j, _) in enumerate(guards)
                for te, ye in zip(sol.t_events[n_term + g], sol.y_events[n_term + g])
                if te < t_hit and events[j](te, ye) <= 0]
        if dips and events[guards[min(dips)[1]][0]](t0, s) > 0:
            te, g = min(dips)
            return te, guards[g][0]
        return None

    def _solve_dip(self, t0, s, on, events, te, j):
        """The first root of ``events[j]`` before its dip at ``te``, on the dense output."""
        fine = self._solve(t0, te, s, on, dense=True)
        t_root = brentq(lambda tt: events[j](tt, fine.sol(tt)), t0, te, xtol=1e-15, rtol=1e-15)
        again = self._solve(t0, t_root, s, on)
        self.nfev += fine.nfev + again.nfev
        if self.dense:
            self.pieces.append(again)
        return t_root, again.y[:, -1], j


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


def _stance(run: _Integrator, s0, t_td) -> ReferenceStride:
    """Bottom, liftoff and the next apex of a stride started at touchdown state ``s0``."""
    t_b, s_b = _bottom(run, s0)
    t_lo, s_lo = _liftoff(run, t_b, s_b)
    dyn = run.dyn
    ydot_lo, zdot_lo = _stopper_collision(dyn, s_lo)
    if zdot_lo <= 0:
        raise NoNextApex(values={"zdot_lo": zdot_lo, "t_lo": float(t_lo), "theta_lo": math.atan2(s_lo[0], s_lo[1])})
    z_next = s_lo[1] + zdot_lo**2 / (2 * dyn.g)
    return ReferenceStride(
        X_next=np.array([z_next, ydot_lo]),
        t_td=t_td,
        t_b=float(t_b),
        t_lo=float(t_lo),
        t_stride=t_td + float(t_lo) + zdot_lo / dyn.g,
        x_b=_polar(s_b),
        x_lo=_polar(s_lo),
        E_damp=float(s_lo[4]),
        W_hip=float(s_lo[5]),
        nfev=run.nfev,
        stance=_dense_stance(run.pieces, t_lo) if run.dense else {},
    )


def _bottom(run: _Integrator, s0):
    """Time (s from touchdown) and state of the stance's bottom (``rho_d`` through 0)."""
    t_b, s_b, which = run.run(0.0, s0, [run.dyn.bottom], run.dyn.t_cap)
    if which is not None and which >= 1:
        raise HipHitsGround(values={"t": t_b, "z": s_b[1], "rho": math.hypot(s_b[0], s_b[1])})
    if which != 0:
        raise NoBottom(values={"t": t_b})
    return t_b, s_b


def _liftoff(run: _Integrator, t_b, s_b):
    """Time and state of liftoff (the force falling to 0, or the latch length reached)."""
    dyn = run.dyn
    lo_events = [dyn.force] + ([dyn.length] if dyn.rho_lo is not None else [])
    if dyn.rho_lo is not None and math.hypot(s_b[0], s_b[1]) >= dyn.rho_lo:
        raise NoLiftoff(values={"rho_b": math.hypot(s_b[0], s_b[1]), "rho_lo": dyn.rho_lo})
    t_lo, s_lo, which = run.run(t_b, s_b, lo_events + [dyn.extension_end], t_b + dyn.t_cap)
    if which is not None and which > len(lo_events):
        if dyn.overdamped:
            raise Overdamped(values={"t": t_lo, "damping_ratio": dyn.damping_ratio()})
        raise HipHitsGround(values={"t": t_lo, "z": s_lo[1], "rho": math.hypot(s_lo[0], s_lo[1])})
    if which == len(lo_events) or (which is None and dyn.overdamped):
        # the leg stopped extending (or creeps overdamped) before its force vanished
        raise Overdamped(values={"t": t_lo, "damping_ratio": dyn.damping_ratio()})
    if which is None:
        raise NoLiftoff(values={"t": t_lo})
    return t_lo, s_lo


def _stopper_collision(dyn: _CartesianStance, s_lo) -> tuple[float, float]:
    """The hip velocity after the stopper collision (4.3) in Cartesian form: plastic along
    the leg's unit vector e (momentum ``m v.e = (m + m_leg) v+.e``), the velocity across the
    leg unchanged."""
    ydot_lo, zdot_lo = s_lo[2], s_lo[3]
    if dyn.m_leg:
        m, m_leg = dyn.m, dyn.m_leg
        e = s_lo[:2] / math.hypot(s_lo[0], s_lo[1])
        v = np.array([ydot_lo, zdot_lo])
        v_r = float(v @ e)
        v = v - (m_leg / (m + m_leg)) * v_r * e
        ydot_lo, zdot_lo = float(v[0]), float(v[1])
    return ydot_lo, zdot_lo


def _dense_stance(pieces, t_lo) -> dict:
    """Dense ``t, y, z, ydot, zdot`` of the stance (toe at ``y = 0``) from the solver pieces."""
    ts = np.concatenate([np.linspace(pc.t[0], pc.t[-1], 50) for pc in pieces])
    ts = ts[ts <= t_lo]
    ys = np.column_stack([next(pc for pc in pieces if pc.t[0] <= t <= pc.t[-1]).sol(t) for t in ts])
    return {"t": ts, "y": ys[0], "z": ys[1], "ydot": ys[2], "zdot": ys[3]}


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

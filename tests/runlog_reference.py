"""Reference planar running logs, written apart from ``slipcas`` (no map, model or package
simulator is imported): the truth the running-log reader, gait metrics and
``identify_running`` are tested against.

Physics (the stance equations of the conventions, integrated anew in polar coordinates):

- flight ballistic, ``ydd = 0``, ``zdd = -g``; the leg held at ``rho0`` and swung
  linearly from its liftoff angle to the next touchdown angle over the first half of
  the ascent; touchdown when ``z = rho0 cos(theta_td)`` while descending;
- stance ``rho_dd = rho theta_d**2 - g cos(theta) + (k (rho0 - rho) - d rho_d)/m``,
  ``theta_dd = (g sin(theta) - 2 rho_d theta_d)/rho + tau/(m rho**2)`` with the hip torque
  ``tau0 (1 - t/t_f)`` (``"ramp"``) or ``tau0`` (``"constant"``) for ``t <= t_f``, else 0,
  split at ``t_f``; liftoff when the leg force ``k (rho0 - rho) - d rho_d`` falls to 0
  after bottom.  ``solve_ivp`` (DOP853, rtol 1e-11) with terminal events.

Controls per stride: a linear feedback ``u = u* - K (X - X*)`` around the periodic gait
``X*`` (found here by ``fsolve`` on this file's own stride) with ``K`` a fraction of the
deadbeat gain, plus Gaussian excitation, so the run keeps going and the strides differ.

Measurement: samples at ``rate`` Hz; ``y``, ``z`` with Gaussian noise then quantised to
``quant`` m; ``theta`` quantised to an encoder count; ``tau`` with Gaussian noise; ``rho``
from the leg encoder; ``contact`` the true stance flag.  The log starts in the first
descent after a throw (``start`` s before the first apex) and, with ``fall=True``, ends
with the robot collapsing on its leg after the last stride.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import fsolve

__all__ = ["ROBOT", "RefRun", "stride", "periodic_gait", "make_run", "write_csv"]

#: The thesis robot (Table 4.2 and section 4.3): kg, m, m/s^2, N/m, N s/m.
ROBOT = dict(m=2.58, rho0=0.225, g=9.81, k=2350.0, d=6.09)
RTOL, ATOL = 1e-11, 1e-13


@dataclass
class Seg:
    """True stance of one stride (times absolute, s)."""

    t_td: float
    t_lo: float
    t_b: float
    rho_b: float
    y_toe: float
    sol: list  # solve_ivp pieces with dense output, polar state [theta, thd, rho, rhod]


@dataclass
class RefRun:
    """A reference run: samples and the true events (SI)."""

    t: np.ndarray
    y: np.ndarray
    z: np.ndarray
    theta: np.ndarray
    tau: np.ndarray
    rho: np.ndarray
    contact: np.ndarray
    apex: np.ndarray  # (n+1, 4): t, y, z, ydot of every true apex
    controls: np.ndarray  # (n, 3): theta_td, tau0, t_f
    stances: list  # Seg per stride
    params: dict = field(default_factory=dict)

    @property
    def n_strides(self) -> int:
        return len(self.controls)


def _stance(X, u, prm, profile):
    """Integrate one stance from apex X; returns dict of events and dense pieces."""
    m, rho0, g, k, d = (prm[q] for q in ("m", "rho0", "g", "k", "d"))
    z, yd = X
    th, tau0, t_f = u
    drop = z - rho0 * math.cos(th)
    if drop <= 0:
        raise RuntimeError("apex below touchdown")
    zd = -math.sqrt(2 * g * drop)
    t_td = math.sqrt(2 * drop / g)
    rhod = yd * math.sin(th) + zd * math.cos(th)
    thd = (yd * math.cos(th) - zd * math.sin(th)) / rho0

    def rhs(t, s, on):
        a, ad, r, rd = s
        tau = (tau0 * (1 - t / t_f) if profile == "ramp" else tau0) if on else 0.0
        return [ad, (g * math.sin(a) - 2 * rd * ad) / r + tau / (m * r * r), rd,
                r * ad * ad - g * math.cos(a) + (k * (rho0 - r) - d * rd) / m]

    def ev_bottom(t, s, on):
        return s[3]
    ev_bottom.terminal, ev_bottom.direction = True, 1

    def ev_lo(t, s, on):
        return k * (rho0 - s[2]) - d * s[3]
    ev_lo.terminal, ev_lo.direction = True, -1

    def ev_fall(t, s, on):
        return s[2] * math.cos(s[0]) - 0.02
    ev_fall.terminal, ev_fall.direction = True, -1

    pieces = []
    s0 = np.array([th, thd, rho0, rhod])
    t0, phase, t_b, rho_b = 0.0, 0, None, None
    while True:
        on = t0 < t_f
        t_end = t_f if on else t0 + 2.0
        events = [ev_bottom if phase == 0 else ev_lo, ev_fall]
        sol = solve_ivp(rhs, (t0, t_end), s0, method="DOP853", rtol=RTOL, atol=ATOL, events=events,
                        args=(on,), dense_output=True)
        pieces.append(sol)
        if len(sol.t_events[1]):
            raise RuntimeError("hip hits the ground")
        if len(sol.t_events[0]):
            te, se = sol.t_events[0][0], sol.y_events[0][0]
            if phase == 0:
                t_b, rho_b, phase = te, se[2], 1
                pieces[-1] = solve_ivp(rhs, (t0, te), s0, method="DOP853", rtol=RTOL, atol=ATOL,
                                       args=(on,), dense_output=True)
                t0, s0 = te, se
                continue
            pieces[-1] = solve_ivp(rhs, (t0, te), s0, method="DOP853", rtol=RTOL, atol=ATOL,
                                   args=(on,), dense_output=True)
            s_lo, t_lo = se, te
            break
        if sol.t[-1] >= t0 + 1.9 and not on:
            raise RuntimeError("no liftoff")
        t0, s0 = sol.t[-1], sol.y[:, -1]
    a, ad, r, rd = s_lo
    yd_lo = rd * math.sin(a) + r * ad * math.cos(a)
    zd_lo = rd * math.cos(a) - r * ad * math.sin(a)
    if zd_lo <= 0:
        raise RuntimeError("no next apex")
    z_lo = r * math.cos(a)
    return dict(t_td=t_td, t_b=t_b, t_lo=t_lo, rho_b=rho_b, s_lo=s_lo, y_lo_rel=r * math.sin(a),
                z_lo=z_lo, yd_lo=yd_lo, zd_lo=zd_lo, X_next=np.array([z_lo + zd_lo**2 / (2 * g), yd_lo]),
                t_up=zd_lo / g, pieces=pieces, y_td_rel=rho0 * math.sin(th))


def stride(X, u, prm=None, profile="ramp") -> np.ndarray:
    """The next apex ``[z, ydot]`` of this file's own stride."""
    return _stance(X, u, prm or ROBOT, profile)["X_next"]


@lru_cache(maxsize=32)
def _gait(key, profile, z_goal, v_goal, t_f, frac):
    prm = dict(key)
    Xs = np.array([z_goal, v_goal])

    def F(v):
        try:
            return stride(Xs, [v[0], v[1], t_f], prm, profile) - Xs
        except RuntimeError:
            return np.array([1.0, 1.0])

    v, info, ier, _ = fsolve(F, [-0.35, 2.0], full_output=True, xtol=1e-12)
    if ier != 1 or np.max(np.abs(F(v))) > 1e-9:
        raise RuntimeError(f"no periodic gait at {Xs} for {prm}")
    us = np.array([v[0], v[1], t_f])
    eps = 1e-6
    A = np.column_stack([(stride(Xs + e, us, prm, profile) - stride(Xs - e, us, prm, profile)) / (2 * eps)
                         for e in np.eye(2) * eps])
    B = np.column_stack([(stride(Xs, us + e, prm, profile) - stride(Xs, us - e, prm, profile)) / (2 * eps)
                         for e in np.eye(3)[:2] * eps])
    K = frac * np.linalg.solve(B, A)
    return us, K


def periodic_gait(prm=None, profile="ramp", z_goal=0.27, v_goal=1.4, t_f=0.1, frac=0.6):
    """``(u*, K)``: the touchdown angle and torque of the periodic gait at ``[z_goal, v_goal]``
    and the feedback gain on ``[theta_td, tau0]``."""
    prm = prm or ROBOT
    return _gait(tuple(sorted(prm.items())), profile, z_goal, v_goal, t_f, frac)


def make_run(seed=0, strides=35, prm=None, profile="ramp", rate=1000.0, quant=0.2e-3, noise=0.2e-3,
             angle_counts=16384, tau_noise=0.02, excite=(0.01, 0.25), z_goal=0.27, v_goal=1.4,
             t_f=0.1, start=0.08, fall=False) -> RefRun:
    """A seeded running log of ``strides`` strides (see the module text)."""
    prm = dict(prm or ROBOT)
    rng = np.random.default_rng(seed)
    us, K = periodic_gait(prm, profile, z_goal, v_goal, t_f)
    g, rho0 = prm["g"], prm["rho0"]
    Xs = np.array([z_goal, v_goal])
    X = Xs + rng.normal(0, [0.003, 0.03])
    t_a, y_a = start, 0.0
    apex = [(t_a, y_a, X[0], X[1])]
    controls, stances = [], []
    for _ in range(strides):
        du = -K @ (X - Xs) + rng.normal(0, excite)
        u = np.array([us[0] + du[0], us[1] + du[1], t_f])
        r = _stance(X, u, prm, profile)
        t_td = t_a + r["t_td"]
        y_toe = y_a + X[1] * r["t_td"] - r["y_td_rel"]
        stances.append(Seg(t_td=t_td, t_lo=t_td + r["t_lo"], t_b=t_td + r["t_b"], rho_b=r["rho_b"],
                           y_toe=y_toe, sol=r["pieces"]))
        controls.append(u)
        t_lo = t_td + r["t_lo"]
        y_lo = y_toe + r["y_lo_rel"]
        t_a = t_lo + r["t_up"]
        y_a = y_lo + r["yd_lo"] * r["t_up"]
        X = r["X_next"]
        apex.append((t_a, y_a, X[0], X[1]))
    apex = np.array(apex)
    controls = np.array(controls)
    t_end = apex[-1, 0] + (0.35 if fall else 0.05)
    t = np.arange(0.0, t_end, 1.0 / rate)
    n = t.size
    y, z, th, rho, tau = (np.empty(n) for _ in range(5))
    contact = np.zeros(n)
    ta, ya, za, va = apex[:, 0], apex[:, 1], apex[:, 2], apex[:, 3]
    # which stride interval (apex j .. apex j+1) each sample is in
    j = np.clip(np.searchsorted(ta, t, side="right") - 1, -1, len(stances))
    for i, ti in enumerate(t):
        jj = j[i]
        if jj < 0:  # before the first apex: ascending after the throw
            dt = ti - ta[0]
            y[i], z[i] = ya[0] + va[0] * dt, za[0] - g * dt * dt / 2
            th[i], rho[i], tau[i] = controls[0][0], rho0, 0.0
            continue
        if jj >= len(stances):  # after the last apex
            dt = ti - ta[-1]
            zz = za[-1] - g * dt * dt / 2
            th_last = controls[-1][0]
            if fall and zz < rho0 * math.cos(th_last):  # collapses on its leg to the ground
                t_c = ta[-1] + math.sqrt(2 * (za[-1] - rho0 * math.cos(th_last)) / g)
                frac = min((ti - t_c) / 0.15, 1.0)
                z_c = rho0 * math.cos(th_last)
                z[i] = z_c + (0.04 - z_c) * frac
                y[i] = ya[-1] + va[-1] * (t_c - ta[-1]) + 0.3 * va[-1] * (ti - t_c) * (1 - frac / 2)
                th[i], rho[i], tau[i], contact[i] = th_last, z[i] / math.cos(th_last), 0.0, 1.0
            else:
                y[i], z[i] = ya[-1] + va[-1] * dt, zz
                th[i], rho[i], tau[i] = th_last, rho0, 0.0
            continue
        sg, u = stances[jj], controls[jj]
        if ti < sg.t_td:  # descent of stride jj
            dt = ti - ta[jj]
            y[i], z[i] = ya[jj] + va[jj] * dt, za[jj] - g * dt * dt / 2
            th[i], rho[i], tau[i] = u[0], rho0, 0.0
            if jj > 0:  # the swing that started at the previous liftoff may still be going
                prev = stances[jj - 1]
                s_lo = prev.sol[-1].y[:, -1]
                t_sw = prev.t_lo + (ta[jj] - prev.t_lo) / 2
                if ti < t_sw:
                    f = (ti - prev.t_lo) / (t_sw - prev.t_lo)
                    th[i] = s_lo[0] + (u[0] - s_lo[0]) * f
        elif ti <= sg.t_lo:  # stance
            ts = ti - sg.t_td
            pc = next(p for p in sg.sol if p.t[0] - 1e-15 <= ts <= p.t[-1] + 1e-15)
            a, _, r, _ = pc.sol(ts)
            y[i], z[i] = sg.y_toe + r * math.sin(a), r * math.cos(a)
            th[i], rho[i], contact[i] = a, r, 1.0
            on = ts <= u[2]
            tau[i] = (u[1] * (1 - ts / u[2]) if profile == "ramp" else u[1]) if on else 0.0
        else:  # ascent to apex jj+1
            dt = ti - ta[jj + 1]
            y[i], z[i] = ya[jj + 1] + va[jj + 1] * dt, za[jj + 1] - g * dt * dt / 2
            s_lo = sg.sol[-1].y[:, -1]
            nxt = controls[jj + 1][0] if jj + 1 < len(controls) else controls[-1][0]
            t_sw = sg.t_lo + (ta[jj + 1] - sg.t_lo) / 2
            f = min((ti - sg.t_lo) / (t_sw - sg.t_lo), 1.0)
            th[i], rho[i], tau[i] = s_lo[0] + (nxt - s_lo[0]) * f, rho0, 0.0
    q = quant
    ym = np.round((y + rng.normal(0, noise, n)) / q) * q if q else y + rng.normal(0, noise, n)
    zm = np.round((z + rng.normal(0, noise, n)) / q) * q if q else z + rng.normal(0, noise, n)
    qa = 2 * math.pi / angle_counts
    thm = np.round(th / qa) * qa
    rhom = np.round(rho / q) * q if q else rho.copy()
    taum = tau + rng.normal(0, tau_noise, n) * (tau != 0)
    params = dict(prm, profile=profile, seed=seed, rate=rate, quant=quant, noise=noise,
                  u_star=us.tolist(), fall=fall)
    return RefRun(t=t, y=ym, z=zm, theta=thm, tau=taum, rho=rhom, contact=contact, apex=apex,
                  controls=controls, stances=stances, params=params)


def write_csv(run: RefRun, path, time_unit="s", length_unit="m", angle_unit="rad",
              columns=("time", "y", "z", "theta", "tau", "rho", "contact")) -> Path:
    """Write ``run`` as a CSV with the units in the header brackets."""
    ts = {"s": 1.0, "ms": 1e3, "us": 1e6}[time_unit]
    ls = {"m": 1.0, "mm": 1e3}[length_unit]
    an = {"rad": 1.0, "deg": 180 / math.pi}[angle_unit]
    data = {"time": (run.t * ts, f"time [{time_unit}]"), "y": (run.y * ls, f"y [{length_unit}]"),
            "z": (run.z * ls, f"z [{length_unit}]"), "theta": (run.theta * an, f"theta [{angle_unit}]"),
            "tau": (run.tau, "tau [N m]"), "rho": (run.rho * ls, f"rho [{length_unit}]"),
            "contact": (run.contact, "contact")}
    cols = [data[c] for c in columns]
    path = Path(path)
    with open(path, "w") as fh:
        fh.write(f"# generator: tests/runlog_reference.py seed {run.params['seed']}\n")
        fh.write(",".join(h for _, h in cols) + "\n")
        arr = np.column_stack([v for v, _ in cols])
        np.savetxt(fh, arr, delimiter=",", fmt="%.9g")
    return path

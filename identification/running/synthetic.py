"""Synthetic running logs from the package's own simulation (exact map and its dense stride).

Each stride is simulated with :meth:`~slipcas.models.base.HopperModel.trajectory` (the exact
map's events and its dense RK8 stance); the flights are ballistic in closed form.  The
log samples the hip at ``rate`` Hz with Gaussian noise and ``quant`` m encoder
quantisation (the thesis' planarizer: about 0.2 mm per count at 1 kHz), the leg angle
with an encoder of ``angle_counts`` counts per turn, the stance hip torque with Gaussian
noise, the leg length and a contact flag.  In flight the leg swings linearly from its
liftoff angle to the next touchdown angle over the first half of the ascent.

Controls: a fixed control ``u`` (open loop: the run goes on until a stride fails, then
the robot falls), or by default a linear feedback around the model's periodic gait at
``X_goal`` (``u = u* - K (X - X*)``, ``K`` a fraction of the deadbeat gain of the exact
map's AD Jacobians) with Gaussian excitation, so the strides differ.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import casadi as ca
import numpy as np
from scipy.interpolate import CubicHermiteSpline
from scipy.optimize import fsolve

from slipcas.arguments import ArrayLike
from slipcas.atomic import replacing
from slipcas.errors import StepError
from slipcas.models.base import HopperModel
from slipcas.models.tdslip import TdSlip

from .log_io import RunLog

__all__ = ["SyntheticRunLog", "synthesize_run_log", "periodic_gait", "write_run_csv", "thesis_open_loop",
           "write_example_run_logs", "EXAMPLE_RUNS", "EXAMPLE_RUN_TRUTH"]


@dataclass
class SyntheticRunLog:
    """A simulated running log and its truth (SI units).

    Attributes
    ----------
    t, y, z, theta, tau, rho, contact : numpy.ndarray
        The logged samples.
    apex : numpy.ndarray
        ``(n + 1, 4)`` true apexes ``t, y, z, ydot``.
    events : numpy.ndarray
        ``(n, 4)`` true touchdown, bottom, liftoff times (s) and shortest leg length (m).
    controls : numpy.ndarray
        ``(n, 3)`` controls of each stride.
    failure : str or None
        Why the run ended early (open loop: the stride that failed), else None.
    params : dict
        The arguments.
    path : str or None
        The CSV written.
    """

    t: np.ndarray
    y: np.ndarray
    z: np.ndarray
    theta: np.ndarray
    tau: np.ndarray
    rho: np.ndarray
    contact: np.ndarray
    apex: np.ndarray
    events: np.ndarray
    controls: np.ndarray
    failure: str | None = None
    params: dict = field(default_factory=dict)
    path: str | None = None

    @property
    def run_log(self) -> RunLog:
        """The samples as a :class:`RunLog`."""
        return RunLog.from_arrays(self.t, self.y, self.z, self.theta, tau=self.tau, rho=self.rho,
                                  contact=self.contact, name=self.path or "<synthetic run>")


def periodic_gait(model, p, X_goal, t_f: float = 0.1, frac: float = 0.6,
                  guess: Sequence[float] = (-0.35, 2.0)) -> tuple[np.ndarray, np.ndarray]:
    """``(u*, K)``: touchdown angle and ``tau0`` of the periodic gait through ``X_goal``
    (exact map, third control ``t_f`` fixed) and the feedback gain ``frac B^-1 A`` on
    the first two controls (``A``, ``B``: the map's AD Jacobians)."""
    f = model.exact_map()
    Xg = np.asarray(X_goal, float)
    p = np.asarray(p, float)

    def F(v):
        out = f(Xg, [v[0], v[1], t_f], p)
        return (np.asarray(out[0]).ravel() - Xg) if float(out[-2]) > 0.5 else np.ones(2)

    v, _, ier, _ = fsolve(F, list(guess), full_output=True, xtol=1e-12)
    if ier != 1 or np.max(np.abs(F(v))) > 1e-9:
        raise ValueError(f"no periodic gait of {model!r} through X_goal = {Xg.tolist()} with t_f = {t_f} s")
    us = np.array([v[0], v[1], t_f])
    X, u = ca.MX.sym("X", 2), ca.MX.sym("u", 3)
    Xn = f(X=X, u=u, p=p)["X_next"]
    jac = ca.Function("gait_jac", [X, u], [ca.jacobian(Xn, X), ca.jacobian(Xn, u)])
    A, B = (np.asarray(m) for m in jac(Xg, us))
    return us, frac * np.linalg.solve(B[:, :2], A)


def thesis_open_loop(model=None):
    """The thesis' open-loop run (section 4.3): the robot (``TdSlip(m=2.58, rho0=0.225,
    torque_profile="constant")``, k = 2350 N/m, d = 6.09 N s/m), touchdown angle -25 deg
    and a constant hip torque of 7 N m through the stance.  Returns ``(model, p, u)``."""
    model = model or TdSlip(m=2.58, rho0=0.225, torque_profile="constant")
    return model, np.array([2350.0, 6.09]), np.array([-25 * math.pi / 180, 7.0, 10.0])


def synthesize_run_log(
    model: HopperModel,
    p: ArrayLike,
    *,
    strides: int = 35,
    X0: Sequence[float] | None = None,
    X_goal: Sequence[float] = (0.27, 1.4),
    u: Sequence[float] | None = None,
    t_f: float = 0.1,
    excite: Sequence[float] = (0.01, 0.25),
    rate: float = 1000.0,
    noise: float = 0.2e-3,
    quant: float = 0.2e-3,
    angle_counts: int = 16384,
    tau_noise: float = 0.02,
    start: float = 0.08,
    seed: int = 0,
    path: str | Path | None = None,
) -> SyntheticRunLog:
    """Simulate a running log (see the module text).

    Parameters
    ----------
    model : HopperModel
        A model with controls ``[theta_td, tau0, t_f]`` (TD-SLIP).
    p : (k, d)
        True spring (N/m) and damping (N s/m).
    strides : int
        Strides to simulate (an open-loop run may end earlier with a fall).
    X0 : (z, ydot), optional
        First apex (m, m/s); default ``X_goal`` plus a small seeded offset.
    X_goal : (z, ydot)
        The periodic gait the feedback holds (m, m/s).
    u : (3,), optional
        A fixed (open-loop) control instead of the feedback.
    t_f : float
        Torque duration of the feedback's controls, s.
    excite : (sd_theta, sd_tau0)
        Excitation added to the feedback's controls (rad, N m).
    rate, noise, quant, angle_counts, tau_noise :
        Sample rate (Hz), position noise (m), position quantisation (m), leg-angle
        encoder counts per turn, torque noise (N m).
    start : float
        Time of the first apex after the log starts, s.
    seed : int
    path : str or pathlib.Path, optional
        Also write the CSV (:func:`write_run_csv`).
    """
    rng = np.random.default_rng(seed)
    p = np.asarray(p, float)
    Xg = np.asarray(X_goal, float)
    X = np.asarray(X0, float) if X0 is not None else None
    run = _run_strides(model, p, rng, strides, X, Xg, u, t_f, excite, start)
    t, y, z, th, rho, tau, contact = _sample_run(model, run, u, rate)
    n = t.size
    q = quant
    ym = y + rng.normal(0, noise, n)
    zm = z + rng.normal(0, noise, n)
    if q:
        ym, zm, rho = (np.round(a / q) * q for a in (ym, zm, rho))
    qa = 2 * math.pi / angle_counts
    thm = np.round(th / qa) * qa
    taum = tau + rng.normal(0, tau_noise, n) * (tau != 0)
    params = dict(model=repr(model), p=p.tolist(), strides=strides, X_goal=list(Xg),
                  u=None if u is None else list(map(float, u)), t_f=t_f, excite=list(excite), rate=rate,
                  noise=noise, quant=quant, angle_counts=angle_counts, tau_noise=tau_noise, seed=seed)
    out = SyntheticRunLog(t=t, y=ym, z=zm, theta=thm, tau=taum, rho=rho, contact=contact, apex=run.apex,
                          events=np.array(run.events).reshape(-1, 4),
                          controls=np.array(run.controls).reshape(-1, 3), failure=run.failure, params=params)
    if path is not None:
        write_run_csv(out, path)
    return out


@dataclass
class _Run:
    """The simulated strides: true apexes ``(t, y, z, ydot)``, events, controls, one
    piece per stance (its splines and times) and why the run ended early (or None)."""

    apex: np.ndarray
    events: list
    controls: list
    pieces: list
    failure: str | None


def _run_strides(model, p, rng, strides, X, Xg, u, t_f, excite, start) -> _Run:
    """Simulate the strides (feedback around the periodic gait plus excitation, or the
    fixed control ``u``) until ``strides`` or a fall."""
    g = model.g
    if u is None:
        us, K = periodic_gait(model, p, Xg, t_f)
    X = X if X is not None else Xg + rng.normal(0, [0.003, 0.03])
    t_a, y_a = start, 0.0
    apex, events, controls, pieces = [(t_a, y_a, X[0], X[1])], [], [], []
    failure = None
    for _ in range(strides):
        if u is None:
            du = -K @ (X - Xg) + rng.normal(0, excite)
            uu = np.array([us[0] + du[0], us[1] + du[1], t_f])
        else:
            uu = np.asarray(u, float)
        try:
            tr = model.trajectory(X, uu, p, samples=80)
        except StepError as exc:
            failure = str(exc)
            break
        st = tr["phase"] == "stance"
        ts = tr["t"][st]
        spl = [CubicHermiteSpline(ts, tr[c][st], tr[c + "dot"][st]) for c in ("y", "z")]
        y_toe = y_a + tr["y_toe"]
        pieces.append(dict(t_a=t_a, y_a=y_a, X=X.copy(), u=uu, t_td=t_a + tr["t_td"], t_lo=t_a + tr["t_lo"],
                           spl=spl, y_toe=y_toe, y0=y_a))
        zz = tr["z"][st]
        yy = tr["y"][st]
        L = np.hypot(yy - tr["y_toe"], zz)
        events.append((t_a + tr["t_td"], t_a + tr["t_b"], t_a + tr["t_lo"], float(np.min(L))))
        controls.append(uu)
        Xn = tr["X_next"]
        # apex y: from the liftoff state, ballistic
        y_lo = float(spl[0](ts[-1]))
        zd_lo = float(tr["zdot"][st][-1])
        t_a_next = t_a + tr["t_lo"] + zd_lo / g
        y_a = y_a + y_lo + Xn[1] * zd_lo / g
        t_a = t_a_next
        X = np.asarray(Xn, float)
        apex.append((t_a, y_a, X[0], X[1]))
    return _Run(np.array(apex), events, controls, pieces, failure)


def _sample_run(model, run: _Run, u, rate: float) -> tuple[np.ndarray, ...]:
    """The true ``t, y, z, theta, rho, tau, contact`` sampled at ``rate`` Hz: flights
    ballistic, the swing interpolated, stances from their splines, a fall collapsing."""
    apex, pieces, controls = run.apex, run.pieces, run.controls
    fall = run.failure is not None
    t = np.arange(0.0, apex[-1, 0] + (0.4 if fall else 0.05), 1.0 / rate)
    n = t.size
    y, z, th, rho, tau, contact = (np.zeros(n) for _ in range(6))
    ta = apex[:, 0]
    j = np.searchsorted(ta, t, side="right") - 1
    th_next = [c[0] for c in controls] + [controls[-1][0] if controls else (u[0] if u is not None else -0.3)]
    if fall and u is not None:
        th_next[-1] = float(u[0])
    out = (y, z, th, rho, tau, contact)
    for i, ti in enumerate(t):
        jj = int(j[i])
        if jj < 0 or jj >= len(pieces) or ti < pieces[jj]["t_td"]:  # descent from apex max(jj, 0)
            _descent_sample(model, out, i, ti, jj, apex, pieces, th_next, fall)
        elif ti <= pieces[jj]["t_lo"]:  # stance
            _stance_sample(model, out, i, ti, pieces[jj])
        else:  # ascent to apex jj + 1
            pc = pieces[jj]
            dt = ti - ta[jj + 1]
            y[i], z[i] = apex[jj + 1, 1] + apex[jj + 1, 3] * dt, apex[jj + 1, 2] - model.g * dt * dt / 2
            t_sw = pc["t_lo"] + (ta[jj + 1] - pc["t_lo"]) / 2
            f = min((ti - pc["t_lo"]) / (t_sw - pc["t_lo"]), 1.0)
            th_lo = pc.get("theta_lo", pc["u"][0])
            th[i], rho[i] = th_lo + (th_next[jj + 1] - th_lo) * f, model.rho0
    return (t, *out)


def _descent_sample(model, out, i, ti, jj, apex, pieces, th_next, fall) -> None:
    """Sample ``i`` in the flight down from apex ``max(jj, 0)`` (the leg swinging forward
    after the previous liftoff; after a failed stride the robot collapsing on its leg)."""
    y, z, th, rho, _tau, contact = out
    g, rho0 = model.g, model.rho0
    ta = apex[:, 0]
    k_ap = max(jj, 0)
    dt = ti - ta[k_ap]
    y[i], z[i] = apex[k_ap, 1] + apex[k_ap, 3] * dt, apex[k_ap, 2] - g * dt * dt / 2
    th[i], rho[i] = th_next[min(k_ap, len(th_next) - 1)], rho0
    if k_ap > 0 and k_ap - 1 < len(pieces):  # swing after the previous liftoff
        pc = pieces[k_ap - 1]
        t_sw = pc["t_lo"] + (ta[k_ap] - pc["t_lo"]) / 2
        if ti < t_sw:
            th[i] = pc["theta_lo"] + (th[i] - pc["theta_lo"]) * (ti - pc["t_lo"]) / (t_sw - pc["t_lo"])
    if fall and jj >= len(pieces):
        zc = min(rho0 * math.cos(th[i]), apex[-1, 2])
        if z[i] < zc or (apex[-1, 2] <= rho0 * math.cos(th[i]) and ti > ta[-1]):
            # the failed stride: the robot collapses on its leg from touchdown
            t_c = ta[-1] + math.sqrt(max(2 * (apex[-1, 2] - zc) / g, 0.0))
            frac = min((ti - t_c) / 0.15, 1.0)
            z[i] = zc + (0.04 - zc) * frac
            y[i] = apex[-1, 1] + apex[-1, 3] * (t_c - ta[-1]) + 0.3 * apex[-1, 3] * (ti - t_c)
            rho[i], contact[i] = z[i] / math.cos(th[i]), 1.0


def _stance_sample(model, out, i, ti, pc: dict) -> None:
    """Sample ``i`` in the stance ``pc``: body from the splines, leg from toe to hip, the
    hip torque; records the leg angle at liftoff in ``pc``."""
    y, z, th, rho, tau, contact = out
    tl = ti - pc["t_a"]
    yy, zz = float(pc["spl"][0](tl)), float(pc["spl"][1](tl))
    dy = yy - (pc["y_toe"] - pc["y0"])
    y[i], z[i] = pc["y0"] + yy, zz
    th[i], rho[i], contact[i] = math.atan2(dy, zz), math.hypot(dy, zz), 1.0
    tau[i] = float(model.torque_samples(np.array([ti - pc["t_td"]]), pc["u"])[0])
    pc["theta_lo"] = th[i]


def write_run_csv(log: SyntheticRunLog, path: str | Path, meta: dict | None = None) -> str:
    """Write ``log`` as CSV (``time [s],y [m],z [m],theta [rad],tau [N m],rho [m],contact``)
    with ``# key: value`` metadata lines; atomically.  Returns the path."""
    path = Path(path)
    head = {"generator": "slipcas.identification.running.synthetic.synthesize_run_log"}
    head.update({k: v for k, v in log.params.items() if k in ("model", "p", "u", "seed", "rate", "quant", "noise")})
    head.update(meta or {})
    lines = [f"# {k}: {v}" for k, v in head.items()]
    lines.append("time [s],y [m],z [m],theta [rad],tau [N m],rho [m],contact")
    arr = np.column_stack([log.t, log.y, log.z, log.theta, log.tau, log.rho, log.contact])
    td = max(0, math.ceil(math.log10(float(log.params.get("rate", 1000.0))) - 1e-9))
    body = "\n".join(f"{r[0]:.{td}f},{r[1]:.4f},{r[2]:.4f},{r[3]:.5f},{r[4]:.3f},{r[5]:.4f},{int(r[6])}"
                     for r in arr)
    with replacing(path) as tmp:
        Path(tmp).write_text("\n".join(lines) + "\n" + body + "\n")
    log.path = str(path)
    return str(path)


#: The shipped example running logs: file name -> (kind, how it was made).
EXAMPLE_RUNS: dict[str, tuple[str, dict[str, Any]]] = {
    "run_tdslip_feedback_0.csv": ("identify", dict(seed=1)),
    "run_tdslip_feedback_1.csv": ("identify", dict(seed=2)),
    "run_thesis_open_loop.csv": ("open-loop", dict(seed=3)),
}
#: Truth of the example runs (the thesis robot, Table 4.2): N/m, N s/m, kg, m.
EXAMPLE_RUN_TRUTH = {"k": 2350.0, "d": 6.09, "m": 2.58, "rho0": 0.225}


def write_example_run_logs(directory: str | Path, strides: int = 18) -> list[str]:
    """(Re)generate the shipped example running logs into ``directory``: two feedback runs
    of the thesis robot (TD-SLIP, torque ramp, ``strides`` strides each, for
    :func:`~slipcas.identification.identify_running`) and the thesis' open-loop run (-25
    deg, constant 7 N m, from the apex ``[0.27 m, 1.41 m/s]`` until it falls)."""
    tr = EXAMPLE_RUN_TRUTH
    out = []
    for name, (kind, opt) in EXAMPLE_RUNS.items():
        path = Path(directory) / name
        if kind == "identify":
            model = TdSlip(m=tr["m"], rho0=tr["rho0"])
            synthesize_run_log(model, [tr["k"], tr["d"]], strides=strides, path=path, **opt)
        else:
            model, p, u = thesis_open_loop()
            synthesize_run_log(model, p, u=u, X0=[0.27, 1.41], strides=50, path=path, **opt)
        out.append(str(path))
    return out

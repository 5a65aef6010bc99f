"""Dense samples of one exact stride (apex -> touchdown -> bottom -> liftoff -> apex)."""
from __future__ import annotations

import casadi as ca
import numpy as np

from slipcas.maps.exact import segment_nodes, segment_times

#: RK8 steps of the dense stance sampler per segment (per torque sub-interval)
DENSE_STEPS = 60


def _dense_stance(model) -> ca.Function:
    x0 = ca.SX.sym("x0", 6)
    t0 = ca.SX.sym("t0")
    T = ca.SX.sym("T")
    u = ca.SX.sym("u", 3)
    p = ca.SX.sym("p", 2)
    nodes = segment_nodes(model, x0, t0, T, u, p, DENSE_STEPS)
    times = segment_times(model, t0, T, u, DENSE_STEPS)
    return ca.Function(
        "dense_stance", [x0, t0, T, u, p], [ca.hcat(nodes), ca.hcat(times)],
        ["x0", "t0", "T", "u", "p"], ["nodes", "t"],
    )


def stride_trajectory(model, X, u, p, samples: int = 200) -> dict:
    """See :meth:`slipcas.models.base.HopperModel.trajectory`."""
    ev = model.evaluate(X, u, p)
    dense = model.cached_function(("dense_stance", DENSE_STEPS), lambda: _dense_stance(model))
    g = model.g
    z0, ydot0 = float(X[0]), float(X[1])
    t_td, t_b, t_lo = ev.t_td, ev.t_b, ev.t_lo
    # descent: apex at y = 0
    n_fl = max(samples // 4, 2)
    t1 = np.linspace(0.0, t_td, n_fl)
    parts = [dict(t=t1, y=ydot0 * t1, z=z0 - g * t1**2 / 2, ydot=np.full_like(t1, ydot0), zdot=-g * t1)]
    theta_td = float(u[0])
    rho_td = float(ev.x_td[2])
    y_toe = ydot0 * t_td - rho_td * np.sin(theta_td)
    for x0, ta, T in ((ev.x_td, 0.0, t_b), (ev.x_b, t_b, t_lo - t_b)):
        out = dense(x0, ta, T, np.asarray(u, float), np.asarray(p, float))
        nodes, ts = np.asarray(out[0]), np.asarray(out[1]).ravel()
        th, thd, rho, rhod = nodes[0], nodes[1], nodes[2], nodes[3]
        parts.append(dict(
            t=t_td + ts[1:],
            y=y_toe + rho[1:] * np.sin(th[1:]),
            z=rho[1:] * np.cos(th[1:]),
            ydot=(rhod * np.sin(th) + rho * thd * np.cos(th))[1:],
            zdot=(rhod * np.cos(th) - rho * thd * np.sin(th))[1:],
        ))
    lo = parts[-1]
    y_lo, z_lo, yd_lo, zd_lo = lo["y"][-1], lo["z"][-1], lo["ydot"][-1], lo["zdot"][-1]
    if model.m_leg:  # the stopper collision (4.3): the radial speed times m/(m + m_leg)
        th_lo, rhod_lo = float(ev.x_lo[0]), float(ev.x_lo[3])
        dv = (model.liftoff_ratio - 1) * rhod_lo
        yd_lo, zd_lo = yd_lo + dv * np.sin(th_lo), zd_lo + dv * np.cos(th_lo)
    t_up = zd_lo / g
    t3 = np.linspace(0.0, t_up, n_fl)[1:]
    parts.append(dict(t=t_td + t_lo + t3, y=y_lo + yd_lo * t3, z=z_lo + zd_lo * t3 - g * t3**2 / 2,
                      ydot=np.full_like(t3, yd_lo), zdot=zd_lo - g * t3))
    out = {key: np.concatenate([pt[key] for pt in parts]) for key in ("t", "y", "z", "ydot", "zdot")}
    n_stance = sum(len(pt["t"]) for pt in parts[1:3])
    out["phase"] = np.array(["flight"] * n_fl + ["stance"] * n_stance + ["flight"] * len(t3))
    keep = np.r_[True, np.diff(out["t"]) > 0]  # a zero-length torque sub-interval repeats nodes
    out = {key: val[keep] for key, val in out.items()}
    out.update(t_td=t_td, t_b=t_td + t_b, t_lo=t_td + t_lo, t_stride=ev.t_stride, y_toe=y_toe,
               X_next=ev.X_next)
    return out

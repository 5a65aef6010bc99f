"""Adaptive control with your own plant: any callable ``(X, u) -> X_next`` stands in for
the robot. Here it is the scipy reference stride (slipcas.maps.reference, shares no code with
the CasADi maps) of a TD-SLIP whose leg softens by 12.5 % at stride 10.

    MPLBACKEND=Agg python examples/adaptive_custom_plant.py [OUT.png]

Runs the ``exact`` configuration (exact-map predictor and exact-map deadbeat) from a 20 %
wrong estimate, prints the estimate per stride, checks that after the change the estimate
and the tracking come back within 0.01 %, and plots apex height and k_hat. Exits non-zero
on failure.
"""
from __future__ import annotations

import sys

import numpy as np

import slipcas
from slipcas.control import AdaptiveController, simulate
from slipcas.maps.reference import reference_stride


class Robot:
    """A stand-in robot: the scipy reference stride with a leg that softens at stride 10."""

    def __init__(self, model, p, change_at, p_after):
        self.model, self.n = model, 0
        self.p_before, self.change_at, self.p_after = np.asarray(p), change_at, np.asarray(p_after)
        self.last = {}  # optional: the event times (s) of the latest stride, recorded by simulate()

    @property
    def p(self):  # optional: lets simulate() record the true parameters
        return self.p_after if self.n >= self.change_at else self.p_before

    def __call__(self, X, u):
        out = reference_stride(self.model, X, u, self.p)
        self.last = {"t_td": out.t_td, "t_b": out.t_b, "t_lo": out.t_lo, "t_stride": out.t_stride}
        self.n += 1
        return out.X_next


def main(out: str = "adaptive_custom_plant.png") -> int:
    model = slipcas.TdSlip()
    p_true = np.array([4800.0, 9.0])
    robot = Robot(model, p_true, change_at=10, p_after=0.875 * p_true)
    ctl = AdaptiveController.from_config("exact", model, 1.2 * p_true)
    goal = np.array([0.30, 1.5])
    res = simulate(ctl, robot, goal, goal, 26)
    for n in range(res.n_strides):
        print(f"stride {n:2d} t={res.t[n]:5.2f} s  z={res.X[n + 1, 0]:.5f} m  ydot={res.X[n + 1, 1]:.5f} m/s"
              f"  k_hat={res.p_hat[n + 1, 0]:8.2f} N/m  d_hat={res.p_hat[n + 1, 1]:6.3f} N s/m"
              f"  (true {res.p_true[n, 0]:.0f}, {res.p_true[n, 1]:.3f})  {res.update_status[n]}")
    s = res.sse()
    print(f"final errors: SSE_a={s['sse_a']:.2e} %  SSE_k={s['sse_k']:.2e} %  SSE_d={s['sse_d']:.2e} %")

    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 18, "lines.linewidth": 3, "lines.markersize": 7, "legend.fontsize": 14})
    fig, axes = plt.subplots(2, 1, figsize=(8, 6.5), sharex=True)
    axes[0].plot(res.t, res.X[:, 0], "o-", label="apex height")
    axes[0].axhline(goal[0], color="k", ls="--", label="goal")
    axes[0].set_ylabel("z (m)")
    axes[1].step(res.t[:-1], res.p_true[:, 0], where="post", color="k", ls="--", label="true k")
    axes[1].plot(res.t, res.p_hat[:, 0], "o-", drawstyle="steps-post", label="k_hat")
    axes[1].set_ylabel("k (N/m)")
    axes[1].set_xlabel("time (s)")
    for ax in axes:
        ax.axvline(res.t[10], color="0.4", ls=":")
        ax.legend()
        ax.grid(alpha=0.3)
    fig.suptitle("adaptive: the leg softens at stride 10", fontweight="bold")
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    ok = res.ok and max(s.values()) <= 0.01
    print(f"wrote {out}")
    print("OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:]))

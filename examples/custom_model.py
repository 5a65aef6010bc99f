"""Define and register your own hopper model, then control it like the built-in ones.

    MPLBACKEND=Agg python examples/custom_model.py [OUT.png]

A model is a subclass of a slipcas model that states its own constants, ranges and
limits through the ``HopperModel`` hooks; ``register_model`` makes it known by name
(``model_class("bench_slip")``), so that everything that takes a model name takes it.
``BenchSlip`` is a heavier, shorter-legged SLIP (m = 2 kg, rho0 = 0.8 m) with narrower
touchdown angles, a longer minimum leg and its own fallback and example controls; it keeps
SLIP's stance, liftoff rule and approximate map.  Its exact deadbeat and the exact adaptive
controller then run on it with no change anywhere else.  Checks that the deadbeat's
control lands the scipy reference stride (a separate implementation) on the goal to 1e-7
and respects the model's limits, and that adaptive control from a 20 % wrong stiffness,
on the scipy plant, learns k within 0.1 %; exits non-zero otherwise.
"""
from __future__ import annotations

import sys

import matplotlib.pyplot as plt
import numpy as np

from slipcas import Slip
from slipcas.control import AdaptiveController, Deadbeat, simulate
from slipcas.maps.reference import reference_stride
from slipcas.models.registry import model_class, model_names, register_model


@register_model
class BenchSlip(Slip):
    """SLIP with m = 2 kg, rho0 = 0.8 m and tighter deadbeat limits."""

    name = "bench_slip"
    #: reference ranges: apex z (m), ydot (m/s), k (N/m), d (N s/m)
    ranges = {"z": (1.0, 1.4), "ydot": (1.0, 2.2), "k": (1600.0, 4000.0), "d": (3.0, 15.0)}

    def __init__(self, m: float = 2.0, rho0: float = 0.8, g: float = 9.81):
        super().__init__(m=m, rho0=rho0, g=g)

    def deadbeat_limit_defaults(self) -> dict[str, float]:
        d = super().deadbeat_limit_defaults()
        d.update(theta_min=-0.6, theta_max=0.2, rho_min=0.7 * self.rho0, latch_margin=0.02 * self.rho0)
        return d

    def fallback_control(self) -> list[float]:
        return [-0.15, self.rho0, self.rho0]

    def example_control(self) -> list[float]:
        return [-0.25, 0.96 * self.rho0, self.rho0]


def main(out: str = "custom_model.png") -> int:
    print(f"registered models: {model_names()}")
    model = model_class("bench_slip")()
    p = np.array([2400.0, 6.0])  # N/m, N s/m
    X0, goal = np.array([1.2, 1.6]), np.array([1.25, 1.7])  # m, m/s
    u = Deadbeat(model, map="exact")(X0, goal, p)
    X1 = reference_stride(model, X0, u, p).X_next
    print(f"deadbeat u = {np.round(u, 6)} (theta_td rad, rho_td m, rho_lo m); scipy next apex {X1}")
    ok = np.allclose(X1, goal, rtol=1e-7) and -0.6 <= u[0] <= 0.2 and min(u[1], u[2]) >= 0.56 - 1e-9

    ctl = AdaptiveController(model, p * [1.2, 1.0], predictor="exact", deadbeat="exact")
    res = simulate(ctl, lambda X, uu: reference_stride(model, X, uu, p).X_next, X0, goal, strides=12)
    k_err = abs(res.p_hat[-1][0] / p[0] - 1)
    print(f"adaptive on the scipy plant: k_hat {res.p_hat[-1][0]:.2f} N/m (true {p[0]:g}, error "
          f"{100 * k_err:.4f} %), last apex {res.X[-1]}")
    ok = ok and k_err < 1e-3 and np.allclose(res.X[-1], goal, rtol=1e-3)

    plt.rcParams.update({"font.size": 20, "axes.titlesize": 22, "axes.titleweight": "bold",
                         "lines.linewidth": 3.5, "lines.markersize": 9, "legend.fontsize": 15})
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    ax.plot(np.arange(len(res.p_hat)), np.asarray(res.p_hat)[:, 0], "o-", ms=7, lw=2, label="k_hat")
    ax.axhline(p[0], color="k", ls="--", lw=1.5, label="true k")
    ax.set_xlabel("stride")
    ax.set_ylabel("k (N/m)")
    ax.set_title("your own model")
    ax.legend(loc="upper right")
    ax.locator_params(nbins=4)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    print(f"wrote {out}")
    print("OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))

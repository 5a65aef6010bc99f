"""Compute the results the gait-analysis page shows and save them in ``docs/figures/data/``
(``.npz``, reloadable with :func:`slipcas.analysis.load_result`); ``make_figures.py`` draws
the figures from these files at every docs build (recomputing takes about a minute).

    MPLBACKEND=Agg python docs/figures/analysis_results.py

- ``continuation_theta.npz``: the damped SLIP's (m = 1 kg, k = 1400 N/m, d = 9 N s/m) gait
  through the apex z = 1.5 m, ydot = 2 m/s (controls from the exact deadbeat), followed
  along the touchdown angle;
- ``continuation_k_conservative.npz``: the conservative SLIP (d = 0), gait z = 1 m,
  ydot = 4 m/s at m = 80 kg, touchdown angle solved, along k: the energy multiplier 1, and
  the other one entering the unit circle through +1 (self-stability);
- ``viability_vibly.npz``: the viability kernel of vibly's SLIP setting (180 x 161 cells);
- ``basin_adaptive.npz``: the exact adaptive controller's basin with a 20 % stiffness error;
- ``parameter_basin_adaptive.npz``: the same controller from one apex over initial
  estimate errors ``k_hat/k`` in [0.5, 2], ``d_hat/d`` in [0.2, 3].
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import slipcas
from slipcas.analysis import basin, continuation, parameter_basin, viability
from slipcas.control import AdaptiveController, Deadbeat

DATA = Path(__file__).resolve().parent / "data"


def main(out: str | Path = DATA) -> int:
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    slip = slipcas.Slip()
    X, p = np.array([1.5, 2.0]), np.array([1400.0, 9.0])
    u = Deadbeat(slip, map="exact")(X, X, p)
    rmap = slip.map("exact")
    continuation(rmap, u, p, "theta_td", np.linspace(u[0] - 0.025, -0.01, 36), X0=X).save(
        out / "continuation_theta.npz")
    heavy = slipcas.Slip(m=80.0)
    continuation(heavy.map("exact"), [-0.46, 1.0, 1.0], [12000.0, 0.0], "k", np.linspace(12000, 40000, 29),
                 X0=[1.0, 4.0], free="theta_td", target={"z": 1.0, "ydot": 4.0}).save(
        out / "continuation_k_conservative.npz")
    E = 80.0 * 5.5**2 / 2 + 80.0 * 9.81 * 0.85
    z = np.linspace(0.1, 1.0, 181)[:-1] * E / (80.0 * 9.81)
    th = np.sort(-np.radians(np.linspace(-10.0, 70.0, 161)))
    viability(heavy, z, th, [8200.0, 0.0], E).save(out / "viability_vibly.npz")
    ctrl = AdaptiveController(slip, p * [1.2, 1.0], predictor="exact", deadbeat="exact", compiled=False)
    basin(ctrl, X, p, np.linspace(1.0, 2.2, 13), np.linspace(0.5, 3.5, 13), p_hat=p * [1.2, 1.0], strides=12,
          tol=1e-3).save(out / "basin_adaptive.npz")
    parameter_basin(ctrl, X * [1.02, 0.97], X, p, np.linspace(0.5, 2.0, 7), np.linspace(0.2, 3.0, 8), strides=12,
                    tol=1e-3).save(out / "parameter_basin_adaptive.npz")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))

"""Identify k, d, m of the thesis robot from the shipped synthetic drop experiments.

    MPLBACKEND=Agg python examples/identify_hops.py [OUT.png]

Fits the shipped logs (generated with the thesis' Table 4.2 values k = 2350 N/m,
d = 6.09 N s/m, m = 2.58 kg, rho0 = 0.225 m, m_leg = 0.3 kg) twice: apex heights only
(as the thesis' first fit, Table 4.1) and apex + bottom heights (Table 4.2).  Checks
that the second recovers every parameter within 2 % with intervals covering the truth
and that the first determines the mass much less precisely, then writes the plot of
one stride (measured vs fitted, apex and bottom marked).  Exits non-zero on failure.
"""
from __future__ import annotations

import sys

import numpy as np

from slipcas.identification import EXAMPLE_M_LEG, EXAMPLE_RHO0, EXAMPLE_TRUTH, example_logs, identify


def main(out: str = "identify_hops.png") -> int:
    logs = example_logs()
    truth = np.array([EXAMPLE_TRUTH[n] for n in ("k", "d", "m")])
    apex = identify(logs, rho0=EXAMPLE_RHO0, m_leg=EXAMPLE_M_LEG, use_bottom=False)
    full = identify(logs, rho0=EXAMPLE_RHO0, m_leg=EXAMPLE_M_LEG, use_bottom=True)
    print(apex.summary(), "\n")
    print(full.summary(), "\n")
    err = np.abs(full.theta - truth) / truth
    covered = (full.ci95[:, 0] <= truth) & (truth <= full.ci95[:, 1])
    wider = apex.stderr[2] / full.stderr[2]
    print(f"apex + bottom: errors {np.round(100 * err, 2)} %, intervals cover truth: {covered}")
    print(f"apex only: the mass's standard error is {wider:.1f} x larger")
    ok = bool(np.all(err < 0.02) and covered.all() and wider > 4)
    full.plot(out, stride=1)
    print(f"wrote {out}")
    print("OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))

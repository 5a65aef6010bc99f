"""Identify k, d, m of the thesis robot from shipped drop-test logs.

    MPLBACKEND=Agg python examples/identify_hops.py [OUT.png]

1. The five clean throws (thesis Table 4.2 values k = 2350 N/m, d = 6.09 N s/m,
   m = 2.58 kg, rho0 = 0.225 m, m_leg = 0.3 kg) fitted twice: apex heights only (the
   thesis' first fit, Table 4.1) and apex + bottom heights (Table 4.2).  Checks that the
   second recovers every parameter within 2 % with intervals covering the truth and that
   the first determines the mass much less precisely; writes the plot of one stride.
2. A raw logger file as a drop rig writes it: microsecond timestamps and raw encoder
   counts, the robot held still, let go, resting, carried up by hand twice, a sensor
   glitch.  It is read with the column/unit options, segmented by physics (everything
   that is not free flight or stance is excluded and listed), fitted, and the whole-log
   overview is written to ``OUT_overview.png``.  Checks k, d, m within 2 %.

Exits non-zero on failure.
"""
from __future__ import annotations

# sphinx_gallery_thumbnail_number = 3
import sys
from pathlib import Path

import numpy as np

from slipcas.identification import (
    EXAMPLE_M_LEG,
    EXAMPLE_READ_OPTIONS,
    EXAMPLE_RHO0,
    EXAMPLE_TRUTH,
    example_logs,
    identify,
    read_hop_log,
    segment,
)
from slipcas.identification.plotting import plot_overview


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

    # -- a raw logger CSV: read with the options its columns need
    raw = next(p for p in example_logs("raw") if p.name == "raw_encoder_counts.csv")
    opts = EXAMPLE_READ_OPTIONS[raw.name]
    print(f"\n{raw.name}: read_hop_log(path, {', '.join(f'{k}={v!r}' for k, v in opts.items())})")
    log = read_hop_log(raw, **opts)
    seg = segment(log, rho0=EXAMPLE_RHO0)
    res = identify(log, rho0=EXAMPLE_RHO0, m_leg=EXAMPLE_M_LEG)
    print(f"{len(seg.strides)} strides in {seg.n_sequences} drops; excluded:")
    for e in seg.excluded:
        print(f"  {e.t_start:7.3f} - {e.t_end:7.3f} s  {e.reason}")
    err_raw = np.abs(res.theta - truth) / truth
    print(f"raw log: k = {res.k:.0f} N/m, d = {res.d:.2f} N s/m, m = {res.m:.3f} kg, "
          f"errors {np.round(100 * err_raw, 2)} %")
    ok = ok and bool(np.all(err_raw < 0.02)) and seg.n_sequences == 3
    over = str(Path(out).with_name(Path(out).stem + "_overview.png"))
    plot_overview(seg, over, theta=res.theta, m_leg=EXAMPLE_M_LEG, g=res.g)
    print(f"wrote {over}")
    summ = str(Path(out).with_name(Path(out).stem + "_summary.png"))
    _plot_intervals(apex, full, truth, summ)
    print(f"wrote {summ}")
    print("OK" if ok else "FAILED")
    return 0 if ok else 1


def _plot_intervals(apex, full, truth, path: str) -> None:
    """Estimate / truth with 95 % intervals of both fits: the thumbnail of this example."""
    import matplotlib.pyplot as plt

    plt.rcParams.update({"font.size": 20, "axes.titlesize": 22, "axes.titleweight": "bold",
                         "lines.linewidth": 3.5, "legend.fontsize": 15})
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    x = np.arange(3)
    for off, res, label in ((-0.15, apex, "apex only"), (0.15, full, "apex + bottom")):
        est = res.theta / truth
        lo, hi = res.ci95[:, 0] / truth, res.ci95[:, 1] / truth
        ax.errorbar(x + off, est, yerr=[est - lo, hi - est], fmt="o", ms=10, capsize=6, label=label)
    ax.axhline(1.0, color="k", ls="--", lw=1.5)
    ax.set_xticks(x, ["k", "d", "m"])
    ax.set_ylabel("estimate / truth")
    ax.set_title("drop tests -> k, d, m")
    ax.legend(loc="lower left", frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))

"""Identify k, d, m from a raw logger CSV, as the drop rig wrote it.

    MPLBACKEND=Agg python examples/identify_raw_csv.py [OUT.png]

The shipped file ``raw_encoder_counts.csv`` has microsecond timestamps and raw encoder
counts: the robot held still, let go, hopping until it rests on its leg, carried up by hand
twice more, one sensor glitch.  ``read_hop_log`` reads it with the options its columns need
(counts per metre, the height at which the encoder was zeroed); the segmentation keeps only
free flights and stances and lists what it excluded; ``identify`` fits the stride model.
Checks k, d and m against the values the log was generated with (thesis Table 4.2:
k = 2350 N/m, d = 6.09 N s/m, m = 2.58 kg) within 1 % and that their 95 % intervals cover
them; exits non-zero otherwise.
"""
from __future__ import annotations

import sys

import matplotlib.pyplot as plt
import numpy as np

from slipcas.identification import EXAMPLE_M_LEG, EXAMPLE_RHO0, example_logs, identify, read_hop_log, segment

TRUTH = {"k": 2350.0, "d": 6.09, "m": 2.58}  # N/m, N s/m, kg


def main(out: str = "identify_raw_csv.png") -> int:
    raw = next(p for p in example_logs("raw") if p.name == "raw_encoder_counts.csv")
    # the file's header is 'timestamp [us],encoder [counts]': say what a count is
    log = read_hop_log(raw, height_column="encoder", height_unit="counts", counts_per_m=5000.0,
                       height_offset=0.30)
    seg = segment(log, rho0=EXAMPLE_RHO0)
    res = identify(log, rho0=EXAMPLE_RHO0, m_leg=EXAMPLE_M_LEG)
    print(res.summary())
    print(f"{len(seg.strides)} strides in {seg.n_sequences} drops; excluded:")
    for e in seg.excluded:
        print(f"  {e.t_start:7.3f} - {e.t_end:7.3f} s  {e.reason}")
    est = {"k": res.k, "d": res.d, "m": res.m}
    ok = seg.n_sequences == 3
    for i, (name, truth) in enumerate(TRUTH.items()):
        lo, hi = res.ci95[i]
        err = est[name] / truth - 1
        print(f"{name} = {est[name]:.4g} (truth {truth:g}), error {100 * err:+.2f} %, "
              f"95 % interval [{lo:.4g}, {hi:.4g}]")
        ok = ok and abs(err) < 0.01 and lo <= truth <= hi

    plt.rcParams.update({"font.size": 20, "axes.titlesize": 22, "axes.titleweight": "bold",
                         "lines.linewidth": 3.5, "lines.markersize": 9, "legend.fontsize": 15})
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    ax.plot(log.t, log.z, color="0.6", lw=1, label="logged height")
    for j, s in enumerate(seg.strides):
        sl = slice(s.i_apex, s.i_next + 1)
        ax.plot(log.t[sl], log.z[sl], color="C0", lw=2, label="strides fitted" if j == 0 else None)
    for e in seg.excluded:
        ax.axvspan(e.t_start, e.t_end, color="C3", alpha=0.12)
    ax.axhline(EXAMPLE_RHO0, color="k", ls="--", lw=1, label="rho0 (touchdown)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("height (m)")
    ax.set_title("raw logger CSV -> k, d, m")
    ax.text(0.99, 0.97, "blue: strides fitted\nred: excluded", transform=ax.transAxes, ha="right", va="top",
            fontsize=14)
    ax.locator_params(nbins=4)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    print(f"wrote {out}")
    assert np.isfinite(res.k), "no estimate"
    print("OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))

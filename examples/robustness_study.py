"""A robustness study: how apex measurement noise degrades the adaptive controllers.

    MPLBACKEND=Agg python examples/robustness_study.py [OUT.png]

``run_robustness`` closes the loop of each study configuration (``aas``: AAS predictor and
deadbeat; ``exact``: exact ones) with two estimators (``newton``, the thesis' update (3.8),
and ``ekf``) against a robot plant whose apex sensor adds noise of ``level x (5 mm,
0.05 m/s)``, on the damped SLIP (reference ranges of thesis Table 3.1, start estimate 10 %
off), and reports the tracking error SSE_a and the estimate errors SSE_k, SSE_d over the
second half of 16 strides.  The study is saved as CSV and loaded back.  Checks that
without noise the exact configuration learns k within 0.5 %, that noise raises every
configuration's tracking error, and that the reloaded table is the same; exits non-zero
otherwise.
"""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

from slipcas.control.studies import robustness


def main(out: str = "robustness_study.png") -> int:
    res = robustness.run_robustness("slip", size="tiny", axes=["noise"], progress=False)
    print(robustness.summary(res))
    with tempfile.TemporaryDirectory() as tmp:
        robustness.save(res, Path(tmp) / "robustness.csv")
        back = robustness.load(Path(tmp) / "robustness.csv")
    same = len(back.rows) == len(res.rows) and all(
        np.isclose(float(a["sse_a"]), float(b["sse_a"]), rtol=1e-12, equal_nan=True)
        for a, b in zip(res.rows, back.rows))
    tab = res.table()
    levels = sorted({r["level"] for r in tab})
    lines = sorted({(r["config"], r["estimator"]) for r in tab})
    get = {(r["config"], r["estimator"], r["level"]): r for r in tab}
    exact0 = get[("exact", "newton", levels[0])]
    print(f"no noise, exact + newton: SSE_k {exact0['sse_k']:.3g} %; reloaded table identical: {same}")
    ok = same and exact0["sse_k"] < 0.5
    for c, e in lines:
        lo, hi = get[(c, e, levels[0])]["sse_a"], get[(c, e, levels[-1])]["sse_a"]
        print(f"{c:6s} {e:6s}: SSE_a {lo:.3g} % without noise, {hi:.3g} % at level {levels[-1]:g}")
        ok = ok and hi > lo

    plt.rcParams.update({"font.size": 20, "axes.titlesize": 22, "axes.titleweight": "bold",
                         "lines.linewidth": 3.5, "lines.markersize": 9, "legend.fontsize": 15})
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    width = 0.8 / len(lines)
    for n, (c, e) in enumerate(lines):
        vals = [get[(c, e, lv)]["sse_a"] for lv in levels]
        ax.bar(np.arange(len(levels)) + (n - (len(lines) - 1) / 2) * width, vals, width, label=f"{c}, {e}")
    ax.set_xticks(np.arange(len(levels)), [f"{lv:g}" for lv in levels])
    ax.set_yscale("log")
    ax.set_xlabel("apex noise level (x 5 mm, 0.05 m/s)")
    ax.set_ylabel("tracking error SSE_a (%)")
    ax.set_title("robustness to noise")
    ax.legend(fontsize=12, loc="upper left", frameon=False)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    print(f"wrote {out}")
    print("OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:2]))

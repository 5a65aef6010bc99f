"""Measured vs fitted heights over one stride (thesis Fig. 4.10 / 4.11)."""
from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np

from . import hop_model

__all__ = ["plot_stride"]


def _locate(result, stride: int):
    """Segmentation and stride object for the result's stride index."""
    segs = result._segmentations
    if segs is None:  # e.g. after from_json: re-read and segment the logs
        from .log_io import read_hop_log
        from .segmentation import segment

        segs = [segment(read_hop_log(p), result.rho0) for p in result.logs]
        result._segmentations = segs
    i = 0
    for seg in segs:
        for s in seg.strides:
            if i == stride:
                return seg, s
            i += 1
    raise IndexError(f"stride {stride} out of range (0..{i - 1})")


def plot_stride(result, path: str | Path, stride: int = 0) -> str:
    """Write the figure for ``result``'s stride number ``stride`` to ``path``; returns the path."""
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo"):
        matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    seg, s = _locate(result, stride)
    theta = result.theta if math.isfinite(result.k) else np.array(
        [result.ratios["k/m"][0], result.ratios["d/m"][0], 1.0])
    c = [result.rho0, result.m_leg, result.g]
    sl = slice(max(s.i_apex - 5, 0), min(s.i_next + 6, len(seg.log.t)))
    t = seg.log.t[sl] - s.t_apex
    z = seg.log.z[sl]
    tt = np.linspace(0, s.t_next - s.t_apex, 800)
    zfit = hop_model.sample_stride(tt, s.h, theta, c, result.liftoff)
    r = hop_model.stride(s.h, *theta, *c, liftoff=result.liftoff)
    ev, _ = hop_model.events_function(result.liftoff)(s.h, theta, c)
    t_b_fit = float(ev[0]) + r["t_bottom"]
    t_next_fit = r["t_stride"]

    fig, (ax, axr) = plt.subplots(2, 1, figsize=(8, 6), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 1]})
    ax.plot(t, z, ".", ms=2.5, color="0.45", label="measured (raw samples)")
    ax.plot(tt, zfit, "-", color="C0", lw=1.8, label="fitted model")
    ax.axhline(result.rho0, ls="--", lw=0.8, color="0.3")
    for a_ in (ax, axr):
        a_.axvspan(s.t_touchdown - s.t_apex, s.t_liftoff - s.t_apex, color="C1", alpha=0.08, lw=0)
    ax.text(0.5 * (s.t_touchdown + s.t_liftoff) - s.t_apex, s.h, "stance (measured)",
            ha="center", va="top", fontsize=8, color="C1")
    ax.annotate(r"$\rho_0$ (touchdown / liftoff)", (tt[-1], result.rho0), xytext=(-4, 3),
                textcoords="offset points", ha="right", va="bottom", fontsize=8, color="0.3")
    ax.plot([0, s.t_next - s.t_apex], [s.h, s.h_next], "^", ms=9, mfc="none", mec="C3", mew=1.6,
            label="measured apexes")
    ax.plot([t_next_fit], [r["h_next"]], "^", ms=6, color="C0", label="fitted next apex")
    ax.plot([s.t_bottom - s.t_apex], [s.z_bottom], "v", ms=9, mfc="none", mec="C2", mew=1.6,
            label="measured bottom")
    ax.plot([t_b_fit], [r["z_bottom"]], "v", ms=6, color="C0", label="fitted bottom")
    for tx, zx, txt, va, dy in ((0, s.h, f"apex {s.h:.4f} m", "bottom", 8),
                                (s.t_next - s.t_apex, s.h_next, f"apex {s.h_next:.4f} m", "bottom", 8),
                                (s.t_bottom - s.t_apex, s.z_bottom,
                                 f"bottom {s.z_bottom:.4f} m\n(fit {r['z_bottom']:.4f} m)", "top", -10)):
        ax.annotate(txt, (tx, zx), xytext=(0, dy), textcoords="offset points", ha="center",
                    va=va, fontsize=8)
    pad = 0.12 * (s.h - s.z_bottom)
    ax.set_ylim(s.z_bottom - 1.6 * pad, max(s.h, s.h_next) + 1.6 * pad)
    ax.set_ylabel("height z [m]")
    mode = ("trajectory" if result.fit == "trajectory" else
            "apex + bottom heights" if result.use_bottom else "apex heights only")
    if math.isfinite(result.k):
        par = f"k = {result.k:.0f} N/m, d = {result.d:.2f} N s/m, m = {result.m:.3f} kg"
    else:
        par = (f"k/m = {theta[0]:.1f} 1/s², d/m = {theta[1]:.3f} 1/s "
               f"(m not identifiable)")
    ax.set_title(f"{Path(seg.log.path).name}, stride {stride}: fit on {mode}\n{par}", fontsize=10)
    ax.legend(loc="upper center", fontsize=8, ncol=3, framealpha=0.9)
    ax.grid(alpha=0.3)

    zm = hop_model.sample_stride(t, s.h, theta, c, result.liftoff)
    inside = (t >= 0) & (t <= s.t_next - s.t_apex)
    axr.plot(t[inside], (z[inside] - zm[inside]) * 1e3, ".", ms=2.5, color="0.45")
    axr.axhline(0, color="C0", lw=1)
    axr.set_ylabel("measured − fit\n[mm]")
    axr.set_xlabel("time since apex [s]")
    axr.grid(alpha=0.3)
    fig.tight_layout()

    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=path.stem, suffix=path.suffix or ".png", dir=path.parent or ".")
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=130)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    finally:
        plt.close(fig)
    return str(path)

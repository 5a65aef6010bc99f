"""Measured vs fitted heights over one stride (thesis Fig. 4.10 / 4.11)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.ticker import FuncFormatter

from slipcas.atomic import replacing

from . import hop_model
from .log_io import log_origin, read_hop_log
from .segmentation import segment

__all__ = ["plot_stride", "plot_overview", "OVERVIEW_FORMATS"]


def _locate(result, stride: int):
    """Segmentation and stride object for the result's stride index."""
    segs = result._segmentations
    if segs is None:  # e.g. after from_json: re-read and segment the logs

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
        par = f"k = {result.k:.0f} N/m, d = {result.d:.2f} N s/m, {_mass_text(result.m, _given_mass(result))}"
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
    try:
        with replacing(path if path.suffix else path.with_suffix(".png")) as tmp:
            fig.savefig(tmp, dpi=130)
    finally:
        plt.close(fig)
    return str(path)


OVERVIEW_FORMATS = (".png", ".pdf", ".svg")
_KIND_STYLE = {  # colour, short label
    "held": ("#f5a623", "held"),
    "lift": ("#7ed321", "hand lift"),
    "motion": ("#b8e986", "hand motion"),
    "rest": ("#d0021b", "resting"),
    "small_hops": ("#9b9b9b", "small hops"),
    "no_apex": ("#8b572a", "no apex"),
    "stride": ("#4a4a4a", "dropped stride"),
    "glitch": ("#000000", "glitch"),
    "no_stride": ("#9013fe", "excluded"),
}


def _check_plot_path(path) -> Path:
    p = Path(path)
    if p.suffix.lower() not in OVERVIEW_FORMATS:
        raise ValueError(f"path {str(path)!r}: the plot format is taken from the extension; use one of "
                         f"{', '.join(OVERVIEW_FORMATS)}")
    if p.parent and not p.parent.exists():
        raise ValueError(f"path {str(path)!r}: directory {str(p.parent)!r} does not exist")
    return p


#: Seconds of log per row of the overview plot (long logs wrap onto several rows).
ROW_SECONDS = 5.0
#: At most this many rows; longer logs get longer rows.
MAX_ROWS = 8
#: Width of the overview [in]: one column of a paper, every font at least 7 pt.
OVERVIEW_WIDTH = 3.5
#: Font sizes of the overview [pt].
_FS, _FS_SMALL = 7.5, 7.0
#: Characters per line of the exclusion list at :data:`OVERVIEW_WIDTH` (monospace, 7 pt).
_LIST_CHARS = 54


def _in_window(a: float, b: float, window) -> bool:
    """Whether the span [a, b] (s) meets ``window``."""
    return not (b < window[0] or a > window[1])


def _draw_flights_and_stances(ax, seg, t, z, window) -> None:
    lab_fl = "ballistic flight [m]"
    for f in seg.flights:
        if not _in_window(f.t_start, f.t_end, window):
            continue
        zz = z[f.i0:f.i1].copy()
        bad = seg.outliers[(seg.outliers >= f.i0) & (seg.outliers < f.i1)] - f.i0
        zz[bad] = np.nan  # the line skips removed outliers
        ax.plot(t[f.i0:f.i1], zz, "-", lw=0.9, color="C0", label=lab_fl, zorder=3)
        lab_fl = None
    lab_st = "stance (used)"
    for s in seg.strides:
        if _in_window(s.t_touchdown, s.t_liftoff, window):
            ax.axvspan(s.t_touchdown, s.t_liftoff, color="#4a90e2", alpha=0.13, lw=0, label=lab_st, zorder=1)
            lab_st = None


def _draw_excluded(ax, seg, window, ylim) -> None:
    """Shade every excluded span; name it above the data when it is wide enough."""
    w0, w1 = window
    _ymin, ymax, pad = ylim
    seen = set()
    for e in seg.excluded:
        if e.kind == "glitch" or not _in_window(e.t_start, e.t_end, window):
            continue
        col, lab = _KIND_STYLE.get(e.kind, ("#9013fe", e.kind or "excluded"))
        hatch = "///" if e.kind == "stride" else None
        ax.axvspan(e.t_start, max(e.t_end, e.t_start + 1e-3), color=col,
                   alpha=0.16 if hatch is None else 0.08, hatch=hatch, lw=0, zorder=0,
                   label=f"excluded: {lab}" if lab not in seen else None)
        seen.add(lab)
        if (min(e.t_end, w1) - max(e.t_start, w0)) > 0.22 * (w1 - w0):  # room for the name
            xm = 0.5 * (max(e.t_start, w0) + min(e.t_end, w1))
            ax.text(xm, ymax + 0.6 * pad, lab, ha="center", va="bottom", fontsize=_FS_SMALL, color=col,
                    clip_on=True)


def _draw_outliers_and_gaps(ax, seg, t, z, window, ylim) -> None:
    w0, w1 = window
    ymin, ymax, pad = ylim
    out = seg.outliers[(t[seg.outliers] >= w0) & (t[seg.outliers] <= w1)] if seg.outliers.size else []
    if len(out):
        ax.plot(t[out], z[out], "x", ms=5, mew=1.2, color="k", label="outlier (removed) [m]", zorder=5)
        for i in out:
            ax.annotate(f"glitch {z[i] - seg.z_filtered[i]:+.3f} m", (t[i], min(z[i], ymax + 2 * pad)),
                        xytext=(4, -10), textcoords="offset points", fontsize=_FS_SMALL)
    lab_gap = "sample gap"
    for g0, g1 in getattr(seg, "gaps", []):
        if w0 <= g0 <= w1:
            ax.axvspan(g0, g1, color="#bd10e0", alpha=0.5, lw=0, label=lab_gap, zorder=1)
            ax.annotate(f"gap {1e3 * (g1 - g0):.0f} ms", (g1, ymin), xytext=(2, 2),
                        textcoords="offset points", fontsize=_FS_SMALL, color="#bd10e0")
            lab_gap = None


@dataclass
class _Overlay:
    """The fitted model drawn over the overview: its curves from each measured apex
    ``[(t, z), ...]`` (s, m), ``[k, d, m]`` (None: no model) and the given mass (kg) if any."""

    curves: list
    theta: np.ndarray | None = None
    m_given: float | None = None


def _draw_events_and_model(ax, seg, ta, overlay: _Overlay, window) -> None:
    w0, w1 = window
    tav = [(a, b) for a, b in ta if w0 <= a <= w1]
    if tav:
        ax.plot([a for a, _ in tav], [b for _, b in tav], "^", ms=4.5, mfc="none", mec="C3", mew=1.0,
                label="apex (measured) [m]", zorder=6)
    bots = [(s.t_bottom, s.z_bottom) for s in seg.strides if w0 <= s.t_bottom <= w1]
    if bots:
        ax.plot([a for a, _ in bots], [b for _, b in bots], "v", ms=4.5, mfc="none", mec="C2", mew=1.0,
                label="bottom (measured) [m]", zorder=6)
    th = overlay.theta
    lab_m = None if th is None else (f"model from each measured apex [m]\n(k = {th[0]:.0f} N/m, "
                                     f"d = {th[1]:.2f} N s/m, {_mass_text(th[2], overlay.m_given)})")
    for tm, zm in overlay.curves:
        if tm[-1] < w0 or tm[0] > w1:
            continue
        ax.plot(tm, zm, "--", lw=0.9, color="C3", zorder=4, label=lab_m)
        lab_m = None


def _given_mass(result) -> float | None:
    """The body mass given to the identification (kg), or None when it was estimated."""
    return getattr(result, "m_given", None) if getattr(result, "mass_reference", None) == "m" else None


def _mass_text(m: float, given: float | None) -> str:
    """``m = 2.578 kg`` for an estimate, ``m = 3 kg (given)`` for a given mass."""
    return f"m = {given:g} kg (given)" if given is not None else f"m = {m:.3f} kg"


def _overview_row(ax, seg, t, z, ta, overlay: _Overlay, rho0, window, ylim):
    """Draw the part of the overview in ``window`` (s) on ``ax``: raw samples, flights,
    stances, exclusions, outliers, gaps, apexes, bottoms and the model."""
    w0, w1 = window
    ymin, ymax, pad = ylim
    inw = (t >= w0) & (t <= w1)
    ax.plot(t[inw], z[inw], ".", ms=0.8, color="0.55", label="measured height (raw) [m]", zorder=2)
    _draw_flights_and_stances(ax, seg, t, z, window)
    _draw_excluded(ax, seg, window, ylim)
    _draw_outliers_and_gaps(ax, seg, t, z, window, ylim)
    _draw_events_and_model(ax, seg, ta, overlay, window)
    ax.axhline(rho0, ls=":", lw=0.8, color="0.25")
    ax.annotate(f"ρ0 = {rho0:g} m", (w1, rho0), xytext=(-2, 2), textcoords="offset points",
                fontsize=_FS_SMALL, color="0.25", va="bottom", ha="right")
    ax.set_ylim(ymin - pad, ymax + 3.0 * pad)
    ax.set_xlim(w0, w1)
    ax.tick_params(labelsize=_FS)
    ax.grid(alpha=0.25)


def _exclusion_lines(seg, t0: float) -> list[str]:
    """One line per excluded span (grouped by kind when there are many), wrapped to the width."""
    import textwrap

    lines = [f"{e.t_start - t0:.3f}–{e.t_end - t0:.3f} s: {e.reason}" for e in seg.excluded]
    if len(lines) > 8:
        groups: dict = {}
        for e in seg.excluded:
            groups.setdefault(_KIND_STYLE.get(e.kind, ("", e.kind))[1], []).append(e)
        lines = [f"{k}: {len(v)} span(s), {sum(x.t_end - x.t_start for x in v):.2f} s in total; "
                 f"e.g. {v[0].reason} at {v[0].t_start - t0:.3f} s" for k, v in groups.items()]
    wrapped = []
    for line in lines or ["nothing"]:
        wrapped += textwrap.wrap(line, _LIST_CHARS, subsequent_indent="  ")
    return wrapped


def _overview_model(seg, theta, m_leg, g, rho0, liftoff) -> list:
    """The model's height from each stride's measured apex: ``[(t, z), ...]`` (s, m)."""
    if theta is None:
        return []
    c = [rho0, float(m_leg), g]
    model = []
    for s in seg.strides:
        tau = np.linspace(0.0, s.t_next - s.t_apex, 200)
        model.append((s.t_apex + tau, hop_model.sample_stride(tau, s.h, theta, c, liftoff)))
    return model


def _overview_rows(fig, gs, seg, n_rows, overlay: _Overlay, rho0) -> list:
    """The height-vs-time rows of the overview, one per :data:`ROW_SECONDS` of log."""
    t, z = seg.log.t, seg.log.z
    row_len = float(t[-1] - t[0]) / n_rows
    ymin, ymax = float(np.min(z)), float(np.max(z))
    ylim = (ymin, ymax, 0.08 * (ymax - ymin))
    ta = sorted({(s.t_apex, s.h) for s in seg.strides} | {(s.t_next, s.h_next) for s in seg.strides})
    t0 = log_origin(t)
    axes = []
    for r in range(n_rows):
        ax = fig.add_subplot(gs[r])
        w0 = t[0] + r * row_len
        w1 = t[-1] if r == n_rows - 1 else w0 + row_len
        _overview_row(ax, seg, t, z, ta, overlay, rho0, (w0 - 0.01 * row_len, w1 + 0.01 * row_len), ylim)
        ax.set_ylabel("height z [m]", fontsize=_FS)
        if t0:  # epoch stamps: ticks in log-relative seconds, no +1.7e9 offset
            ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _pos: f"{x - t0:g}"))
        axes.append(ax)
    axes[-1].set_xlabel(f"time since the first sample t - t0 [s]\n(t0 = {t0:.3f} s in the log)" if t0
                        else "time t [s]", fontsize=_FS)
    return axes


def _overview_legend(fig, axes, y: float) -> int:
    """One legend entry per label (rows repeat them), in one column from height ``y``
    (figure fraction) down; returns the number of entries."""
    from matplotlib.lines import Line2D

    uniq: dict = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            uniq.setdefault(lab, h)
    if "measured height (raw) [m]" in uniq:  # the samples' dots are too small to see in a legend
        uniq["measured height (raw) [m]"] = Line2D([], [], ls="none", marker=".", ms=4, color="0.55")
    fig.legend(list(uniq.values()), list(uniq.keys()), loc="upper left", bbox_to_anchor=(0.0, y),
               fontsize=_FS_SMALL, ncol=1, frameon=False, handlelength=1.6, borderaxespad=0.2,
               labelspacing=0.3)
    return len(uniq)


def _overview_figure(segmentation, theta=None, m_leg=None, g=9.81, rho0=None, liftoff="stopper",
                     m_given: float | None = None):
    """The overview as a matplotlib Figure (not saved): :data:`OVERVIEW_WIDTH` wide, rows of
    height against time, then the legend and the list of exclusions below them."""
    import matplotlib.pyplot as plt

    seg = segmentation
    rho0 = float(seg.rho0 if rho0 is None else rho0)
    th = None if theta is None else np.asarray(theta, dtype=float).ravel()
    t = seg.log.t
    n_rows = int(min(max(math.ceil(float(t[-1] - t[0]) / ROW_SECONDS - 0.15), 1), MAX_ROWS))
    overlay = _Overlay(_overview_model(seg, th, m_leg, g, rho0, liftoff), th, m_given)
    lines = _exclusion_lines(seg, log_origin(t))
    line_h = _FS_SMALL * 1.45 / 72  # one text line [in]
    top, row_h, xlab = 0.45, 1.25, 0.5 if log_origin(t) else 0.4
    fig = plt.figure(figsize=(OVERVIEW_WIDTH, top + n_rows * row_h))
    gs = fig.add_gridspec(n_rows, 1, left=0.6 / OVERVIEW_WIDTH, right=0.97, hspace=0.35)
    axes = _overview_rows(fig, gs, seg, n_rows, overlay, rho0)
    labels = {lab for ax in axes for lab in ax.get_legend_handles_labels()[1]}
    legend_h = line_h * (len(labels) + (1.5 if th is not None else 0.5))  # the model's label: 2 lines
    list_h = line_h * (len(lines) + 1.5)
    height = top + n_rows * row_h + xlab + legend_h + list_h
    fig.set_size_inches(OVERVIEW_WIDTH, height)
    gs.update(top=1 - top / height, bottom=(xlab + legend_h + list_h) / height)
    nseq = seg.n_sequences
    fig.suptitle(f"{Path(seg.log.path).name}: {len(seg.strides)} strides in {nseq} sequence"
                 f"{'s' if nseq != 1 else ''}, {len(seg.excluded)} exclusions\nnoise "
                 f"{1e3 * seg.noise:.2f} mm, {seg.log.sample_rate:.0f} Hz", fontsize=_FS,
                 y=1 - 0.05 / height, va="top")
    _overview_legend(fig, axes, (legend_h + list_h) / height)
    fig.text(0.02, list_h / height, "excluded:\n" + "\n".join(lines), va="top", ha="left",
             fontsize=_FS_SMALL, family="monospace")
    return fig


def plot_overview(segmentation, path: str | Path, theta=None, m_leg: float | None = None,
                  g: float = 9.81, rho0: float | None = None, liftoff: str = "stopper",
                  m_given: float | None = None) -> str:
    """Whole-log overview: height vs time with flights, stances, apexes, bottoms and exclusions.

    Parameters
    ----------
    segmentation : Segmentation
        From :func:`~.segmentation.segment`.
    path : str or pathlib.Path
        Output file, ``.png``, ``.pdf`` or ``.svg`` (checked before any work).
    theta : sequence of 3 floats, optional
        Fitted ``[k, d, m]`` (N/m, N s/m, kg): the model is overlaid on every stride,
        simulated from the stride's measured apex.
    m_leg : float, optional
        Leg mass (kg), required with ``theta``.
    g : float
        Gravity, m/s^2.
    rho0 : float, optional
        Touchdown height, m (default: the segmentation's).
    liftoff : {"stopper", "force"}
        Liftoff model of the overlay.
    m_given : float, optional
        The body mass given to the identification, kg: the legend shows it as given
        (``m = 3 kg (given)``) instead of as an estimate.

    Returns
    -------
    str
        The path written.

    Raises
    ------
    ValueError
        Unsupported extension or missing directory; ``theta`` without ``m_leg`` or not
        three positive numbers.
    """
    p = _check_plot_path(path)
    rho0 = float(segmentation.rho0 if rho0 is None else rho0)
    if theta is not None:
        th = np.asarray(theta, dtype=float).ravel()
        if th.size != 3 or not np.all(np.isfinite(th)) or np.any(th[[0, 2]] <= 0) or th[1] < 0:
            raise ValueError(f"theta must be [k, d, m] with k, m > 0 and d >= 0, got {theta!r}")
        if m_leg is None or not (math.isfinite(m_leg) and m_leg >= 0):
            raise ValueError(f"m_leg (kg, >= 0) is required with theta, got {m_leg!r}")
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo"):
        matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    fig = _overview_figure(segmentation, theta, m_leg, g, rho0, liftoff, m_given)
    try:
        with replacing(p) as tmp:
            fig.savefig(tmp, dpi=300)
    finally:
        plt.close(fig)
    return str(p)

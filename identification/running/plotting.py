"""Figures of a running log, like the thesis' Figs. 4.13 and 4.15-4.19, and of a running fit."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Callable

import numpy as np
from matplotlib.ticker import MaxNLocator

from slipcas.atomic import replacing

from ..plotting import _KIND_STYLE
from .metrics import GaitMetrics
from .strides import RunSegmentation

if TYPE_CHECKING:  # (the fit module imports casadi: not needed to draw)
    from .stride_fit import RunningIdentificationResult

__all__ = ["GAIT_FIGURES", "gait_figure_names", "plot_gait", "plot_running_fit"]

#: Figure key -> (file suffix, what it shows, thesis figure).
GAIT_FIGURES = {
    "height_vs_position": ("height_vs_position", "hip height against horizontal position", "4.13, 4.17"),
    "height_vs_time": ("height_vs_time", "hip height against time with apex and touchdown events", "4.15"),
    "position_vs_time": ("position_vs_time", "horizontal position against time, mean speed", "4.16"),
    "leg_length": ("leg_length", "leg length against time, maximum compression", "4.18"),
    "duty_cycle": ("duty_cycle", "flight and stance time of each stride, duty cycle", "4.19"),
}


def _plt():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg", "ps", "cairo"):
        matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def gait_figure_names(log_path: str, directory: str | Path) -> dict:
    """Where :func:`plot_gait` writes each figure: ``DIR/<log stem>_<figure>.png``."""
    stem = Path(str(log_path)).stem or "run"
    return {k: Path(directory) / f"{stem}_{v[0]}.png" for k, v in GAIT_FIGURES.items()}


#: Colour and label of each exclusion kind of a running log (the hop logs' style for the rest).
RUN_KIND_STYLE = {
    "start": ("#f5a623", "start"),
    "stop": ("#7ed321", "stop"),
    "fall": ("#d0021b", "fall"),
    "rest": ("#8b572a", "standing / resting"),
    "not_ballistic": ("#000000", "not ballistic"),
    "no_apex": ("#9b9b9b", "no apex"),
    "edge": ("#4a4a4a", "contact at the log's edge"),
}


def _shade_excluded(ax, seg, label=True):
    seen = set()
    for e in seg.excluded:
        col, lab = RUN_KIND_STYLE.get(e.kind) or _KIND_STYLE.get(e.kind, ("#9013fe", e.kind or "excluded"))
        ax.axvspan(e.t_start, max(e.t_end, e.t_start + 1e-3), color=col, alpha=0.15, lw=0,
                   label=(f"excluded: {lab}" if label and lab not in seen else None))
        seen.add(lab)


def _save(fig, path: Path, plt) -> str:
    try:
        with replacing(path) as tmp:
            fig.savefig(tmp, dpi=120, format=path.suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
    return str(path)


@dataclass
class _GaitData:
    """What every gait figure draws from: the log, its strides' apexes and touchdowns."""

    seg: RunSegmentation
    metrics: GaitMetrics
    name: str
    apex_t: np.ndarray
    apex_y: np.ndarray
    apex_z: np.ndarray
    td_t: np.ndarray
    td_y: np.ndarray
    td_z: np.ndarray

    @classmethod
    def of(cls, seg: RunSegmentation, metrics: GaitMetrics) -> "_GaitData":
        log, st = seg.log, seg.strides
        td_t = np.array([s.t_td for s in st])
        return cls(seg, metrics, Path(log.path).name,
                   np.array([s.apex.t_apex for s in st] + [st[-1].apex_next.t_apex]),
                   np.array([s.apex.y_apex for s in st] + [st[-1].apex_next.y_apex]),
                   np.array([s.apex.X[0] for s in st] + [st[-1].apex_next.X[0]]),
                   td_t, np.interp(td_t, log.t, log.y), np.interp(td_t, log.t, log.z))

    @property
    def y0(self) -> float:
        return float(self.apex_y[0])


def _legend_below(ax, ncol: int) -> None:
    """The legend under the axes (off every curve)."""
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=ncol, frameon=False)


def _fig_height_vs_position(plt, g: _GaitData):
    t, y, z = g.seg.log.t, g.seg.log.y, g.seg.log.z
    h = g.metrics.headline
    fig, ax = plt.subplots(figsize=(11, 4.0))
    used = np.zeros(t.size, bool)
    used[np.searchsorted(t, g.apex_t[0]):np.searchsorted(t, g.apex_t[-1])] = True
    ax.plot(y[~used] - g.y0, z[~used], ".", ms=1.5, color="0.7", label="excluded samples [m]")
    ax.plot(y[used] - g.y0, z[used], "-", lw=1.0, color="C0", label="hip (COM) path [m]")
    ax.plot(g.apex_y - g.y0, g.apex_z, "+", color="C3", ms=8, mew=1.5, label="apex (flight fit)")
    ax.plot(g.td_y - g.y0, g.td_z, "o", mfc="none", mec="C2", ms=6, label="touchdown")
    ax.set_xlabel("horizontal position y − y(first apex) [m]")
    ax.set_ylabel("height z [m]")
    ax.set_title(f"{g.name}: height vs horizontal position ({len(g.seg.strides)} strides, stride length "
                 f"{h['stride_length']:.3f} m, apex {h['apex_height']:.3f} m)", fontsize=10)
    ax.grid(alpha=0.3)
    _legend_below(ax, 4)
    return fig


def _fig_height_vs_time(plt, g: _GaitData):
    seg, t, z = g.seg, g.seg.log.t, g.seg.log.z
    fig, ax = plt.subplots(figsize=(11, 4.2))
    _shade_excluded(ax, seg)
    ax.plot(t, z, "-", lw=0.9, color="C0", label="hip height z [m]")
    ax.plot(g.apex_t, g.apex_z, "+", color="C3", ms=9, mew=1.6, label="apex (+)")
    ax.plot(g.td_t, g.td_z, "o", mfc="none", mec="C2", ms=6, label="touchdown (o)")
    z_td = seg.rho0 * np.cos(np.mean([s.theta_td for s in seg.strides]))
    ax.axhline(z_td, ls=":", color="0.3", lw=0.9, label=f"ρ0 cos θ_td = {z_td:.3f} m")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("height z [m]")
    ax.set_title(f"{g.name}: height vs time, hop frequency {g.metrics.headline['hop_frequency']:.2f} Hz",
                 fontsize=10)
    ax.grid(alpha=0.3)
    _legend_below(ax, 6)
    return fig


def _fig_position_vs_time(plt, g: _GaitData):
    seg, t, y = g.seg, g.seg.log.t, g.seg.log.y
    h = g.metrics.headline
    fig, ax = plt.subplots(figsize=(8, 4))
    _shade_excluded(ax, seg)
    ax.plot(t, y - g.y0, "-", lw=1.0, color="C0", label="horizontal position [m]")
    tt = np.array([g.apex_t[0], g.apex_t[-1]])
    ax.plot(tt, h["speed"] * (tt - g.apex_t[0]), "--", color="C3", lw=1.0,
            label=f"mean speed {h['speed']:.3f} m/s")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("horizontal position y − y(first apex) [m]")
    ax.set_title(f"{g.name}: horizontal position vs time", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    return fig


def _fig_leg_length(plt, g: _GaitData):
    seg, log = g.seg, g.seg.log
    st, h = seg.strides, g.metrics.headline
    fig, ax = plt.subplots(figsize=(11, 4.2))
    _shade_excluded(ax, seg)
    if log.rho is not None:
        L, lab = log.rho, "leg length ρ (logged) [m]"
    else:
        L = np.where(seg.contact, log.z / np.cos(log.theta), seg.rho0)
        lab = "leg length ρ = z / cos θ (4.5), ρ0 in flight [m]"
    ax.plot(log.t, L, "-", lw=0.9, color="C0", label=lab)
    ax.plot([s.t_b for s in st], [s.rho_min for s in st], "v", color="C3", ms=5,
            label=f"shortest leg (mean compression {h['max_compression']:.1f} % of ρ0)")
    ax.axhline(seg.rho0, ls=":", color="0.3", lw=0.9, label=f"ρ0 = {seg.rho0:g} m")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("leg length ρ [m]")
    ax.set_title(f"{g.name}: leg length vs time", fontsize=10)
    ax.grid(alpha=0.3)
    _legend_below(ax, 3)
    return fig


def _fig_duty_cycle(plt, g: _GaitData):
    h = g.metrics.headline
    fig, ax = plt.subplots(figsize=(9, 4.4))
    idx = np.arange(len(g.seg.strides))
    stance = g.metrics.column("stance_time") * 1e3
    flight = g.metrics.column("flight_time") * 1e3
    ax.bar(idx, stance, color="C1", label="stance [ms]")
    ax.bar(idx, flight, bottom=stance, color="C0", alpha=0.7, label="flight [ms]")
    ax.axhline(np.mean(stance), color="C1", ls="--", lw=1, label="mean stance")
    ax.axhline(np.mean(stance + flight), color="C0", ls="--", lw=1, label="mean stride")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))
    ax.set_xlabel("stride number")
    ax.set_ylabel("duration [ms]")
    ax.set_title(f"{g.name}: mean stance {1e3 * h['stance_time']:.1f} ms, flight {1e3 * h['flight_time']:.1f} "
                 f"ms, duty cycle {h['duty_cycle']:.3f}", fontsize=10)
    _legend_below(ax, 4)
    ax.grid(alpha=0.3, axis="y")
    return fig


_GAIT_DRAWERS = {
    "height_vs_position": _fig_height_vs_position,
    "height_vs_time": _fig_height_vs_time,
    "position_vs_time": _fig_position_vs_time,
    "leg_length": _fig_leg_length,
    "duty_cycle": _fig_duty_cycle,
}


def plot_gait(seg: RunSegmentation, metrics: GaitMetrics, directory: str | Path, targets: dict | None = None,
              on_figure: Callable[[str], None] | None = None) -> list[str]:
    """Write the five gait figures of one segmented log (see :data:`GAIT_FIGURES`).

    Parameters
    ----------
    seg : RunSegmentation
    metrics : GaitMetrics
    directory : str or pathlib.Path
        Existing folder.
    targets : dict, optional
        Figure key -> path overriding :func:`gait_figure_names` (e.g. temporary files).
    on_figure : callable, optional
        Called with each figure's key (:data:`GAIT_FIGURES`) before it is drawn (a
        progress bar).

    Returns
    -------
    list of str
        The files written.
    """
    plt = _plt()
    paths = targets or gait_figure_names(seg.log.path, directory)
    data = _GaitData.of(seg, metrics)
    out = []
    for key, drawer in _GAIT_DRAWERS.items():
        if on_figure is not None:
            on_figure(key)
        fig = drawer(plt, data)
        fig.tight_layout()
        out.append(_save(fig, Path(paths[key]), plt))
    return out


def plot_running_fit(result: RunningIdentificationResult, path: str | Path) -> str:
    """Per-stride next-apex residuals of a :class:`~.fit.RunningIdentificationResult`
    (z in mm, ydot in mm/s, and normalised), with the fitted values in the title."""
    plt = _plt()
    r = result.residuals
    rn = np.array([s["r_norm"] for s in result.strides])
    n = np.arange(len(r))
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    axes[0].plot(n, 1e3 * r[:, 0], ".", color="C0")
    axes[0].set_ylabel("apex height\nresidual [mm]")
    axes[1].plot(n, 1e3 * r[:, 1], ".", color="C1")
    axes[1].set_ylabel("apex speed\nresidual [mm/s]")
    axes[2].plot(n, rn[:, 0], ".", color="C0", label="z")
    axes[2].plot(n, rn[:, 1], ".", color="C1", label="ydot")
    axes[2].axhline(2, ls=":", color="0.4")
    axes[2].axhline(-2, ls=":", color="0.4")
    axes[2].set_ylabel("normalised\nresidual [-]")
    axes[2].set_xlabel("stride (all logs)")
    axes[2].xaxis.set_major_locator(MaxNLocator(integer=True, min_n_ticks=1))
    axes[2].legend(fontsize=8)
    for ax in axes:
        ax.axhline(0, color="0.3", lw=0.8)
        ax.grid(alpha=0.3)
    k, d = result.param("k"), result.param("d")
    fig.suptitle(f"{result.map} map: k = {k[0]:.1f} ± {k[1]:.2g} N/m, d = {d[0]:.3f} ± {d[1]:.2g} N s/m "
                 f"({result.n_strides} strides)", fontsize=10)
    fig.tight_layout()
    return _save(fig, Path(path), plt)

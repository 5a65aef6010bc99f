"""Figures of the scenarios (:mod:`slipcas.control.studies.scenarios`), laid out as the thesis'
Figs. 3.3-3.16: apex height and speed against time with the goal (one marker per apex;
the continuous hip trajectory of the adaptive run behind it), ``k_hat`` and ``d_hat``
against the true values, the non-adaptive part (or the part before the breakage)
shaded dark."""
from __future__ import annotations

import numpy as np

__all__ = ["draw"]

STYLE = {
    "nonadaptive": dict(color="#d95f02", marker="s", label="non-adaptive"),
    "aas": dict(color="#1b62a5", marker="o", label="AAS adaptive"),
    "esm": dict(color="#1b9e77", marker="^", label="ESM adaptive"),
    "exact": dict(color="#7b3294", marker="D", label="exact adaptive"),
}
SHADE = dict(color="0.55", alpha=0.35, lw=0)


def _shade(ax, res, scenario, r0):
    at = scenario.break_at()
    if at is not None:
        t_end = r0.t[min(at, len(r0.t) - 1)]
        ax.axvspan(0, t_end, **SHADE)
        ax.axvline(t_end, color="k", lw=0.8, ls=":")
    elif scenario.kind in ("adapt", "compare"):
        n = min(scenario.adapt_from(scenario.configs[0]), len(r0.t) - 1)
        ax.axvspan(0, r0.t[n], **SHADE)


def _goal_line(ax, r, col):
    # the goal of stride n is issued at apex t[n] and wanted at apex t[n+1]
    if r.n_strides == 0:
        return
    ax.step(r.t, np.r_[r.goal[0, col], r.goal[:, col]], where="pre", color="k", ls="--", lw=1.2,
            label="goal", zorder=3)


def _apex(ax, r, col, config, faint=False, **extra):
    st = dict(STYLE[config])
    kw = dict(color=st["color"], marker=st["marker"], ms=4 if faint else 5, lw=1.0 if faint else 1.4,
              label=st["label"] + extra.pop("suffix", ""), alpha=0.55 if faint else 1.0, zorder=4)
    kw.update(extra)
    ax.plot(r.t, r.X[:, col], **kw)


def _estimate(ax, r, col, config, faint=False):
    st = STYLE[config]
    ax.plot(r.t, r.p_hat[:, col], color=st["color"], marker=st["marker"], ms=4 if faint else 5,
            lw=1.0 if faint else 1.4, alpha=0.55 if faint else 1.0, label=st["label"], zorder=4,
            drawstyle="steps-post")


def _truth(ax, r, col):
    t = np.r_[r.t[:-1], r.t[-1]]
    vals = np.r_[r.p_true[:, col], r.p_true[-1, col]]
    ax.step(t, vals, where="post", color="k", lw=1.4, ls="--", label="true", zorder=3)


UNITS = ("apex height z (m)", "apex speed ydot (m/s)")
SHADE_TEXT = {"adapt": "shaded: non-adaptive strides", "compare": "shaded: non-adaptive strides",
              "breakage": "shaded: before the leg breakage", "sinusoid": "one marker per apex"}


def _lead(res) -> str:
    """The configuration drawn in front (the first adaptive one)."""
    main = [c for c in res.scenario.configs if c != "nonadaptive"]
    return main[0] if main else res.scenario.configs[0]


def _draw_sinusoid(plt, res):
    sc, runs, lead = res.scenario, res.results, _lead(res)
    r0 = runs[lead]
    fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for col, ax in enumerate(axes):
        ax.plot(r0.t[1:], r0.goal[:, col], color="k", ls="--", lw=1.0, marker="x", ms=6,
                label=f"goal (of each apex of the {STYLE[lead]['label']} run)", zorder=5)
        for c in sc.configs:
            _apex(ax, runs[c], col, c)
        ax.set_ylabel(UNITS[col])
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best", fontsize=8, ncol=3)
    axes[-1].set_xlabel("time t (s)")
    return fig


def _error_panel(ax, res, r0, what: str) -> None:
    """Tracking (``what="tracking"``) or estimation error of every configuration, log scale."""
    sc = res.scenario
    _shade(ax, res, sc, r0)
    for c in sc.configs:
        r = res.results[c]
        err = r.tracking_error() if what == "tracking" else r.estimate_error().max(axis=1)
        ax.semilogy(r.t[1:], np.maximum(err, 1e-8), color=STYLE[c]["color"], marker=STYLE[c]["marker"], ms=4,
                    label=STYLE[c]["label"])
    ax.axhline(0.01, color="k", lw=0.8, ls=":")
    ax.set_ylabel("tracking error |X - X*| / |X*| (%)" if what == "tracking" else "estimation error max(k, d) (%)")


def _apex_and_estimate_panels(axes, res, r0, ref, faint) -> None:
    """Apex height and speed (row 0) and k_hat, d_hat (row 1) of every configuration;
    ``faint(config)`` draws a configuration faded."""
    sc, runs = res.scenario, res.results
    for col in range(2):
        ax = axes[0, col]
        _shade(ax, res, sc, r0)
        _goal_line(ax, ref, col)
        for c in sc.configs:
            extra = {"suffix": " (for reference)"} if sc.kind == "adapt" and faint(c) else {}
            _apex(ax, runs[c], col, c, faint=faint(c), **extra)
        ax.set_ylabel(UNITS[col])
        ax = axes[1, col]
        _shade(ax, res, sc, r0)
        _truth(ax, ref, col)
        for c in sc.configs:
            _estimate(ax, runs[c], col, c, faint=faint(c))
        ax.set_ylabel(("k_hat (N/m)", "d_hat (N s/m)")[col])


def _draw_compare(plt, res):
    r0 = res.results[_lead(res)]
    fig, axes = plt.subplots(2, 3, figsize=(14, 7), sharex=True)
    _apex_and_estimate_panels(axes, res, r0, res.results["exact"], lambda c: c != "exact")
    _error_panel(axes[0, 2], res, r0, "tracking")
    _error_panel(axes[1, 2], res, r0, "estimation")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[0, 2].legend(loc="best", fontsize=8)
    for ax in axes[1]:
        ax.set_xlabel("time t (s)")
    return fig


def _trajectory_panel(top, res, r0, tr) -> None:
    """The continuous hip height of the lead run, its stance phases and apexes."""
    lead = _lead(res)
    _shade(top, res, res.scenario, r0)
    top.plot(tr["t"], tr["z"], color=STYLE[lead]["color"], lw=0.9, label=f"hip height, {STYLE[lead]['label']} run")
    top.plot(tr["t"], np.where(tr["stance"], tr["z"], np.nan), color="k", lw=1.6, label="stance")
    top.plot(r0.t, r0.X[:, 0], ls="none", marker=STYLE[lead]["marker"], ms=4, color=STYLE[lead]["color"],
             label="apex")
    top.set_ylabel("hip height (m)")
    lo, hi = np.nanmin(tr["z"]), np.nanmax(tr["z"])
    top.set_ylim(lo - 0.05 * (hi - lo), hi + 0.35 * (hi - lo))
    top.legend(loc="upper center", fontsize=8, ncol=3, framealpha=0.9)
    top.grid(alpha=0.3)


def _hip_trajectory(res, r0, trajectory: bool):
    """The lead run's continuous hip trajectory (None when not drawn or not computable)."""
    if not (trajectory and r0.n_strides):
        return None
    try:
        return r0.trajectory(res.model, samples=60)
    except (RuntimeError, ValueError):
        return None


def _draw_adapt(plt, res, trajectory: bool):
    sc = res.scenario
    r0 = res.results[_lead(res)]
    tr = _hip_trajectory(res, r0, trajectory)
    if tr is not None:
        fig = plt.figure(figsize=(12, 9))
        grid = fig.add_gridspec(3, 2, height_ratios=(0.7, 1, 1))
        top = fig.add_subplot(grid[0, :])
        axes = np.array([[fig.add_subplot(grid[i, j], sharex=top) for j in range(2)] for i in (1, 2)])
        _trajectory_panel(top, res, r0, tr)
    else:
        fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    _apex_and_estimate_panels(axes, res, r0, r0, lambda c: sc.kind == "adapt" and c == "nonadaptive")
    for ax in axes[1]:
        ax.set_xlabel("time t (s)")
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[1, 0].legend(loc="best", fontsize=8)
    return fig


def draw(res, path, trajectory: bool = True) -> None:
    """Draw ``res`` (a :class:`~slipcas.control.studies.scenarios.ScenarioResult`) to ``path`` (PNG).

    Parameters
    ----------
    res : ScenarioResult
    path : str or path-like
    trajectory : bool
        Draw the continuous hip height and speed of the main run behind the apex markers.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    sc = res.scenario
    if sc.kind == "sinusoid":
        fig = _draw_sinusoid(plt, res)
    elif sc.kind == "compare":
        fig = _draw_compare(plt, res)
    else:
        fig = _draw_adapt(plt, res, trajectory)
    fig.suptitle(f"{sc.name} ({sc.thesis}): {sc.title}\n{SHADE_TEXT[sc.kind]}; plant: "
                 f"{'exact map, 16 RK8 steps' if res.plant == 'exact' else 'scipy DOP853 reference'}",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

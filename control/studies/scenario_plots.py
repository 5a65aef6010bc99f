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
    runs = res.results
    main = [c for c in sc.configs if c != "nonadaptive"]
    lead = main[0] if main else sc.configs[0]
    r0 = runs[lead]
    units = ("apex height z (m)", "apex speed ydot (m/s)")
    if sc.kind == "sinusoid":
        fig, axes = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
        for col, ax in enumerate(axes):
            ax.plot(r0.t[1:], r0.goal[:, col], color="k", ls="--", lw=1.0, marker="x", ms=6,
                    label=f"goal (of each apex of the {STYLE[lead]['label']} run)", zorder=5)
            for c in sc.configs:
                _apex(ax, runs[c], col, c)
            ax.set_ylabel(units[col])
            ax.grid(alpha=0.3)
        axes[0].legend(loc="best", fontsize=8, ncol=3)
        axes[-1].set_xlabel("time t (s)")
    elif sc.kind == "compare":
        fig, axes = plt.subplots(2, 3, figsize=(14, 7), sharex=True)
        for col in range(2):
            ax = axes[0, col]
            _shade(ax, res, sc, r0)
            _goal_line(ax, runs["exact"], col)
            for c in sc.configs:
                _apex(ax, runs[c], col, c, faint=(c != "exact"))
            ax.set_ylabel(units[col])
            ax = axes[1, col]
            _shade(ax, res, sc, r0)
            _truth(ax, runs["exact"], col)
            for c in sc.configs:
                _estimate(ax, runs[c], col, c, faint=(c != "exact"))
            ax.set_ylabel(("k_hat (N/m)", "d_hat (N s/m)")[col])
        ax = axes[0, 2]
        _shade(ax, res, sc, r0)
        for c in sc.configs:
            r = runs[c]
            ax.semilogy(r.t[1:], np.maximum(r.tracking_error(), 1e-8), color=STYLE[c]["color"],
                        marker=STYLE[c]["marker"], ms=4, label=STYLE[c]["label"])
        ax.axhline(0.01, color="k", lw=0.8, ls=":")
        ax.set_ylabel("tracking error |X - X*| / |X*| (%)")
        ax = axes[1, 2]
        _shade(ax, res, sc, r0)
        for c in sc.configs:
            r = runs[c]
            err = np.maximum(r.estimate_error().max(axis=1), 1e-8)
            ax.semilogy(r.t[1:], err, color=STYLE[c]["color"], marker=STYLE[c]["marker"], ms=4,
                        label=STYLE[c]["label"])
        ax.axhline(0.01, color="k", lw=0.8, ls=":")
        ax.set_ylabel("estimation error max(k, d) (%)")
        for ax in axes.ravel():
            ax.grid(alpha=0.3)
        axes[0, 0].legend(loc="best", fontsize=8)
        axes[0, 2].legend(loc="best", fontsize=8)
        for ax in axes[1]:
            ax.set_xlabel("time t (s)")
    else:
        model = res.model
        tr = None
        if trajectory and r0.n_strides:
            try:
                tr = r0.trajectory(model, samples=60)
            except (RuntimeError, ValueError):
                tr = None
        if tr is not None:
            fig = plt.figure(figsize=(12, 9))
            grid = fig.add_gridspec(3, 2, height_ratios=(0.7, 1, 1))
            top = fig.add_subplot(grid[0, :])
            axes = np.array([[fig.add_subplot(grid[i, j], sharex=top) for j in range(2)] for i in (1, 2)])
            _shade(top, res, sc, r0)
            top.plot(tr["t"], tr["z"], color=STYLE[lead]["color"], lw=0.9,
                     label=f"hip height, {STYLE[lead]['label']} run")
            zs = np.where(tr["stance"], tr["z"], np.nan)
            top.plot(tr["t"], zs, color="k", lw=1.6, label="stance")
            top.plot(r0.t, r0.X[:, 0], ls="none", marker=STYLE[lead]["marker"], ms=4,
                     color=STYLE[lead]["color"], label="apex")
            top.set_ylabel("hip height (m)")
            lo, hi = np.nanmin(tr["z"]), np.nanmax(tr["z"])
            top.set_ylim(lo - 0.05 * (hi - lo), hi + 0.35 * (hi - lo))
            top.legend(loc="upper center", fontsize=8, ncol=3, framealpha=0.9)
            top.grid(alpha=0.3)
        else:
            fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
        for col in range(2):
            ax = axes[0, col]
            _shade(ax, res, sc, r0)
            _goal_line(ax, r0, col)
            for c in sc.configs:
                faint = sc.kind == "adapt" and c == "nonadaptive"
                _apex(ax, runs[c], col, c, faint=faint,
                      suffix=" (for reference)" if faint else "")
            ax.set_ylabel(units[col])
            ax = axes[1, col]
            _shade(ax, res, sc, r0)
            _truth(ax, r0, col)
            for c in sc.configs:
                _estimate(ax, runs[c], col, c, faint=(sc.kind == "adapt" and c == "nonadaptive"))
            ax.set_ylabel(("k_hat (N/m)", "d_hat (N s/m)")[col])
            ax.set_xlabel("time t (s)")
        for ax in axes.ravel():
            ax.grid(alpha=0.3)
        axes[0, 0].legend(loc="best", fontsize=8)
        axes[1, 0].legend(loc="best", fontsize=8)
    shade_txt = {"adapt": "shaded: non-adaptive strides", "compare": "shaded: non-adaptive strides",
                 "breakage": "shaded: before the leg breakage", "sinusoid": "one marker per apex"}[sc.kind]
    fig.suptitle(f"{sc.name} ({sc.thesis}): {sc.title}\n{shade_txt}; plant: "
                 f"{'exact map, 16 RK8 steps' if res.plant == 'exact' else 'scipy DOP853 reference'}",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)

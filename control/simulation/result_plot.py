"""Figures of a :class:`~slipcas.control.simulate.SimulationResult`: apex height and
forward speed against the goals, and the parameter estimate against the truth."""
from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from slipcas.control.simulation.loop import SimulationResult

from slipcas.figures import FIGURE_FORMATS, PlotTarget, check_figure_path, plot_to  # noqa: F401  (re-exported)  # noqa: F401  (re-exported)


def draw_result(res: "SimulationResult", fig: "Figure | list") -> None:
    """Draw the four panels of :func:`plot_result` into ``fig`` (or into a list of 4 axes)."""
    n = res.n_strides
    strides = np.arange(n + 1)
    axes = fig.subplots(4, 1, sharex=True) if hasattr(fig, "subplots") else list(fig)
    for ax in axes[1:]:
        if not ax.get_shared_x_axes().joined(ax, axes[0]):
            ax.sharex(axes[0])
    rows = [(0, "apex height z [m]", res.X[:, 0], res.goal[:, 0]),
            (1, "forward speed ẏ [m/s]", res.X[:, 1], res.goal[:, 1])]
    for ax, (i, ylabel, reached, goal) in zip(axes[:2], rows):
        ax.plot(strides, reached, "o-", ms=3, lw=1.2, color="C0", label="apex reached")
        # goal[n] is the apex wanted at X[n+1]: drawn at stride n + 1
        ax.step(strides[1:], goal, where="mid", color="k", lw=1.0, ls="--", label="goal")
        ax.set_ylabel(ylabel)
    known = np.all(np.isfinite(res.p_true), axis=1) if n else np.zeros(0, bool)
    for ax, (i, ylabel) in zip(axes[2:], [(0, "spring k [N/m]"), (1, "damping d [N s/m]")]):
        ax.plot(strides, res.p_hat[:, i], "o-", ms=3, lw=1.2, color="C1", label="estimate used")
        if np.any(known):
            # p_true[n] holds during stride n, from apex n to apex n + 1
            truth = np.where(known, res.p_true[:, i], np.nan)
            ax.stairs(truth, strides, baseline=None, color="k", lw=1.0, label="true (plant)")
        ax.set_ylabel(ylabel)
    from matplotlib.ticker import MaxNLocator

    for j, ax in enumerate(axes):
        if 0 < res.adapt_from < n:
            ax.axvline(res.adapt_from, color="0.5", lw=0.8, ls=":",
                       label=f"adapting from stride {res.adapt_from}" if j == 0 else None)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    axes[-1].set_xlabel("stride n (apex n starts stride n)")
    title = res.label or "simulation"
    title += f": {n} strides" + ("" if res.ok else f", ended early ({res.status})")
    axes[0].set_title(title, fontsize=9)
    axes[0].figure.align_ylabels(axes)


def plot_result(res: "SimulationResult", path: PlotTarget = None, figsize: tuple[float, float] = (6.4, 7.2),
                dpi: int = 130) -> Any:
    """The figure of :meth:`SimulationResult.plot` (see there): ``path`` is the target of
    :func:`slipcas.figures.plot_to` (None, a file path or matplotlib axes)."""
    return plot_to(path, lambda axes: draw_result(res, axes), panels=4, figsize=figsize, dpi=dpi,
                   layout=(4, 1))

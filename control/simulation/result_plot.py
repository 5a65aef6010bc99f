"""Figures of a :class:`~slipcas.control.simulate.SimulationResult`: apex height and
forward speed against the goals, and the parameter estimate against the truth."""
from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from slipcas.atomic import replacing
from slipcas.errors import ArgumentError

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from slipcas.control.simulation.loop import SimulationResult

#: Extensions :func:`plot_result` writes (matplotlib picks the format from them).
FIGURE_FORMATS = (".png", ".pdf", ".svg")


def check_figure_path(path) -> Path:
    """``path`` as a Path after checking, before any work, that its extension is a figure
    format and its folder exists (:class:`~slipcas.ArgumentError`, a ValueError, naming the path otherwise)."""
    p = Path(path)
    if p.suffix.lower() not in FIGURE_FORMATS:
        raise ArgumentError(f"path {str(path)!r}: the figure format is taken from the extension; use one of "
                         f"{', '.join(FIGURE_FORMATS)}")
    if not p.parent.is_dir():
        raise ArgumentError(f"path {str(path)!r}: folder {str(p.parent)!r} does not exist")
    return p


def draw_result(res: "SimulationResult", fig: "Figure") -> None:
    """Draw the four panels of :func:`plot_result` into ``fig``."""
    n = res.n_strides
    strides = np.arange(n + 1)
    axes = fig.subplots(4, 1, sharex=True)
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
    fig.align_ylabels(axes)


def plot_result(res: "SimulationResult", path=None, figsize=(6.4, 7.2), dpi: int = 130):
    """The figure of :meth:`SimulationResult.plot` (see there)."""
    target = None if path is None else check_figure_path(path)
    if target is None:
        import matplotlib.pyplot as plt  # a pyplot figure: shown by notebooks and plt.show()

        fig = plt.figure(figsize=figsize, layout="constrained")
        draw_result(res, fig)
        return fig
    from matplotlib.figure import Figure  # no pyplot state, no GUI backend needed

    fig = Figure(figsize=figsize, layout="constrained")
    draw_result(res, fig)
    with replacing(target) as tmp:
        fig.savefig(tmp, dpi=dpi)
    return str(target)

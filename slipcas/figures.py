"""One way to hand a figure to every result's ``.plot()``: a file path or matplotlib axes.

``result.plot(target=None)`` on every result class (fixed points, Floquet, continuation,
viability, basins, deadbeat tables, simulations) resolves ``target`` here:

* ``None``: a new pyplot figure is drawn and returned (for ``plt.show()`` / notebooks);
* a path (``str`` or path-like, ``.png``, ``.pdf`` or ``.svg``): the figure is drawn off
  pyplot, written all-or-nothing and the path returned (as ``str``);
* a matplotlib ``Axes``: the plot is drawn into it (a plot of several panels splits the
  axes' place in its figure into them) and the axes are returned;
* a sequence of exactly as many ``Axes`` as the plot has panels: drawn into them.

Also :func:`short_repr`, the one-line ``repr`` of results (sizes, not every array).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Sequence, TypeGuard, Union

import numpy as np

from slipcas.atomic import replacing
from slipcas.errors import ArgumentError

if TYPE_CHECKING:  # (matplotlib is imported only to draw)
    from matplotlib.axes import Axes

__all__ = ["FIGURE_FORMATS", "PlotTarget", "check_figure_path", "plot_to", "short_repr"]

FIGURE_FORMATS = (".png", ".pdf", ".svg")

#: the ``target`` of every result's ``plot``: None, a file path, an Axes or a sequence of Axes
PlotTarget = Union[None, str, "os.PathLike[str]", "Axes", Sequence["Axes"]]


def check_figure_path(path) -> Path:
    """``path`` as a Path after checking, before any work, that its extension is a figure
    format and its folder exists (:class:`~slipcas.ArgumentError`, a ValueError, naming the
    path otherwise)."""
    p = Path(path)
    if p.suffix.lower() not in FIGURE_FORMATS:
        raise ArgumentError(f"path {str(path)!r}: the figure format is taken from the extension; use one of "
                            f"{', '.join(FIGURE_FORMATS)}")
    if not p.parent.is_dir():
        raise ArgumentError(f"path {str(path)!r}: folder {str(p.parent)!r} does not exist")
    return p


def _is_axes(obj: object) -> TypeGuard[Axes]:
    try:
        from matplotlib.axes import Axes
    except ImportError:  # pragma: no cover
        return False
    return isinstance(obj, Axes)


def plot_to(target: PlotTarget, draw: Callable[[list], Any], panels: int = 1, figsize=(6.4, 4.8), dpi: int = 120,
            layout: tuple[int, int] | None = None):
    """Draw ``draw(axes)`` (a list of ``panels`` axes) on ``target`` (see the module text).

    Parameters
    ----------
    target : None, str, path-like, Axes or sequence of Axes
    draw : callable
        Draws into the list of axes it is given.
    panels : int
        Number of axes the plot needs.
    figsize : (float, float)
        Size of a new figure, inches.
    dpi : int
        Resolution of a written raster file.
    layout : (rows, cols), optional
        Arrangement of the panels (default one row).

    Returns
    -------
    Figure, str, Axes or list of Axes
        The new figure (``None``), the path written, or the axes drawn into.

    Raises
    ------
    slipcas.ArgumentError
        A path with another extension or in a missing folder, a sequence of the wrong
        number of axes, or anything else as ``target`` (before anything is drawn).
    """
    rows, cols = layout or (1, panels)
    if target is None:
        import matplotlib.pyplot as plt

        fig = plt.figure(figsize=figsize, layout="constrained")
        draw(list(np.ravel(fig.subplots(rows, cols, squeeze=False))))
        return fig
    if isinstance(target, (str, Path)) or hasattr(target, "__fspath__"):
        from matplotlib.figure import Figure  # no pyplot state, no GUI backend needed


        path = check_figure_path(target)
        fig = Figure(figsize=figsize, layout="constrained")
        draw(list(np.ravel(fig.subplots(rows, cols, squeeze=False))))
        with replacing(path) as tmp:
            fig.savefig(tmp, dpi=dpi)
        return str(path)
    if _is_axes(target):
        if panels == 1:
            draw([target])
            return target
        parent, spec = target.figure, target.get_subplotspec()
        if spec is None:
            raise ArgumentError("target: these axes are not part of a grid; give a sequence of "
                                f"{panels} axes instead")
        target.remove()
        grid = spec.subgridspec(rows, cols)
        axes = [parent.add_subplot(grid[i // cols, i % cols]) for i in range(panels)]
        draw(axes)
        return axes
    if isinstance(target, Sequence) and all(_is_axes(a) for a in target):
        if len(target) != panels:
            raise ArgumentError(f"target: this plot has {panels} panel(s); got {len(target)} axes")
        draw(list(target))
        return list(target)
    raise ArgumentError(f"target must be a file path (.png, .pdf, .svg), matplotlib axes or None, "
                        f"got {type(target).__name__}")


def _brief(v) -> str:
    if isinstance(v, np.ndarray):
        if v.size <= 3 and v.ndim <= 1:
            return np.array2string(v, precision=4, separator=", ")
        return f"<{v.dtype} array {'x'.join(map(str, v.shape))}>"
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, (list, tuple)) and len(v) > 4:
        return f"<{type(v).__name__} of {len(v)}>"
    if isinstance(v, dict) and len(v) > 4:
        return f"<dict of {len(v)} keys>"
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def short_repr(obj, fields: Sequence[str]) -> str:
    """``ClassName(field=value, ...)`` with arrays shown by shape (3 values or fewer in full)."""
    parts = [f"{f}={_brief(getattr(obj, f))}" for f in fields if hasattr(obj, f)]
    return f"{type(obj).__name__}({', '.join(parts)})"

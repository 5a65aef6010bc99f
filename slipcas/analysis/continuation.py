"""A periodic gait followed along a parameter, with its multipliers and bifurcations.

The parameter is ``k`` or ``d`` (the map's ``p``) or a control by name (``theta_td``,
``tau0``, ...). Each point is a Newton solve (:func:`find_fixed_point`) seeded by the
previous gait, extrapolated linearly. A *fold* is flagged between two points where a real
multiplier crosses +1, a *flip* where one crosses -1; a point where no gait is found is
NaN (the branch is lost, e.g. past a fold).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from slipcas.analysis.errors import NoFixedPoint
from slipcas.analysis.fixed_point import find_fixed_point
from slipcas.analysis.io import Result
from slipcas.analysis.plots import plot_continuation
from slipcas.arguments import ArrayLike
from slipcas.errors import ArgumentError
from slipcas.figures import PlotTarget, plot_to
from slipcas.maps.return_map import ReturnMap
from slipcas.models.base import as_vector
from slipcas.progress import Progress

if TYPE_CHECKING:  # (matplotlib is imported only to draw)
    from matplotlib.axes import Axes

@dataclass
class ContinuationResult(Result):
    """A gait along a parameter (SI units).

    Attributes
    ----------
    parameter : str
        ``"k"``, ``"d"`` or a control name; ``unit`` its unit.
    values : numpy.ndarray (n,)
        The parameter values.
    X : numpy.ndarray (n, 2)
        The gait's apex ``[z, ydot]`` (m, m/s); NaN where none was found.
    U : numpy.ndarray (n, 3)
        The controls at each point (with ``free``, the solved one).
    multipliers : numpy.ndarray (n, 2), complex
        Largest modulus first; NaN where no gait.
    stable : numpy.ndarray (n,), bool
    fold, flip : numpy.ndarray (n,), bool
        A real multiplier crossed +1 (fold) or -1 (flip) between this point and the
        previous one.
    residual : numpy.ndarray (n,)
        ``max|map(X) - X|`` at each point.
    model, map_kind : str
    """

    kind = "continuation"

    parameter: str
    unit: str
    values: np.ndarray
    X: np.ndarray
    U: np.ndarray
    multipliers: np.ndarray
    stable: np.ndarray
    fold: np.ndarray
    flip: np.ndarray
    residual: np.ndarray
    model: str = ""
    map_kind: str = "exact"

    def __post_init__(self):
        for name in ("values", "X", "U", "residual"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=float))
        self.multipliers = np.asarray(self.multipliers, dtype=complex)
        for name in ("stable", "fold", "flip"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=bool))

    @property
    def found(self) -> np.ndarray:
        """Points where a gait was found."""
        return np.all(np.isfinite(self.X), axis=1)

    def summary(self) -> str:
        """One line: range, points found, stability, bifurcations."""
        f = self.found
        return (f"continuation in {self.parameter} ({self.unit}) over [{self.values[0]:.6g}, {self.values[-1]:.6g}]: "
                f"{int(f.sum())}/{f.size} gaits, {int(self.stable.sum())} stable, "
                f"{int(self.fold.sum())} fold(s), {int(self.flip.sum())} flip(s)")

    def plot(self, target: PlotTarget = None, *, axes: Sequence[Axes] | None = None) -> Any:
        """Apex and multipliers against the parameter, and in the complex plane (3 panels).

        ``target``: None (a new figure, returned), a file path (.png/.pdf/.svg, written; the
        path returned) or matplotlib axes (drawn into, returned); see :func:`slipcas.figures.plot_to`.
        ``axes=`` is the older name of an axes target."""

        return plot_to(axes if target is None else target, lambda a: plot_continuation(self, axes=a), panels=3,
                       figsize=(13.0, 4.0))


def _crossings(lam_prev: np.ndarray, lam: np.ndarray, level: float) -> bool:
    """A real multiplier moved across ``level`` (+1: fold, -1: flip) between two points: the
    number of real multipliers beyond ``level`` changed. (A complex pair leaving the unit
    circle, a Neimark-Sacker point, is not flagged.)"""
    def beyond(lam):
        real = [x.real for x in lam if abs(x.imag) < 1e-9]
        return sum((x - level) * np.sign(level) > 1e-7 for x in real)  # a multiplier at the level is not beyond

    return beyond(lam_prev) != beyond(lam)


def continuation(rmap: ReturnMap, u: ArrayLike, p: ArrayLike, parameter: str, values: ArrayLike,
                 X0: ArrayLike | None = None, free: str | None = None, target: Mapping[str, float] | None = None,
                 progress: bool = False) -> ContinuationResult:
    """Follow a fixed point of ``rmap`` along ``parameter`` over ``values``.

    Parameters
    ----------
    rmap : ReturnMap
    u, p : array (3,), array (2,)
        Controls and ``[k, d]`` (N/m, N s/m); the parameter's entry is replaced by each value.
    parameter : str
        ``"k"`` (N/m), ``"d"`` (N s/m) or a control name (``model.control_names``).
    values : array (n,)
        Parameter values, in the order followed (n >= 2).
    X0 : array (2,), optional
        Apex guess at the first value (m, m/s).
    free, target
        As for :func:`find_fixed_point` (e.g. ``free="theta_td", target={"z": 1.0}``).
    progress : bool
        A progress bar.

    Raises
    ------
    ArgumentError
        Unknown parameter, bad values, or the parameter is the free control.
    NoFixedPoint
        No gait at the first value.
    """
    model = rmap.model
    names = {"k": ("p", 0, "N/m"), "d": ("p", 1, "N s/m")}
    for j, (c, unit) in enumerate(zip(model.control_names, model.control_units)):
        names[c] = ("u", j, unit)
    if parameter not in names:
        raise ArgumentError(f"parameter must be one of {list(names)}, got {parameter!r}")
    if free is not None and parameter == free:
        raise ArgumentError(f"parameter {parameter!r} cannot also be the free control")
    try:
        vals = np.asarray(values, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ArgumentError(f"values must be numbers, got {values!r}") from None
    if vals.size < 2 or not np.all(np.isfinite(vals)):
        raise ArgumentError(f"values must be at least 2 finite numbers, got {vals.size}")
    u = as_vector("u", u, 3, model.control_names)
    p = as_vector("p", p, 2, ("k", "d"))
    where, idx, unit = names[parameter]
    n = vals.size
    X = np.full((n, 2), np.nan)
    U = np.full((n, 3), np.nan)
    lam = np.full((n, 2), np.nan, dtype=complex)
    stable = np.zeros(n, bool)
    fold = np.zeros(n, bool)
    flip = np.zeros(n, bool)
    res = np.full(n, np.nan)
    bar = Progress(n, label=f"continuation in {parameter}", enabled=progress)
    guess_X = None if X0 is None else as_vector("X0", X0, 2, ("z", "ydot"))
    guess_u = u.copy()
    prev = None  # (X, u) of the last two found points for extrapolation
    for i, v in enumerate(vals):
        uu, pp = guess_u.copy(), p.copy()
        (uu if where == "u" else pp)[idx] = v
        try:
            fp = find_fixed_point(rmap, uu, pp, X0=guess_X, free=free, target=target)
        except NoFixedPoint:
            if i == 0:
                raise
            bar.update()
            continue
        except ArgumentError as exc:
            raise ArgumentError(f"at {parameter}={v:g} {unit}: {exc}") from None
        X[i], U[i], lam[i], stable[i], res[i] = fp.X, fp.u, fp.multipliers, fp.stable, fp.residual
        if i > 0 and np.all(np.isfinite(lam[i - 1])):
            fold[i] = _crossings(lam[i - 1], lam[i], 1.0)
            flip[i] = _crossings(lam[i - 1], lam[i], -1.0)
        # next guess: linear extrapolation from the last two found points
        if prev is not None and i + 1 < n and prev[0] == i - 1:
            w = (vals[i + 1] - v) / (v - vals[i - 1])
            guess_X = fp.X + w * (fp.X - prev[1])
            guess_u = fp.u + w * (fp.u - prev[2])
        else:
            guess_X, guess_u = fp.X.copy(), fp.u.copy()
        prev = (i, fp.X.copy(), fp.u.copy())
        bar.update()
    bar.close()
    return ContinuationResult(parameter=parameter, unit=unit, values=vals, X=X, U=U, multipliers=lam, stable=stable,
                              fold=fold, flip=flip, residual=res, model=model.name, map_kind=rmap.kind)

"""Periodic gaits: fixed points ``X = map(X, u, p)`` of the apex return map.

For fixed controls ``u`` the unknowns are the apex ``X = [z, ydot]``; with one control
``free`` the unknowns are ``[z, ydot, u_free]`` and the extra equation ``X[target] =
value`` picks one gait of a family (the conservative SLIP, ``d = 0``, has a one-parameter
family of gaits, one per energy, and its apex map has the multiplier 1).

The equations are solved by Newton's method with the map's AD Jacobians
(:meth:`slipcas.maps.return_map.ReturnMap.jacobian_eval`) and a backtracking line search; a
failed stride inside the search halves the step.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from slipcas.analysis.errors import NoFixedPoint
from slipcas.analysis.io import Result
from slipcas.analysis.plots import plot_multipliers
from slipcas.arguments import ArrayLike
from slipcas.errors import ArgumentError, Status
from slipcas.figures import PlotTarget, plot_to
from slipcas.maps.return_map import ReturnMap
from slipcas.models.base import as_vector

if TYPE_CHECKING:  # (matplotlib is imported only to draw)
    from matplotlib.axes import Axes

STATE_NAMES = ("z", "ydot")
#: Newton stops when ``max|map(X) - X|`` (m, m/s) and the target error fall below this
TOLERANCE = 1e-10
MAX_ITER = 60


@dataclass
class FixedPoint(Result):
    """A periodic gait of the apex map (SI units).

    Attributes
    ----------
    X : numpy.ndarray (2,)
        The apex ``[z, ydot]`` (m, m/s) with ``map(X, u, p) = X``.
    u : numpy.ndarray (3,)
        The controls (``model.control_names``); with ``free``, the solved value in it.
    p : numpy.ndarray (2,)
        ``[k, d]`` (N/m, N s/m).
    J_X : numpy.ndarray (2, 2)
        ``d map / d X`` at the gait (AD), the monodromy matrix of the apex map.
    multipliers : numpy.ndarray (2,), complex
        Eigenvalues of ``J_X`` (the Floquet multipliers of the apex map), largest modulus
        first.
    stable : bool
        ``max |multiplier| < 1`` (asymptotically stable; a multiplier 1 is not).
    residual : float
        ``max |map(X, u, p) - X|`` at the solution (m or m/s).
    iterations : int
        Newton iterations.
    model : str
        The model's name; ``kind`` the map (``"exact"`` or ``"approx"``).
    free : str or None
        The control solved for, if any; ``target`` the apex value it met.
    """

    kind = "fixed_point"

    X: np.ndarray
    u: np.ndarray
    p: np.ndarray
    J_X: np.ndarray
    multipliers: np.ndarray
    stable: bool
    residual: float
    iterations: int = 0
    model: str = ""
    map_kind: str = "exact"
    free: str | None = None
    target: dict | None = None

    def __post_init__(self):
        for name in ("X", "u", "p", "J_X"):
            setattr(self, name, np.asarray(getattr(self, name), dtype=float))
        self.multipliers = np.asarray(self.multipliers, dtype=complex)
        self.stable = bool(self.stable)
        self.residual = float(self.residual)
        self.iterations = int(self.iterations)

    def summary(self) -> str:
        """One line: the gait, its multipliers and stability."""
        mult = ", ".join(_complex_text(m) for m in self.multipliers)
        return (f"fixed point z={self.X[0]:.10g} m, ydot={self.X[1]:.10g} m/s; u={np.round(self.u, 10).tolist()}; "
                f"multipliers [{mult}] ({'stable' if self.stable else 'not stable'}); "
                f"residual {self.residual:.2e}")

    def plot(self, target: PlotTarget = None, *, ax: Axes | None = None) -> Any:
        """The multipliers in the complex plane with the unit circle.

        ``target``: None (a new figure, returned), a file path (.png/.pdf/.svg, written; the
        path returned) or matplotlib axes (drawn into, returned); see :func:`slipcas.figures.plot_to`.
        ``ax=`` is the older name of an axes target."""

        return plot_to(ax if target is None else target,
                       lambda a: plot_multipliers([self.multipliers], ax=a[0], title=self.summary().split(";")[0]),
                       figsize=(4.8, 4.5))


def _complex_text(m: complex) -> str:
    if abs(m.imag) < 1e-12:
        return f"{m.real:.8g}"
    return f"{m.real:.6g}{m.imag:+.6g}j"


def sorted_multipliers(J: np.ndarray) -> np.ndarray:
    """Eigenvalues of ``J``, largest modulus first."""
    lam = np.linalg.eigvals(np.asarray(J, dtype=float))
    return lam[np.argsort(-np.abs(lam), kind="stable")]


def _check_target(model, free, target) -> tuple[int | None, list[int], list[float]]:
    if free is None:
        if target is not None:
            raise ArgumentError("target needs a free control (free=...) to meet it")
        return None, [], []
    names = list(model.control_names)
    if not isinstance(free, str) or free not in names:
        raise ArgumentError(f"free must be one of {names}, got {free!r}")
    j = names.index(free)
    if not isinstance(target, Mapping) or not 1 <= len(target) <= 2:
        raise ArgumentError(f"with free={free!r}, target must give the apex value(s) to meet, e.g. {{'z': 1.2}}, "
                            f"got {target!r}")
    idx, vals = [], []
    for key, value in target.items():
        if key not in STATE_NAMES:
            raise ArgumentError(f"target must name 'z' (m) or 'ydot' (m/s), got {key!r}")
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ArgumentError(f"target[{key!r}] must be a real number, got {value!r}") from None
        if not math.isfinite(value) or value <= 0:
            raise ArgumentError(f"target[{key!r}] must be positive and finite, got {value}")
        idx.append(STATE_NAMES.index(key))
        vals.append(value)
    return j, idx, vals


def _residual(rmap, w, u, p, j, idx, vals):
    """Residual and its Jacobian of the unknowns ``w`` ([X] or [X, u_j])."""
    X = w[:2]
    uu = u.copy()
    if j is not None:
        uu[j] = w[2]
    if not (X[0] > 0 and abs(uu[0]) < math.pi / 2 and np.all(np.isfinite(w))):
        return None, None, uu
    wrt = ("X", "u") if j is not None else ("X",)
    try:
        out = rmap.jacobian_eval(X, uu, p, wrt)
    except ArgumentError:
        return None, None, uu
    if out["status"] != Status.OK or not np.all(np.isfinite(out["X_next"])):
        return None, None, uu
    r = out["X_next"] - X
    A = out["J_X"] - np.eye(2)
    if j is not None:
        A = np.hstack([A, out["J_u"][:, [j]]])
        for i, v in zip(idx, vals):
            row = np.zeros((1, 3))
            row[0, i] = 1.0
            A = np.vstack([A, row])
            r = np.append(r, X[i] - v)
    return r, A, uu


def _newton(rmap, w, u, p, j, idx, vals, tol, max_iter):
    r, A, uu = _residual(rmap, w, u, p, j, idx, vals)
    if r is None:
        return None, math.inf, 0
    norm = np.max(np.abs(r))
    for it in range(1, max_iter + 1):
        if norm <= tol:
            return w, norm, it - 1
        # Gauss-Newton (least squares, minimum-norm step): a square regular system is plain
        # Newton; the conservative SLIP's family of gaits (a singular J_X - I) and a target
        # of both apex values (more equations than unknowns) are handled alike
        dw = -np.linalg.lstsq(A, r, rcond=1e-12)[0]
        if not np.all(np.isfinite(dw)):
            break
        alpha, accepted = 1.0, False
        while alpha > 1e-6:
            w_new = w + alpha * dw
            r_new, A_new, _ = _residual(rmap, w_new, u, p, j, idx, vals)
            if r_new is not None and np.max(np.abs(r_new)) < (1 - 1e-4 * alpha) * norm + 1e-15:
                w, r, A, norm, accepted = w_new, r_new, A_new, np.max(np.abs(r_new)), True
                break
            alpha *= 0.5
        if not accepted:
            break
    return (w if norm <= tol else None), norm, max_iter


def _seeds(model, X0) -> list[np.ndarray]:
    if X0 is not None:
        return [as_vector("X0", X0, 2, STATE_NAMES)]
    r = model.ranges
    (z_lo, z_hi), (ydot_lo, ydot_hi) = r["z"], r["ydot"]
    zs = np.linspace(z_lo, z_hi, 3)
    ys = np.linspace(ydot_lo, ydot_hi, 3)
    mid = [np.array([zs[1], ys[1]])]
    return mid + [np.array([z, y]) for z in zs for y in ys if not (z == zs[1] and y == ys[1])]


def find_fixed_point(rmap: ReturnMap, u: ArrayLike, p: ArrayLike, X0: ArrayLike | None = None,
                     free: str | None = None, target: Mapping[str, float] | None = None,
                     tol: float = TOLERANCE, max_iter: int = MAX_ITER) -> FixedPoint:
    """A periodic gait of the apex map for controls ``u`` and parameters ``p``.

    Parameters
    ----------
    rmap : ReturnMap
        ``model.map(kind, backend)``.
    u : array (3,)
        Controls (``model.control_names``, SI); with ``free`` the named entry is the
        initial guess of the solved control.
    p : array (2,)
        ``[k, d]`` (N/m, N s/m).
    X0 : array (2,), optional
        Initial apex guess ``[z, ydot]`` (m, m/s). Default: the middle of
        ``model.ranges``, then a 3 x 3 grid over them.
    free : str, optional
        A control name (e.g. ``"theta_td"``) solved for, so that the gait meets ``target``.
    target : dict, optional
        ``{"z": value}`` (m) and/or ``{"ydot": value}`` (m/s): the apex value(s) the gait
        has. The conservative SLIP (``d = 0``) has a gait for every apex, so there give
        both values (the free angle makes that apex periodic).
    tol : float
        Newton tolerance on ``max|map(X) - X|`` (m, m/s) and the target error.
    max_iter : int
        Newton iterations per seed.

    Returns
    -------
    FixedPoint

    Raises
    ------
    ArgumentError
        A ``ValueError`` for bad ``u``, ``p``, ``X0``, ``free`` or ``target``.
    NoFixedPoint
        Newton converged from no seed (the message gives the best residual).
    """
    model = rmap.model
    u = as_vector("u", u, 3, model.control_names)
    p = as_vector("p", p, 2, ("k", "d"))
    j, idx, vals = _check_target(model, free, target)
    seeds = _seeds(model, X0)
    if X0 is not None:
        model.check_arguments(seeds[0], u, p)
    best_norm, best_X = math.inf, None
    for X in seeds:
        w = X.copy() if j is None else np.append(X, u[j])
        for i, v in zip(idx, vals):
            w[i] = v
        sol, norm, it = _newton(rmap, w, u, p, j, idx, vals, tol, max_iter)
        if sol is not None:
            return _result(rmap, sol, u, p, j, free, target, it)
        if norm < best_norm:
            best_norm, best_X = norm, X
    where = "every seed's stride failed" if best_X is None else (
        f"best residual {best_norm:.3g} from the seed z={best_X[0]:.4g} m, ydot={best_X[1]:.4g} m/s")
    raise NoFixedPoint(
        f"no fixed point of the {model.name} {rmap.kind} map for u={u.tolist()}, p={p.tolist()}"
        f"{'' if free is None else f' with {free} free to meet {dict(target or {})}'}: Newton did not converge "
        f"to {tol:g} ({where})"
    )


def _result(rmap, w, u, p, j, free, target, iterations) -> FixedPoint:
    X = w[:2].copy()
    uu = u.copy()
    if j is not None:
        uu[j] = w[2]
    out = rmap.jacobian_eval(X, uu, p, ("X",))
    J = out["J_X"]
    lam = sorted_multipliers(J)
    return FixedPoint(
        X=X, u=uu, p=p.copy(), J_X=J, multipliers=lam, stable=bool(np.max(np.abs(lam)) < 1 - 1e-9),
        residual=float(np.max(np.abs(out["X_next"] - X))), iterations=iterations, model=rmap.model.name,
        map_kind=rmap.kind, free=free, target=None if target is None else {k: float(v) for k, v in target.items()},
    )


def replace(fp: FixedPoint, **changes: Any) -> FixedPoint:
    """A copy of ``fp`` with fields changed (``dataclasses.replace``)."""
    return dataclasses.replace(fp, **changes)

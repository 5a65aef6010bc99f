"""Plants for :func:`slipcas.control.simulate`: callables ``(X, u) -> X_next``.

A plant is anything with that call; these helpers wrap a model's exact map or the
independent scipy stride (:mod:`slipcas.maps.reference`) with true parameters that may change
at a given stride (a leg breakage, thesis Figs. 3.6, 3.9, 3.13, 3.16). They also expose
what :func:`~slipcas.control.simulate` records when present: ``p`` (true parameters of
the next stride) and ``last`` (event times of the latest stride).
:class:`RobotPlant` (:mod:`slipcas.control.simulation.robot`) is the thesis robot: leg mass,
torque limit, servo error and a measured apex (:class:`Encoder`, :class:`ApexNoise`).
"""
from __future__ import annotations

import numpy as np

from slipcas.arguments import ArrayLike
from slipcas.control.simulation.robot import ApexNoise, Encoder, RobotPlant
from slipcas.errors import ArgumentError
from slipcas.maps.reference import reference_stride
from slipcas.maps.return_map import ReturnMap
from slipcas.models.base import HopperModel, as_vector
from slipcas.vocabulary import renamed_argument

__all__ = ["ModelPlant", "MapPlant", "plant_from_model", "RobotPlant", "Encoder", "ApexNoise"]


#: the simulators a :class:`ModelPlant` can run
PLANT_KINDS = ("exact", "reference")


class ModelPlant:
    """A simulated hopper with true parameters ``p_true`` (N/m, N s/m).

    Parameters
    ----------
    model : HopperModel
        :class:`~slipcas.Slip` or :class:`~slipcas.TdSlip`.
    p_true : array (2,)
        True ``[k, d]`` until ``change_at``.
    change_at : int, optional
        Index of the first stride (0-based, counted from construction or :meth:`reset`)
        that runs with ``p_after``.
    p_after : array (2,), optional
        True ``[k, d]`` from ``change_at`` on.
    kind : {"exact", "reference"}
        ``"exact"``: the model's exact CasADi map with ``steps`` RK8 steps per stance
        segment; ``"reference"``: :func:`slipcas.maps.reference.reference_stride` (scipy DOP853,
        Cartesian coordinates, shares no code with the maps; about 10x slower).
    steps : int, optional
        Steps of the exact map (default: the map's default, which is also the ESM
        predictor's discretisation; pass e.g. 16 so identification is no inverse crime).
    method : str, optional
        Deprecated name of ``kind`` (one release, with a ``DeprecationWarning``).

    Attributes
    ----------
    n : int
        Strides run so far.
    p : numpy.ndarray (2,)
        True parameters of the next stride.
    last : dict
        Event times (s) of the latest stride: ``t_td`` (apex to touchdown), ``t_b``,
        ``t_lo`` (from touchdown), ``t_stride`` (apex to apex).

    Raises
    ------
    slipcas.StepError
        From a call, when the stride cannot complete (a fall); ``ValueError`` for
        invalid controls.
    """

    def __init__(self, model: HopperModel, p_true: ArrayLike, change_at: int | None = None,
                 p_after: ArrayLike | None = None, kind: str = "exact", steps: int | None = None,
                 method: str | None = None):
        if method is not None:
            renamed_argument("ModelPlant", "method", "kind")
            kind = method
        if kind not in PLANT_KINDS:
            raise ArgumentError(f"kind must be 'exact' or 'reference', got {kind!r}")
        self.model = model
        self.p_before = as_vector("p_true", p_true, 2, ("k", "d"))
        if (change_at is None) != (p_after is None):
            raise ValueError("change_at and p_after must be given together")
        self.change_at = None if change_at is None else int(change_at)
        self.p_after = None if p_after is None else as_vector("p_after", p_after, 2, ("k", "d"))
        self.kind = kind
        self.steps = steps
        self.n = 0
        self.last: dict = {}
        if kind == "exact":
            model.exact_map(steps=steps)  # build now, not inside the first stride

    def __repr__(self) -> str:
        extra = "" if self.change_at is None or self.p_after is None else f", change_at={self.change_at}, p_after={self.p_after.tolist()}"
        return (f"ModelPlant({self.model!r}, p_true={self.p_before.tolist()}{extra}, kind={self.kind!r}, "
                f"steps={self.steps!r})")

    def params_at(self, n: int) -> np.ndarray:
        """True ``[k, d]`` of stride ``n``."""
        if self.change_at is not None and self.p_after is not None and n >= self.change_at:
            return self.p_after.copy()
        return self.p_before.copy()

    @property
    def p(self) -> np.ndarray:
        return self.params_at(self.n)

    def reset(self) -> None:
        """Start counting strides from 0 again."""
        self.n = 0
        self.last = {}

    def __call__(self, X: ArrayLike, u: ArrayLike) -> np.ndarray:
        p = self.p
        if self.kind == "exact":
            out = self.model.evaluate(X, u, p, steps=self.steps) if self.steps else self.model.evaluate(X, u, p)
            self.last = {k: getattr(out, k) for k in ("t_td", "t_b", "t_lo", "t_stride")}
            X_next = out.X_next
        else:
            X, u, p = self.model.check_arguments(X, u, p)
            r = reference_stride(self.model, X, u, p)
            self.last = {"t_td": r.t_td, "t_b": r.t_b, "t_lo": r.t_lo, "t_stride": r.t_stride}
            X_next = r.X_next
        self.n += 1
        return np.array(X_next, dtype=float)


class MapPlant:
    """A return map as a plant: ``plant(X, u) = return_map.step(X, u, p_true)``.

    Parameters
    ----------
    return_map : ReturnMap
        ``model.map(...)``; its ``step`` raises :class:`slipcas.StepError` for a failed stride.
    p_true : array (2,)
        True ``[k, d]`` (N/m, N s/m), also reported as :attr:`p`.
    """

    def __init__(self, return_map: ReturnMap, p_true: ArrayLike):
        self.map = return_map
        self.p = np.asarray(p_true, dtype=float)

    def __repr__(self) -> str:
        return f"MapPlant({self.map!r}, p_true={self.p.tolist()})"

    def __call__(self, X: ArrayLike, u: ArrayLike) -> np.ndarray:
        return self.map.step(X, u, self.p)


def plant_from_model(model: HopperModel, p_true: ArrayLike, change_at: int | None = None,
                     p_after: ArrayLike | None = None, kind: str = "exact",
                     steps: int | None = None, method: str | None = None) -> ModelPlant:
    """A :class:`ModelPlant` (see there for the parameters)."""
    if method is not None:
        renamed_argument("plant_from_model", "method", "kind")
        kind = method
    return ModelPlant(model, p_true, change_at=change_at, p_after=p_after, kind=kind, steps=steps)


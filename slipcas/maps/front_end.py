"""The numeric front end of a model: checked numbers in, a stride (or a
:class:`~slipcas.StepError`) out, over the model's cached CasADi maps.

:class:`NumericFrontEnd` is a base class of :class:`~slipcas.models.base.HopperModel`: every
model has ``check_arguments``, ``evaluate``, ``step`` and ``trajectory``. The model-specific
control checks stay on the model (its ``_check_controls`` hook).
"""
from __future__ import annotations

import math
from typing import Any, Callable, ClassVar

import numpy as np

from slipcas.arguments import ArrayLike, as_vector, check_parameters
from slipcas.errors import ArgumentError, Status, error_for_status
from slipcas.maps.outputs import StrideResult
from slipcas.maps.trajectory import stride_trajectory
from slipcas.vocabulary import resolve_kind

__all__ = ["NumericFrontEnd"]


class NumericFrontEnd:
    """Numeric evaluation of a model's maps (needs the model's ``control_names``,
    ``_check_controls``, ``exact_map`` and ``approx_map``)."""

    control_names: ClassVar[tuple[str, str, str]]
    _check_controls: Callable[[np.ndarray], None]
    #: the model's map builders (``kind``-specific keywords; return casadi Functions)
    exact_map: Callable[..., Any]
    approx_map: Callable[..., Any]

    def check_arguments(self, X: ArrayLike, u: ArrayLike, p: ArrayLike):
        """Validate numeric arguments; return them as float arrays.

        Raises
        ------
        ArgumentError
            A ``ValueError`` naming the argument: wrong size, NaN/Inf, ``k <= 0``, ``d < 0``,
            ``z <= 0``, a leg angle outside (-pi/2, pi/2), and model-specific limits.
        """
        X = as_vector("X", X, 2, ("z", "ydot"))
        u = as_vector("u", u, 3, self.control_names)
        p = as_vector("p", p, 2, ("k", "d"))
        if X[0] <= 0:
            raise ArgumentError(f"X[z] (apex height, m) must be positive, got {X[0]}")
        check_parameters(p[0], p[1])
        if not -math.pi / 2 < u[0] < math.pi / 2:
            raise ArgumentError(f"u[theta_td] (rad) must lie in (-pi/2, pi/2), got {u[0]}")
        self._check_controls(u)
        return X, u, p

    def evaluate(self, X: ArrayLike, u: ArrayLike, p: ArrayLike, kind: str = "exact",
                 approx: bool | None = None, **options) -> StrideResult:
        """Evaluate a map numerically.

        Parameters
        ----------
        X : array (2,)
            Apex state ``[z, ydot]`` (m, m/s).
        u : array (3,)
            Controls (see ``control_names``).
        p : array (2,)
            ``[k, d]`` (N/m, N s/m).
        kind : {"exact", "approx"}
            Which map: the exact map (ESM) or the approximate analytic one (AAS).
        approx : bool, optional
            Deprecated spelling of ``kind="approx"``.
        **options
            Options of that map (:meth:`~slipcas.maps.factory.MapFactory.map_options`).

        Returns
        -------
        StrideResult
            Every output of the map by name (:mod:`slipcas.maps.outputs`).

        Raises
        ------
        ValueError
            For bad arguments (naming them).
        StepError
            The subclass of the map's status for a stride that cannot complete.
        """
        kind = resolve_kind(kind, approx)
        X, u, p = self.check_arguments(X, u, p)
        f = self.approx_map(**options) if kind == "approx" else self.exact_map(**options)
        res = StrideResult.from_outputs(f(X=X, u=u, p=p))
        if res.status != Status.OK or not np.all(np.isfinite(res.X_next)):
            values = {"z": X[0], "ydot": X[1]}
            values.update({n: v for n, v in zip(self.control_names, u)})
            values.update({"k": p[0], "d": p[1]})
            raise error_for_status(int(res.status) or Status.SOLVER_FAILED, values)
        return res

    def step(self, X: ArrayLike, u: ArrayLike, p: ArrayLike, approx: bool | None = None,
             kind: str = "exact") -> np.ndarray:
        """The next apex ``[z, ydot]`` (m, m/s) after one stride.

        Parameters
        ----------
        X : array (2,)
            Apex state ``[z, ydot]`` (m, m/s).
        u : array (3,)
            Controls (see ``control_names``).
        p : array (2,)
            ``[k, d]`` (N/m, N s/m).
        approx : bool, optional
            ``True``: the approximate analytic map (same as ``kind="approx"``; kept
            because the conventions name it).
        kind : {"exact", "approx"}
            Which map.
        """
        if approx is not None:  # the documented public spelling: no warning here
            kind = "approx" if approx else "exact"
        return self.evaluate(X, u, p, kind=kind).X_next

    def trajectory(self, X: ArrayLike, u: ArrayLike, p: ArrayLike, samples: int = 200) -> dict:
        """Dense samples of one exact stride, apex to apex, for plots.

        Returns a dict of arrays ``t`` (s from the first apex), ``y``, ``z`` (m,
        hip position with the first apex at ``y = 0``), ``ydot``, ``zdot`` (m/s),
        ``phase`` (``"flight"`` / ``"stance"``) and the scalar event times.
        """
        return stride_trajectory(self, X, u, p, samples=samples)

"""The exported controller, built for the host, as a controller of
:func:`slipcas.control.simulate`: the same C a robot runs (in either precision), driven
from the Python loop against any plant (:class:`~slipcas.control.plants.RobotPlant`).

:class:`ExportedController` calls the ``*_eval`` functions of a
:class:`~slipcas.codegen.native.NativeExport` the way a firmware does:

``"aas"``
    ``deadbeat`` at each apex on the current estimate, ``adaptive_update`` after each
    stride (the AAS controller of :meth:`AdaptiveController.from_config` ``"aas"``).
``"exact"``
    ``exact_deadbeat`` at the first apex, then ``exact_step`` at every apex: the update
    from the last stride with the exact predictor, then the exact deadbeat warm-started
    from the last stride's unknowns (``"exact"``). The estimate of a stride is therefore
    updated at the next apex, as on the robot; :attr:`p` is the estimate the next control
    uses.

Every status is recorded (:attr:`statuses`); a non-zero deadbeat status keeps the last
good control, as docs/firmware.rst tells a firmware to do.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from slipcas.arguments import as_vector, check_parameters
from slipcas.codegen.native import NativeExport

__all__ = ["ExportedController"]


class ExportedController:
    """An exported controller in the loop.

    Parameters
    ----------
    native : NativeExport
        A host build of an export with ``deadbeat`` and ``adaptive_update`` (``"aas"``) or
        ``exact_deadbeat`` and ``exact_step`` (``"exact"``).
    model : HopperModel
        The model of the export (names the controls; not evaluated).
    p0 : array (2,)
        Initial estimate ``[k (N/m), d (N s/m)]``.
    kind : {"aas", "exact"}
    bounds : ((k_min, k_max), (d_min, d_max)), optional
        Box of the estimate (default the controller's: ``k`` in ``[0.01 k0, 100 k0]``,
        ``d`` in ``[0, 100 max(d0, 1)]``).

    Attributes
    ----------
    statuses : list of dict
        Per call: ``{"stride": n, "function": key, "status": code}``.
    """

    def __init__(self, native: NativeExport, model, p0: Sequence[float], kind: str = "exact",
                 bounds: Sequence[Sequence[float]] | None = None):
        if kind not in ("aas", "exact"):
            raise ValueError(f"kind must be 'aas' or 'exact', got {kind!r}")
        need = ("deadbeat", "adaptive_update") if kind == "aas" else ("exact_deadbeat", "exact_step")
        missing = [k for k in need if k not in native.exports]
        if missing:
            raise ValueError(f"the export has no {', '.join(missing)} (needed by the {kind} controller)")
        p0 = as_vector("p0", p0, 2, ("k", "d"))
        check_parameters(*p0, name="p0")
        self.native, self.model, self.kind = native, model, kind
        if bounds is None:
            bounds = ((0.01 * p0[0], 100 * p0[0]), (0.0, 100 * max(p0[1], 1.0)))
        b = np.asarray(bounds, dtype=float)
        self._bounds = [b[0, 0], b[1, 0], b[0, 1], b[1, 1]]  # column-major [k_min, d_min, k_max, d_max]
        self._p = p0.copy()
        n_v = next(p.size for p in native.exports["exact_deadbeat"].inputs if p.name == "v_prev") \
            if kind == "exact" else 0
        self._v = np.full(n_v, math.nan)
        self._last: tuple[np.ndarray, np.ndarray] | None = None
        self._u_good: np.ndarray | None = None
        self._stride = 0
        self.statuses: list[dict] = []
        self.last_control: dict = {"status": "none", "message": ""}

    @property
    def p(self) -> np.ndarray:
        """The estimate the next control uses, ``[k (N/m), d (N s/m)]``."""
        return self._p.copy()

    def _record(self, key: str, status: int) -> None:
        self.statuses.append({"stride": self._stride, "function": key, "status": int(status)})

    def control(self, X: Sequence[float], X_goal: Sequence[float]) -> np.ndarray:
        """The control for the stride from apex ``X`` to the goal ``X_goal`` (m, m/s)."""
        X, Xg = np.asarray(X, dtype=float), np.asarray(X_goal, dtype=float)
        if self.kind == "aas":
            (u,), s = self.native.call("deadbeat", X, Xg, self._p)
            self._record("deadbeat", s)
        elif self._last is None:
            (u, v), s = self.native.call("exact_deadbeat", X, Xg, self._p, self._v)
            self._record("exact_deadbeat", s)
            self._v = v
        else:
            X_last, u_last = self._last
            (u, p_new, upd, v), s = self.native.call("exact_step", X, Xg, X_last, u_last, self._p, self._bounds,
                                                      self._v)
            self._record("exact_step", s)
            self._record("exact_step.update", int(upd[0]))
            self._p, self._v = p_new, v
        if s == 0:
            self._u_good = u
            self.last_control = {"status": "ok", "message": ""}
        elif self._u_good is not None:  # keep the last good control
            u = self._u_good
            self.last_control = {"status": "kept last control", "message": f"status {s}"}
        else:
            raise RuntimeError(f"the exported deadbeat failed with status {s} on the first stride")
        return np.asarray(u, dtype=float)

    def observe(self, X: Sequence[float], u: Sequence[float], X_next: Sequence[float]) -> None:
        """After a stride: ``adaptive_update`` (``"aas"``), or keep ``X``, ``u`` for the next
        ``exact_step`` (``"exact"``)."""
        X, u, Xn = (np.asarray(a, dtype=float) for a in (X, u, X_next))
        if self.kind == "aas":
            outs, s = self.native.call("adaptive_update", X, u, Xn, self._p, self._bounds)
            self._record("adaptive_update", s)
            self._p = outs[0]
        else:
            self._last = (X, u)
        self._stride += 1

"""Once-per-step adaptive control (thesis section 3.1, eqs. (3.4)-(3.8)).

:class:`AdaptiveController` keeps an estimate ``p_hat = [k_hat, d_hat]`` (N/m, N s/m).
Each stride it

1. returns the deadbeat control of the chosen map for the current estimate
   (:meth:`AdaptiveController.control`, eq. (3.1));
2. after the stride, compares the measured apex with the predictor's
   ``e = X_next - g(X, u, p_hat)`` (3.4) and moves the estimate by
   ``p_hat <- p_hat + K_e inv(dg/dp) e`` (3.8) (:meth:`AdaptiveController.observe`).

The Jacobian ``dg/dp`` comes from CasADi's AD of the predictor map (exact for the
discretised map), in one Function ``(X, u, p) -> (X_pred, J, valid)`` built once per
model and map and cached on the model; it runs as compiled C or on the CasADi VM as
:func:`slipcas.backends.evaluator` decides (see ``compiled``).

The update is guarded: a non-finite measurement, a failed prediction or a non-finite
Jacobian skip it; an ill-conditioned Jacobian (in relative units, ``J diag(p_hat)``)
switches to a damped least-squares step; the step is capped relative to ``p_hat`` and the
result is clipped to physical bounds. Every call returns an :class:`UpdateInfo` saying
which of these happened, so ``p_hat`` never becomes NaN. The law and its guards exist
once, as a CasADi Function in :mod:`slipcas.control.adaptive.update_law`: :meth:`observe` calls the
predictor, then evaluates that Function (compiled C when the predictor is compiled and
compiling is allowed, else the VM) and maps its status code to the text of :attr:`UpdateInfo.status`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from slipcas.arguments import ArrayLike, check_parameters
from slipcas.backends.evaluation import Evaluator, evaluator
from slipcas.control.adaptive.estimators import ESTIMATOR_STATUS_TEXT, CovarianceEstimator, check_estimator
from slipcas.control.adaptive.update_law import (  # noqa: F401  (re-exported: the names of this module's API)
    DAMPED,
    DEFAULT_MAP_OPTIONS,
    DISABLED,
    SKIP_JACOBIAN,
    SKIP_MEASUREMENT,
    SKIP_PREDICTION,
    STATUS_TEXT,
    UPDATED,
    check_bounds,
    check_predictor,
    check_settings,
    default_bounds,
    packed_law_function,
    predictor_function,
)
from slipcas.control.deadbeat.limits import DeadbeatLimits
from slipcas.control.deadbeat.solver import Deadbeat, InfeasibleGoal, warm_guess
from slipcas.control.simulation.outcome import FAILED, deadbeat_step
from slipcas.errors import ArgumentError
from slipcas.models.base import HopperModel, as_vector
from slipcas.vocabulary import Compiled, check_compiled, renamed_argument

__all__ = ["AdaptiveController", "CONFIGURATIONS", "UpdateInfo", "predictor_function", "warm_factor"]

#: The study configurations: name -> (predictor, deadbeat map, adapt).
CONFIGURATIONS: dict[str, tuple[str, str, bool]] = {
    "nonadaptive": ("approx", "approx", False),
    "aas": ("approx", "approx", True),
    "esm": ("exact", "approx", True),
    "exact": ("exact", "exact", True),
}
#: one-line descriptions of :data:`CONFIGURATIONS`
CONFIG_LABELS: dict[str, str] = {
    "nonadaptive": "non-adaptive (deadbeat on the AAS map, fixed estimate)",
    "aas": "AAS adaptive (predictor AAS, deadbeat AAS)",
    "esm": "ESM adaptive (predictor exact map, deadbeat AAS)",
    "exact": "exact adaptive (predictor exact map, deadbeat exact map)",
}

@dataclass
class UpdateInfo:
    """What one :meth:`AdaptiveController.observe` did (SI units).

    Attributes
    ----------
    status : str
        ``"updated"`` (plain (3.8)), ``"damped"`` (damped least squares because the
        Jacobian was ill-conditioned), ``"disabled"`` (prediction only, no update), or
        ``"skipped: <reason>"``.
    X_pred : numpy.ndarray (2,)
        The predictor's apex ``g(X, u, p_hat)`` (m, m/s); NaN if the prediction failed.
    error : numpy.ndarray (2,)
        Prediction error ``X_next - X_pred`` (3.4) (m, m/s).
    jacobian : numpy.ndarray (2, 2)
        ``dg/dp``: rows ``z, ydot``, columns ``k, d`` (m/(N/m), m/(N s/m), ...).
    cond : float
        Condition number of the relative Jacobian ``J diag(p_hat)`` (inf if singular).
    damping : float
        Levenberg damping used (0 for a plain step), in the relative units.
    step : numpy.ndarray (2,)
        Applied change of ``[k_hat, d_hat]`` (N/m, N s/m) after capping and clipping.
    limited : bool
        The step was capped (``max_rel_step``) or the estimate clipped to the bounds.
    p_before, p_after : numpy.ndarray (2,)
        Estimate before and after the update.
    p_cov : numpy.ndarray (2, 2)
        Covariance of ``p_after`` ((N/m)^2, (N s/m)^2) from the ``"rls"`` / ``"ekf"``
        estimators; NaN for ``"newton"`` (3.8).
    """

    status: str
    X_pred: np.ndarray
    error: np.ndarray
    jacobian: np.ndarray
    cond: float
    damping: float
    step: np.ndarray
    limited: bool
    p_before: np.ndarray
    p_after: np.ndarray
    p_cov: np.ndarray = field(default_factory=lambda: np.full((2, 2), np.nan))

    @property
    def skipped(self) -> bool:
        """True when the update was skipped because of bad data."""
        return self.status.startswith("skipped")


class AdaptiveController:
    """Deadbeat control with once-per-step parameter adaptation (eq. (3.8)).

    Parameters
    ----------
    model : HopperModel
        :class:`~slipcas.Slip` or :class:`~slipcas.TdSlip` (constants ``m``, ``rho0``, ``g``).
    p0 : array (2,)
        Initial estimate ``[k, d]`` (N/m, N s/m).
    predictor : {"approx", "exact"}
        The predictor ``g`` of (3.4): ``"approx"`` the AAS map (thesis "AAS"),
        ``"exact"`` the exact map (thesis "ESM").
    deadbeat : {"approx", "exact"}
        The map the deadbeat controller inverts.
    gain : float
        ``K_e`` of (3.8), in (0, 1]; 0.5 by default.
    adapt : bool
        False gives the non-adaptive controller: :meth:`observe` still predicts and
        reports, but never changes the estimate.
    bounds : ((k_min, k_max), (d_min, d_max)), optional
        Box the estimate is clipped to (N/m, N s/m). Default: ``k`` in
        ``[0.01 k0, 100 k0]``, ``d`` in ``[0, 100 max(d0, 1)]``. A ``p0`` outside the
        box raises :class:`~slipcas.ArgumentError` (a ``ValueError``), it is not clipped.
    max_rel_step : float
        Cap on one update, relative to the current estimate (0.5: each of ``k_hat``,
        ``d_hat`` changes by at most 50 %; ``d_hat`` by at least ``0.5`` N s/m when it is
        small). The whole step is scaled, keeping its direction.
    rcond : float
        If the relative Jacobian ``J diag(p_hat)`` has ``sigma_min / sigma_max < rcond``,
        the update is the damped least-squares step with damping ``rcond * sigma_max``.
    limits : DeadbeatLimits, optional
        Passed to :class:`slipcas.control.Deadbeat`.
    compiled : True, False or "auto"
        Evaluate the predictor and its Jacobian as compiled C. ``"auto"`` (default)
        compiles the AAS predictor (under a second, cached on disk) and uses the exact
        predictor compiled only if it is already in the cache (compiling it takes 10-50 s);
        otherwise the CasADi VM (about 1 ms per exact stride). ``SLIPCAS_NO_COMPILE=1``
        turns "auto" off. The update law (:func:`~slipcas.control.adaptive.update_law.law_function`)
        runs compiled when the predictor does (it compiles in under a second), else on the VM.
        :func:`slipcas.backends.evaluator` makes the choice; :attr:`predictor_evaluator`
        says which and why.
    deadbeat_compiled : bool
        Passed to the deadbeat as ``compiled``.
    approx_options : dict, optional
        AAS options (:mod:`slipcas.maps.approx.common`) used by both the AAS predictor and the AAS
        deadbeat, so that (3.17) holds for the same map. Default
        the model's ``default_approx_options``; ``{}`` is the thesis' map.
    exact_options : dict, optional
        Options of the exact map (e.g. ``{"steps": 8}``) for the predictor and deadbeat.
    map_options : dict, optional
        Deprecated name of ``approx_options`` (one release, with a ``DeprecationWarning``).
    estimator : {"newton", "rls", "ekf"}
        How the estimate learns: the thesis' (3.8) (default), recursive least squares with
        forgetting, or an extended Kalman filter with a random-walk model; the latter two
        carry a covariance (:attr:`p_cov`), see :mod:`slipcas.control.adaptive.estimators`.
    estimator_options : dict, optional
        Options of ``"rls"`` / ``"ekf"``: ``P0``, ``Q``, ``forgetting``, ``R``
        (:class:`~slipcas.control.adaptive.estimators.CovarianceEstimator`).
    warm_start : bool
        Start the deadbeat's Newton from the previous strides' unknowns, extrapolated by
        :func:`~slipcas.control.deadbeat.solver.warm_guess` with :func:`warm_factor`
        (falling back to the energy seed when that solve fails;
        :meth:`slipcas.control.Deadbeat.solve`). Default True; the control is the same to
        the deadbeat's tolerance, found in fewer iterations.

    Attributes
    ----------
    p : numpy.ndarray (2,)
        Current estimate ``[k_hat, d_hat]`` (a copy).
    last_update : UpdateInfo or None
        Outcome of the latest :meth:`observe`.
    last_control : dict
        ``{"status": "ok" | "infeasible", "message": str, "warm": bool,
        "iterations": int or None, "newton_iterations": int or None,
        "broyden_iterations": int or None, "jacobians": int or None}`` of the latest
        :meth:`control` (``warm``: the warm-started solve was kept; the counts of
        :class:`~slipcas.control.deadbeat.solver.DeadbeatResult` summed over every solve of
        the call: ``iterations`` the linear solves, Newton's and Broyden's steps apart,
        Jacobian evaluations; None on the compiled path).

    Examples
    --------
    >>> import slipcas
    >>> from slipcas.control import AdaptiveController
    >>> ctl = AdaptiveController(slipcas.Slip(), [1440.0, 9.6], predictor="exact")  # doctest: +SKIP
    >>> u = ctl.control([1.5, 2.0], [1.5, 2.0])                                     # doctest: +SKIP
    >>> info = ctl.observe([1.5, 2.0], u, X_measured)                               # doctest: +SKIP
    """

    def __init__(
        self,
        model: HopperModel,
        p0: ArrayLike,
        predictor: str = "approx",
        deadbeat: str = "approx",
        gain: float = 0.5,
        adapt: bool = True,
        bounds: Sequence[Sequence[float]] | None = None,
        max_rel_step: float = 0.5,
        rcond: float = 1e-6,
        limits: DeadbeatLimits | None = None,
        compiled: Compiled = "auto",
        deadbeat_compiled: Compiled = False,
        approx_options: dict | None = None,
        exact_options: dict | None = None,
        map_options: dict | None = None,
        estimator: str = "newton",
        estimator_options: dict | None = None,
        warm_start: bool = True,
    ):
        self.estimator = check_estimator(estimator)
        p0 = as_vector("p0", p0, 2, ("k", "d"))
        check_parameters(p0[0], p0[1], name="p0")
        check_predictor(predictor)
        check_predictor(deadbeat, "deadbeat")
        gain, max_rel_step, rcond = check_settings(gain, max_rel_step, rcond)
        self.model = model
        self.predictor = predictor
        self.deadbeat_map = deadbeat
        self.gain = gain
        self.adapt = bool(adapt)
        self.max_rel_step = max_rel_step
        self.rcond = rcond
        self.bounds = default_bounds(p0) if bounds is None else check_bounds(bounds)
        if map_options is not None:
            renamed_argument("AdaptiveController", "map_options", "approx_options")
            approx_options = map_options if approx_options is None else approx_options
        if approx_options is None:
            approx_options = dict(model.default_approx_options)
        self.approx_options = dict(approx_options)
        self.exact_options = dict(exact_options or {})
        for i, (label, unit) in enumerate((("k", "N/m"), ("d", "N s/m"))):
            lo, hi = self.bounds[i]
            if not lo <= p0[i] <= hi:
                raise ArgumentError(
                    f"p0[{label}] = {p0[i]:g} {unit} lies outside bounds[{label}] = [{lo:g}, {hi:g}] {unit}: "
                    "give a start estimate inside the bounds, or wider bounds"
                )
        self._p = p0.copy()
        self.p0 = self._p.copy()
        pred_opts = self.approx_options if predictor == "approx" else self.exact_options
        self._predictor = evaluator(predictor_function(model, predictor, **pred_opts), compiled,
                                    cheap=predictor == "approx")
        self._predict = self._predictor  # (X, u, p) -> (X_pred (2,), J (2, 2), valid)
        self._law = evaluator(packed_law_function(), "auto" if self._predictor.compiled else False, cheap=True)
        self._cov_estimator = None
        if self.estimator != "newton":  # rls / ekf (slipcas.control.adaptive.estimators)
            self._cov_estimator = CovarianceEstimator(model, self.estimator, predictor, pred_opts, p0,
                                                      estimator_options)
        self._limits = limits
        self._deadbeat_compiled = check_compiled(deadbeat_compiled, "deadbeat_compiled")
        self._deadbeat: Deadbeat | None = None  # built on first control(): the Deadbeat module may be slow to import
        self.warm_start = bool(warm_start)
        self._broyden = None  # ... the exact deadbeat's Broyden matrix of the previous stride ...
        self._previous = None  # the deadbeat's unknowns of the previous stride (the warm start) ...
        self._before = None  # ... and of the one before
        #: extrapolation of the warm start (:func:`~slipcas.control.deadbeat.solver.warm_guess`)
        self.warm_factor = warm_factor(self.gain, self.adapt)
        self.last_update: UpdateInfo | None = None
        self.last_control: dict = {"status": "none", "message": ""}

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_config(cls, config: str, model: HopperModel, p0: ArrayLike, **options: Any) -> "AdaptiveController":
        """The controller of a study configuration.

        Parameters
        ----------
        config : {"nonadaptive", "aas", "esm", "exact"}
            See :data:`CONFIGURATIONS`.
        model, p0, **options
            As for the constructor.
        """
        if config not in CONFIGURATIONS:
            raise ValueError(f"config must be one of {list(CONFIGURATIONS)}, got {config!r}")
        predictor, deadbeat, adapt = CONFIGURATIONS[config]
        return cls(model, p0, predictor=predictor, deadbeat=deadbeat, adapt=adapt, **options)

    @property
    def p(self) -> np.ndarray:
        """Current estimate ``[k_hat, d_hat]`` (N/m, N s/m)."""
        return self._p.copy()

    @p.setter
    def p(self, value: ArrayLike) -> None:
        v = as_vector("p", value, 2, ("k", "d"))
        self._p = np.clip(v, self.bounds[:, 0], self.bounds[:, 1])

    @property
    def map_options(self) -> dict:
        """Deprecated name of :attr:`approx_options`."""
        renamed_argument("AdaptiveController", "map_options", "approx_options")
        return self.approx_options

    @property
    def backend(self) -> str:
        """``"c"`` if the predictor runs compiled, else ``"vm"`` (why:
        ``controller.predictor_evaluator.reason``)."""
        return "c" if self._predictor.compiled else "vm"

    @property
    def predictor_evaluator(self) -> Evaluator:
        """The :class:`~slipcas.backends.evaluation.Evaluator` of the predictor Function
        ``(X, u, p) -> (X_pred, J, valid)``: whether it runs compiled, and why."""
        return self._predictor

    @property
    def deadbeat(self) -> Deadbeat:
        """The :class:`slipcas.control.Deadbeat` used by :meth:`control` (built lazily)."""
        if self._deadbeat is None:
            opts = self.approx_options if self.deadbeat_map == "approx" else self.exact_options
            self._deadbeat = Deadbeat(self.model, map=self.deadbeat_map, limits=self._limits,
                                      compiled=self._deadbeat_compiled, map_options=opts)
        return self._deadbeat

    def __repr__(self) -> str:
        return (f"AdaptiveController({self.model!r}, p={self._p.tolist()}, predictor={self.predictor!r}, "
                f"deadbeat={self.deadbeat_map!r}, gain={self.gain}, adapt={self.adapt})")

    # ------------------------------------------------------------------ control
    def control(self, X: ArrayLike, X_goal: ArrayLike) -> np.ndarray:
        """The deadbeat control for the current estimate (3.1).

        Parameters
        ----------
        X : array (2,)
            Current apex ``[z, ydot]`` (m, m/s).
        X_goal : array (2,)
            Desired next apex (m, m/s).

        Returns
        -------
        numpy.ndarray (3,)
            The control ``u`` (``model.control_names``). When the goal is not reachable
            within the deadbeat's limits, the control of the closest reachable apex is
            returned and :attr:`last_control` says so; if there is none,
            :class:`slipcas.control.InfeasibleGoal` propagates.
        """

        previous = jacobian = None
        if self.warm_start and self._previous is not None:
            previous = warm_guess(self._previous, self._before, self.warm_factor)
            jacobian = self._broyden
        last = self._previous
        self._previous = self._before = self._broyden = None
        try:
            u, status, message, res = deadbeat_step(self.deadbeat, X, X_goal, self._p, previous, jacobian)
        except InfeasibleGoal as exc:
            self.last_control = {"status": FAILED, "message": str(exc)}
            raise
        if res is not None:
            self._previous, self._before = res.command.copy(), last
            self._broyden = res.broyden_matrix
        self.last_control = {"status": status, "message": message, "warm": bool(res is not None and res.warm),
                             "iterations": None if res is None else res.iterations,
                             "newton_iterations": None if res is None else res.newton_iterations,
                             "broyden_iterations": None if res is None else res.broyden_iterations,
                             "jacobians": None if res is None else res.jacobians}
        return u

    # ------------------------------------------------------------------ prediction
    def predict(self, X: ArrayLike, u: ArrayLike, p: ArrayLike | None = None) -> tuple[np.ndarray, np.ndarray, bool]:
        """The predictor's next apex and Jacobian.

        Returns
        -------
        X_pred : numpy.ndarray (2,)
            ``g(X, u, p)`` (m, m/s).
        J : numpy.ndarray (2, 2)
            ``dg/dp`` (rows ``z, ydot``; columns ``k, d``).
        valid : bool
            The map's validity flag and finiteness of both outputs.
        """
        p = self._p if p is None else np.asarray(p, dtype=float)
        Xp, J, valid = self._predict(np.asarray(X, dtype=float), np.asarray(u, dtype=float), p)
        ok = valid == 1.0 and bool(np.all(np.isfinite(Xp)))
        return Xp, J, ok

    @property
    def p_cov(self) -> np.ndarray:
        """Covariance of the estimate (2 x 2, (N/m)^2, (N s/m)^2) of the ``"rls"`` / ``"ekf"``
        estimators; NaN for ``"newton"`` (3.8), which has none."""
        if self._cov_estimator is None:
            return np.full((2, 2), np.nan)
        return self._cov_estimator.P.copy()

    def observe(self, X: ArrayLike, u: ArrayLike, X_next: ArrayLike,
                update: bool = True, X_cov: Sequence[Sequence[float]] | None = None) -> UpdateInfo:
        """One update of (3.8) from a completed stride.

        Parameters
        ----------
        X : array (2,)
            Apex before the stride (m, m/s).
        u : array (3,)
            Control applied.
        X_next : array (2,)
            Measured apex after the stride (m, m/s). Non-finite values skip the update.
        update : bool
            False predicts and reports only (used before adaptation starts).
        X_cov : array (2, 2), optional
            Covariance of the measured ``X_next`` (m^2, m^2/s^2), for ``"rls"`` / ``"ekf"``
            (e.g. a robot plant's ``last_estimate.cov``); default the estimator's ``R``.

        Returns
        -------
        UpdateInfo
            What happened; also kept in :attr:`last_update`.
        """
        p_before = self._p.copy()
        X = np.asarray(X, dtype=float).reshape(-1)
        u = np.asarray(u, dtype=float).reshape(-1)
        X_next = np.asarray(X_next, dtype=float).reshape(-1)
        # wrong sizes count as not finite: the law (update_law.law_function) then skips
        X = X if X.size == 2 else np.full(2, np.nan)
        u = u if u.size == 3 else np.full(3, np.nan)
        X_next = X_next if X_next.size == 2 else np.full(2, np.nan)
        if self._cov_estimator is not None:
            return self._observe_cov(X, u, X_next, update, X_cov, p_before)
        X_pred, J, valid = np.full(2, np.nan), np.full((2, 2), np.nan), 0.0
        if np.all(np.isfinite(X)) and np.all(np.isfinite(u)):  # else the law ignores the prediction
            try:
                X_pred, J, valid = self._predict(X, u, self._p)
            except RuntimeError:
                pass  # valid = 0: the law reports SKIP_PREDICTION
        p_new, e, J, status, X_pred, cond, damping, step, limited = _run_law(
            self._law, X, u, X_pred, J, valid, X_next, self._p, self.bounds, self.gain, self.max_rel_step, self.rcond,
            1.0 if (self.adapt and update) else 0.0)
        self._p = p_new
        info = UpdateInfo(STATUS_TEXT[int(status)], X_pred, e, J, float(cond), float(damping), step,
                          bool(limited), p_before, p_new.copy())
        self.last_update = info
        return info

    def _observe_cov(self, X, u, X_next, update, X_cov, p_before) -> UpdateInfo:
        est = self._cov_estimator
        assert est is not None  # called by observe only for an rls / ekf estimator
        p_new, status, v = est.update(X, u, X_next, self._p, self.bounds, self.max_rel_step,
                                      self.adapt and update, X_cov)
        self._p = p_new
        info = UpdateInfo(ESTIMATOR_STATUS_TEXT[status], v["X_pred"].ravel(), v["e"].ravel(), v["J"],
                          float("nan"), 0.0, v["step"].ravel(), bool(v["limited"].item()), p_before, p_new.copy(),
                          p_cov=est.P.copy())
        self.last_update = info
        return info


def warm_factor(gain: float, adapt: bool) -> float:
    """Extrapolation factor of the deadbeat's warm start: ``1 - gain`` when adapting (the
    estimate's error shrinks by about that per stride), 0 for a fixed estimate."""
    return 1.0 - float(gain) if adapt else 0.0


def _run_law(law: Evaluator, X, u, X_pred, J, valid, X_next, p, bounds, gain, max_rel_step, rcond, adapt):
    """One evaluation of :func:`~slipcas.control.adaptive.update_law.packed_law_function`:
    the 9 outputs of :func:`~slipcas.control.adaptive.update_law.law_function` (numpy
    vectors, the 2 x 2 ``J`` and floats) from its packed input and output vectors."""
    x = np.concatenate([X, u, X_pred, np.asarray(J, dtype=float).ravel(order="F"), [valid], X_next, p,
                        bounds.ravel(order="F"), [gain, max_rel_step, rcond, adapt]])
    r = law(x)[0]
    return (r[0:2], r[2:4], r[4:8].reshape(2, 2, order="F"), r[8], r[9:11], r[11], r[12], r[13:15], r[15])

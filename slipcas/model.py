"""The hopper model base: constants, the one definition of the stance dynamics, and
the numeric front-ends (:meth:`HopperModel.step`, :meth:`HopperModel.trajectory`)
over the CasADi return maps.

Maps are *methods over a model*: :mod:`slipcas.exact_map` and :mod:`slipcas.approx`
build ``casadi.Function`` objects from the symbolic pieces defined here, and the
model caches them.
"""
from __future__ import annotations

import abc
import math
from typing import Any, ClassVar, Sequence

import casadi as ca
import numpy as np

from slipcas.errors import Status, error_for_status

ArrayLike = Sequence[float] | np.ndarray

#: state integrated in stance: leg angle (rad), its rate (rad/s), leg length (m),
#: its rate (m/s), energy dissipated by the damper (J), work done by the hip (J)
STANCE_STATE = ("theta", "theta_d", "rho", "rho_d", "E_damp", "W_hip")


def _finite_float(name: str, value: Any) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {v}")
    return v


def as_vector(name: str, value: Any, size: int, labels: Sequence[str]) -> np.ndarray:
    """A finite float vector of the given size, or ValueError naming the argument."""
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.size != size:
        raise ValueError(f"{name} must have {size} entries {list(labels)}, got {arr.size}")
    for lab, v in zip(labels, arr):
        if not math.isfinite(v):
            raise ValueError(f"{name}[{lab}] must be finite, got {v}")
    return arr


class HopperModel(abc.ABC):
    """A planar spring-mass hopper with point mass ``m`` (kg), leg rest length
    ``rho0`` (m) and gravity ``g`` (m/s^2).

    Subclasses define the controls ``u`` (3 entries), the touchdown leg length, the
    hip torque and the liftoff condition; the stance equations are shared:

    ``rho_dd = rho*theta_d**2 - g*cos(theta) + (k*(rho0 - rho) - d*rho_d)/m``,
    ``theta_dd = (g*sin(theta) - 2*rho_d*theta_d)/rho + tau/(m*rho**2)``.
    """

    name: ClassVar[str]
    control_names: ClassVar[tuple[str, str, str]]
    control_units: ClassVar[tuple[str, str, str]]
    #: Reference ranges (thesis Table 3.1 / 3.3): goals and parameters, SI.
    ranges: ClassVar[dict[str, tuple[float, float]]]
    #: whether the stance right-hand side depends explicitly on time (hip torque ramp)
    time_varying: ClassVar[bool] = False

    def __init__(self, m: float, rho0: float, g: float = 9.81):
        self.m = _finite_float("m", m)
        self.rho0 = _finite_float("rho0", rho0)
        self.g = _finite_float("g", g)
        if self.m <= 0:
            raise ValueError(f"m must be positive (kg), got {self.m}")
        if self.rho0 <= 0:
            raise ValueError(f"rho0 must be positive (m), got {self.rho0}")
        if self.g <= 0:
            raise ValueError(f"g must be positive (m/s^2), got {self.g}")
        self._maps: dict[tuple, ca.Function] = {}

    def __repr__(self) -> str:
        return f"{type(self).__name__}(m={self.m!r}, rho0={self.rho0!r}, g={self.g!r})"

    def __getstate__(self):  # CasADi Functions are rebuilt after unpickling
        state = dict(self.__dict__)
        state["_maps"] = {}
        return state

    # ------------------------------------------------------------------ symbolic
    @abc.abstractmethod
    def touchdown_length(self, u):
        """Leg length at touchdown (m) as an expression of the controls."""

    def torque(self, t, u, on=1):
        """Hip torque (N m) at stance time ``t`` (s since touchdown), times the switch
        ``on`` (1/0, may be symbolic) that selects the ramp's active part. Zero by default."""
        return 0 * t

    def torque_end_time(self, u):
        """Stance time (s) at which the hip torque switches off, or None if it has no kink."""
        return None

    @abc.abstractmethod
    def liftoff_residual(self, x, u, p):
        """A length (m), positive in stance after bottom, that falls through zero at
        liftoff."""

    @abc.abstractmethod
    def argument_ok(self, u, p):
        """Symbolic 1/0: the controls and parameters are admissible."""

    def leg_force(self, x, p):
        """Leg force along the leg, compression positive (N): ``k(rho0-rho) - d rho_d``."""
        return p[0] * (self.rho0 - x[2]) - p[1] * x[3]

    def stance_rhs(self, t, x, u, p, torque_on=1):
        """Time derivative of the stance state :data:`STANCE_STATE`."""
        theta, theta_d, rho, rho_d = x[0], x[1], x[2], x[3]
        k, d = p[0], p[1]
        tau = self.torque(t, u, torque_on)
        theta_dd = (self.g * ca.sin(theta) - 2 * rho_d * theta_d) / rho + tau / (self.m * rho**2)
        rho_dd = rho * theta_d**2 - self.g * ca.cos(theta) + (k * (self.rho0 - rho) - d * rho_d) / self.m
        return ca.vertcat(theta_d, theta_dd, rho_d, rho_dd, d * rho_d**2, tau * theta_d)

    # ------------------------------------------------------------------ checks
    def check_arguments(self, X: ArrayLike, u: ArrayLike, p: ArrayLike):
        """Validate numeric arguments; return them as float arrays.

        Raises
        ------
        ValueError
            Naming the argument: wrong size, NaN/Inf, ``k <= 0``, ``d < 0``,
            ``z <= 0``, a leg angle outside (-pi/2, pi/2), and model-specific limits.
        """
        X = as_vector("X", X, 2, ("z", "ydot"))
        u = as_vector("u", u, 3, self.control_names)
        p = as_vector("p", p, 2, ("k", "d"))
        if X[0] <= 0:
            raise ValueError(f"X[z] (apex height, m) must be positive, got {X[0]}")
        if p[0] <= 0:
            raise ValueError(f"p[k] (spring, N/m) must be positive, got {p[0]}")
        if p[1] < 0:
            raise ValueError(f"p[d] (damping, N s/m) must be non-negative, got {p[1]}")
        if not -math.pi / 2 < u[0] < math.pi / 2:
            raise ValueError(f"u[theta_td] (rad) must lie in (-pi/2, pi/2), got {u[0]}")
        self._check_controls(u)
        return X, u, p

    def _check_controls(self, u: np.ndarray) -> None:
        """Model-specific control checks (raise ValueError)."""

    # ------------------------------------------------------------------ maps
    def exact_map(self, steps: int | None = None, looped: bool = False) -> ca.Function:
        """The exact apex-to-apex return map (the thesis' ESM) as a ``casadi.Function``.

        Inputs ``X`` (2), ``u`` (3), ``p`` (2); outputs ``X_next`` (2), event times
        ``t_td`` (apex to touchdown, s), ``t_b``, ``t_lo`` (from touchdown, s),
        ``t_stride`` (apex to apex, s), the stance states ``x_td``, ``x_b``, ``x_lo``
        (:data:`STANCE_STATE`), ``valid`` (1/0) and ``status`` (:class:`Status`).

        Parameters
        ----------
        steps : int, optional
            RK8 steps per stance segment (default :data:`slipcas.exact_map.DEFAULT_STEPS`).
        looped : bool
            Build the steps as a loop over one step Function instead of one unrolled
            expression: identical numbers, generated C ~10x smaller and compiled in
            seconds, cheaper TD-SLIP Jacobians; the unrolled form evaluates fastest.

        Built once per option set and cached.
        """
        from slipcas.exact_map import DEFAULT_STEPS, build_exact_map

        steps = DEFAULT_STEPS if steps is None else int(steps)
        if steps < 1:
            raise ValueError(f"steps must be a positive integer, got {steps}")
        key = ("exact", steps, bool(looped))
        if key not in self._maps:
            self._maps[key] = build_exact_map(self, steps, bool(looped))
        return self._maps[key]

    def approx_map(self, **options) -> ca.Function:
        """The approximate analytic return map (the thesis' AAS), same signature as
        :meth:`exact_map`. Options are model specific (see :mod:`slipcas.approx`)."""
        from slipcas.approx import build_approx_map, normalize_options

        opts = normalize_options(self, options)
        key = ("approx",) + tuple(sorted(opts.items()))
        if key not in self._maps:
            self._maps[key] = build_approx_map(self, **opts)
        return self._maps[key]

    def cached_function(self, key: tuple, builder) -> ca.Function:
        """Cache any Function derived from this model (used by controllers)."""
        if key not in self._maps:
            self._maps[key] = builder()
        return self._maps[key]

    # ------------------------------------------------------------------ numeric
    def evaluate(self, X: ArrayLike, u: ArrayLike, p: ArrayLike, approx: bool = False, **options) -> dict:
        """Evaluate a map numerically; return every output as numpy arrays/floats.

        Raises ``ValueError`` for bad arguments and the :class:`~slipcas.StepError`
        subclass of the map's status for a stride that cannot complete.
        """
        X, u, p = self.check_arguments(X, u, p)
        f = self.approx_map(**options) if approx else self.exact_map(**options)
        res = f(X=X, u=u, p=p)
        out = {name: np.asarray(val.full()).reshape(-1) for name, val in res.items()}
        status = int(out["status"][0])
        if status != Status.OK or not np.all(np.isfinite(out["X_next"])):
            values = {"z": X[0], "ydot": X[1]}
            values.update({n: v for n, v in zip(self.control_names, u)})
            values.update({"k": p[0], "d": p[1]})
            raise error_for_status(status or Status.SOLVER_FAILED, values)
        for name, val in list(out.items()):
            if val.size == 1:
                out[name] = float(val[0])
        return out

    def step(self, X: ArrayLike, u: ArrayLike, p: ArrayLike, approx: bool = False) -> np.ndarray:
        """The next apex ``[z, ydot]`` (m, m/s) after one stride.

        Parameters
        ----------
        X : array (2,)
            Apex state ``[z, ydot]`` (m, m/s).
        u : array (3,)
            Controls (see ``control_names``).
        p : array (2,)
            ``[k, d]`` (N/m, N s/m).
        approx : bool
            Use the approximate analytic map instead of the exact one.
        """
        return self.evaluate(X, u, p, approx=approx)["X_next"]

    def trajectory(self, X: ArrayLike, u: ArrayLike, p: ArrayLike, samples: int = 200) -> dict:
        """Dense samples of one exact stride, apex to apex, for plots.

        Returns a dict of arrays ``t`` (s from the first apex), ``y``, ``z`` (m,
        hip position with the first apex at ``y = 0``), ``ydot``, ``zdot`` (m/s),
        ``phase`` (``"flight"`` / ``"stance"``) and the scalar event times.
        """
        from slipcas.trajectory import stride_trajectory

        return stride_trajectory(self, X, u, p, samples=samples)

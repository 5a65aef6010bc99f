"""The hopper model base: constants, the one definition of the stance dynamics, and
the numeric front-ends (:meth:`HopperModel.step`, :meth:`HopperModel.trajectory`)
over the CasADi return maps.

Maps are *methods over a model*: :mod:`slipcas.maps.exact` and :mod:`slipcas.maps.approx.common`
build ``casadi.Function`` objects from the symbolic pieces defined here, and the
model caches them.
"""
from __future__ import annotations

import abc
import math
import numbers
import threading
from typing import Any, ClassVar, Sequence

import casadi as ca
import numpy as np

from slipcas.errors import ArgumentError, Status, error_for_status
from slipcas.maps.outputs import StrideResult
from slipcas.precision import precision_option
from slipcas.vocabulary import resolve_kind

ArrayLike = Sequence[float] | np.ndarray

#: state integrated in stance: leg angle (rad), its rate (rad/s), leg length (m),
#: its rate (m/s), energy dissipated by the damper (J), work done by the hip (J)
STANCE_STATE = ("theta", "theta_d", "rho", "rho_d", "E_damp", "W_hip")


def _finite_float(name: str, value: Any) -> float:
    if isinstance(value, (str, bytes)):
        raise ArgumentError(f"{name} must be a real number, got the text {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ArgumentError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ArgumentError(f"{name} must be finite, got {v}")
    return v


def _short(value: Any, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def as_vector(name: str, value: Any, size: int, labels: Sequence[str]) -> np.ndarray:
    """A finite float vector of the given size, or :class:`~slipcas.ArgumentError`
    (a ``ValueError``) naming the argument.

    Text (``"1.5"``, ``["1", "2"]``), ragged nesting (``[[1.5], [2, 3]]``), objects that are
    not numbers and a wrong number of entries are refused; a nested sequence of the right
    total size (``[[1.5, 2.0]]``) is flattened.
    """
    expected = f"{size} real numbers {list(labels)}"
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting on numpy >= 1.24
        raise ArgumentError(f"{name} must be {expected}, got a ragged sequence {_short(value)}") from None
    if raw.dtype == object:
        raise ArgumentError(f"{name} must be {expected}, got a ragged or non-numeric {_short(value)}")
    if raw.dtype.kind in "USa":
        raise ArgumentError(f"{name} must be {expected}, got text {_short(value)}")
    if raw.dtype.kind not in "biuf":  # complex, dates, ...
        raise ArgumentError(f"{name} must be {expected}, got {raw.dtype.name} values {_short(value)}")
    arr = raw.astype(float).reshape(-1)
    if arr.size != size:
        raise ArgumentError(f"{name} must have {size} entries {list(labels)}, got {arr.size}")
    for lab, v in zip(labels, arr):
        if not math.isfinite(v):
            raise ArgumentError(f"{name}[{lab}] must be finite, got {v}")
    return arr


def options_key(model: Any, kind: str, options: dict | None) -> tuple:
    """A cache key for map ``options``: sorted ``(name, value)`` pairs with every default made
    explicit (:meth:`HopperModel.map_options`), so equal maps get equal keys."""
    normalize = getattr(model, "map_options", None)
    opts = normalize(kind, options) if normalize is not None else dict(options or {})
    return tuple(sorted(opts.items()))


#: the hip torque limit (N m) every part of the package assumes unless told otherwise: the
#: deadbeat's ``|tau0|`` bound (:class:`~slipcas.control.DeadbeatLimits`), so the tables and
#: the exported controller, and the torque clip of
#: :class:`~slipcas.control.plants.RobotPlant`; about three times the 7 N m constant stance
#: torque of the thesis robot's open-loop runs (section 4.3), so that a table built for the
#: default robot is not saturated by it
DEFAULT_TAU_MAX = 20.0


class HopperModel(abc.ABC):
    """A planar spring-mass hopper with point mass ``m`` (kg), leg rest length
    ``rho0`` (m), gravity ``g`` (m/s^2) and leg mass ``m_leg`` (kg, default 0), which only
    enters the stopper collision at liftoff (:meth:`stopper_collision`, thesis (4.3)).

    Subclasses define the controls ``u`` (3 entries), the touchdown leg length, the
    hip torque and the liftoff condition; the stance equations are shared:

    ``rho_dd = rho*theta_d**2 - g*cos(theta) + (k*(rho0 - rho) - d*rho_d)/m``,
    ``theta_dd = (g*sin(theta) - 2*rho_d*theta_d)/rho + tau/(m*rho**2)``.
    """

    name: ClassVar[str]
    #: the name in figures and tables ("SLIP", "TD-SLIP")
    label: ClassVar[str] = ""
    #: the thesis' table of the Monte Carlo study on this model, if any
    thesis_table: ClassVar[str] = ""
    control_names: ClassVar[tuple[str, str, str]]
    control_units: ClassVar[tuple[str, str, str]]
    #: Reference ranges (thesis Table 3.1 / 3.3): goals and parameters, SI.
    ranges: ClassVar[dict[str, tuple[float, float]]]
    #: whether the stance right-hand side depends explicitly on time (hip torque ramp)
    time_varying: ClassVar[bool] = False
    #: physical constants fixed at construction: every cached map and compiled library
    #: has them built in, so they cannot be assigned afterwards (build a new model)
    constants: ClassVar[tuple[str, ...]] = ("m", "rho0", "g", "m_leg")

    def __init__(self, m: float, rho0: float, g: float = 9.81, m_leg: float = 0.0):
        m = _finite_float("m", m)
        rho0 = _finite_float("rho0", rho0)
        g = _finite_float("g", g)
        m_leg = _finite_float("m_leg", m_leg)
        if m <= 0:
            raise ArgumentError(f"m must be positive (kg), got {m}")
        if rho0 <= 0:
            raise ArgumentError(f"rho0 must be positive (m), got {rho0}")
        if g <= 0:
            raise ArgumentError(f"g must be positive (m/s^2), got {g}")
        if m_leg < 0:
            raise ArgumentError(f"m_leg must be non-negative (leg mass, kg), got {m_leg}")
        object.__setattr__(self, "m", m)
        object.__setattr__(self, "rho0", rho0)
        object.__setattr__(self, "g", g)
        object.__setattr__(self, "m_leg", m_leg)
        self._maps: dict[tuple, Any] = {}
        self._maps_lock = threading.RLock()

    def __setattr__(self, name: str, value: Any) -> None:
        if name in type(self).constants:
            raise AttributeError(
                f"{type(self).__name__}.{name} is fixed at construction: the cached maps and "
                f"compiled libraries have {name}={getattr(self, name, None)!r} built in. Build a new "
                f"model instead, e.g. {type(self).__name__}({self._constants_text(name, value)})"
            )
        object.__setattr__(self, name, value)

    def __delattr__(self, name: str) -> None:
        if name in type(self).constants:
            raise AttributeError(f"{type(self).__name__}.{name} is fixed at construction and cannot be deleted")
        object.__delattr__(self, name)

    def _constants_text(self, name: str, value: Any) -> str:
        vals = {c: getattr(self, c, None) for c in type(self).constants}
        vals[name] = value
        return ", ".join(f"{c}={v!r}" for c, v in vals.items())

    def _m_leg_text(self) -> str:
        return f", m_leg={self.m_leg!r}" if self.m_leg else ""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(m={self.m!r}, rho0={self.rho0!r}, g={self.g!r}{self._m_leg_text()})"

    def __getstate__(self):  # CasADi Functions are rebuilt after unpickling
        state = dict(self.__dict__)
        state["_maps"] = {}
        state.pop("_maps_lock", None)
        return state

    def __setstate__(self, state: dict) -> None:
        state.setdefault("m_leg", 0.0)
        self.__dict__.update(state)
        self.__dict__["_maps_lock"] = threading.RLock()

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

    @property
    def liftoff_ratio(self) -> float:
        """``m/(m + m_leg)``: the factor (4.3) of the stopper collision on the radial speed."""
        return self.m / (self.m + self.m_leg)

    def stopper_collision(self, x):
        """The stance state just after the stopper collision at liftoff (thesis (4.3)).

        Right before liftoff the extending body hits the leg's stopper and lifts the leg
        (mass ``m_leg``, at rest on the ground): a plastic collision along the leg, after which
        body and leg move together. Momentum along the leg is conserved, so the radial speed
        becomes ``rho_d m/(m + m_leg)``; the speed across the leg is kept (the leg is massless
        everywhere else, as in the thesis). For a vertical hop this is (4.3),
        ``zdot+ = zdot- m/(m + m_leg)``. Returns ``x`` itself when ``m_leg = 0``.
        """
        if not self.m_leg:
            return x
        r = self.liftoff_ratio
        return ca.vertcat(x[0], x[1], x[2], r * x[3], x[4], x[5])

    def stopper_loss(self, x):
        """Kinetic energy (J) of the body lost in the stopper collision at the liftoff state
        ``x``: ``m rho_d**2 (1 - r**2)/2`` with ``r = m/(m + m_leg)`` (0 when ``m_leg = 0``)."""
        if not self.m_leg:
            return 0
        r = self.liftoff_ratio
        return self.m * x[3] ** 2 * (1 - r**2) / 2

    def stance_rhs(self, t, x, u, p, torque_on=1):
        """Time derivative of the stance state :data:`STANCE_STATE`."""
        theta, theta_d, rho, rho_d = x[0], x[1], x[2], x[3]
        k, d = p[0], p[1]
        tau = self.torque(t, u, torque_on)
        theta_dd = (self.g * ca.sin(theta) - 2 * rho_d * theta_d) / rho + tau / (self.m * rho**2)
        rho_dd = rho * theta_d**2 - self.g * ca.cos(theta) + (k * (self.rho0 - rho) - d * rho_d) / self.m
        return ca.vertcat(theta_d, theta_dd, rho_d, rho_dd, d * rho_d**2, tau * theta_d)

    # ------------------------------------------------------------------ model hooks
    # What controllers, tables and code generation need to know about a model lives here,
    # so that they never branch on ``name`` (see docs/design.rst, "Model hooks").

    #: names of the deadbeat solve's unknowns (their number is the size of the Newton system)
    deadbeat_unknowns: ClassVar[tuple[str, ...]] = ("theta_td", "u1", "u2")
    #: whether a control latches the leg during decompression (SLIP's ``rho_lo``): then
    #: :meth:`latch_length` is not None and deadbeat exposes the map's latch edge
    has_latch: ClassVar[bool] = False
    #: the :class:`~slipcas.control.DeadbeatLimits` fields a deadbeat control of this model obeys
    deadbeat_limit_fields: ClassVar[tuple[str, ...]] = ("theta_min", "theta_max", "rho_min")
    #: which approximate analytic map (AAS) of :mod:`slipcas.maps.approx.common` the model uses
    #: (``"slip"`` or ``"tdslip"``; None: the model's ``name``)
    approx_family: ClassVar[str | None] = None
    #: options of the AAS map the controllers, the study and the C export use by default
    #: (``{}`` is the thesis' map)
    default_approx_options: ClassVar[dict[str, Any]] = {}
    #: control ranges (SI, by control name) that give valid strides over :attr:`ranges`
    #: (random strides for tests, benchmarks and accuracy studies)
    typical_controls: ClassVar[dict[str, tuple[float, float]]] = {}

    def typical_control_scale(self) -> tuple[float, float, float]:
        """Factors by which :attr:`typical_controls` are multiplied for this instance (SI)."""
        return (1.0, 1.0, 1.0)

    def sample_typical_controls(self, theta: np.ndarray, p: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Random controls (n, 3) around typical strides for touchdown angles ``theta`` (n,)
        (rad) and parameters ``p`` (n, 2) (for accuracy studies)."""
        raise NotImplementedError(f"{type(self).__name__} defines no typical-control sampler")

    def example_control(self) -> list[float]:
        """One control (3) that gives a valid stride from the reference apex ranges (the
        CLI's default for ``slipcas step``)."""
        raise NotImplementedError(f"{type(self).__name__} defines no example control")

    def latch_length(self, u):
        """Leg length (m) at which the leg latches and lifts off before its force vanishes,
        as an expression of the controls, or None when the model has no latch."""
        return None

    def passive_controls(self, theta, t_s):
        """Controls (3) at touchdown angle ``theta`` (rad) that inject and remove no actuator
        energy (the deadbeat seed's reference stride); ``t_s`` (s) is a stance-time guess."""
        raise NotImplementedError(f"{type(self).__name__} defines no passive controls")

    def deadbeat_controls(self, v, latch_edge):
        """Controls (3) from the deadbeat unknowns ``v``; ``latch_edge(theta)`` gives the
        force-liftoff leg length (m) of the inverted map (built only when called).
        Default: the unknowns are the controls."""
        return ca.vertcat(*[v[i] for i in range(3)])

    def deadbeat_margins(self, v, u, t_lo, x_b, limits):
        """Model-specific limit margins (each >= 0 when respected, in its own unit) and the
        extra residual of the deadbeat system (None when the unknowns are just the two apex
        equations' worth). ``t_lo`` (s) and ``x_b`` (stance state at bottom) are the map's."""
        return [], None

    def deadbeat_seed(self, theta, ok, dE, sweep, t_lo, t_s, latch_edge):
        """Energy-balance seed of the deadbeat unknowns at touchdown angle ``theta`` (rad):
        ``dE`` (J) is the energy the stride must gain relative to the passive stride, which
        sweeps ``sweep`` (rad) in stance and lifts off after ``t_lo`` (s); ``ok`` (1/0) says
        that stride completed; ``t_s`` (s) is the stance-time guess."""
        raise NotImplementedError(f"{type(self).__name__} defines no deadbeat seed")

    def deadbeat_bounds(self, limits) -> tuple[list[float], list[float]]:
        """Lower and upper bounds of the deadbeat unknowns for the Ipopt fallback."""
        raise NotImplementedError(f"{type(self).__name__} defines no deadbeat bounds")

    def deadbeat_limit_defaults(self) -> dict[str, float]:
        """Default :class:`~slipcas.control.DeadbeatLimits` fields: touchdown angle in
        ``[-pi/3, pi/6]`` rad, leg length >= ``0.6 rho0`` m, latch margin ``0.01 rho0`` m,
        ``|tau0| <= 20`` N m, ``t_f`` in ``[0.02, 0.3]`` s."""
        return dict(theta_min=-math.pi / 3, theta_max=math.pi / 6, rho_min=0.6 * self.rho0,
                    latch_margin=0.01 * self.rho0, tau_max=DEFAULT_TAU_MAX, t_f_min=0.02, t_f_max=0.3)

    def deadbeat_limits_text(self, limits) -> str:
        """One line naming the limits a deadbeat control of this model respects (for docs of
        generated code)."""
        return (f"theta_td in [{limits.theta_min:.6g}, {limits.theta_max:.6g}] rad, "
                f"bottom leg length >= {limits.rho_min:.6g} m")

    def fallback_control(self) -> list[float]:
        """A finite, admissible control (3) to hand on when a controller fails: a placeholder
        that is safe to pass around, not a control to rely on."""
        raise NotImplementedError(f"{type(self).__name__} defines no fallback control")

    def control_range_problem(self, u: np.ndarray) -> str | None:
        """For rows of controls ``u`` (n, 3) with ``|theta_td| < pi/2``: None when every row
        is inside the model's physical ranges, else a sentence naming what is outside."""
        return None

    def check_control_entries(self, argument: str, v: Sequence[float]) -> None:
        """Raise ``ValueError`` naming ``argument`` and the entry when the finite controls
        ``v`` (3, ``|theta_td| < pi/2`` checked) break a model-specific range."""

    def display_controls(self, u: list) -> tuple[list, list[str], list[str]]:
        """Control fields (a list of 3 arrays) as shown in plots, with their names and units.
        Default: as they are."""
        return list(u), list(self.control_names), list(self.control_units)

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
            raise ArgumentError(f"X[z] (apex height, m) must be positive, got {X[0]}")
        if p[0] <= 0:
            raise ArgumentError(f"p[k] (spring, N/m) must be positive, got {p[0]}")
        if p[1] < 0:
            raise ArgumentError(f"p[d] (damping, N s/m) must be non-negative, got {p[1]}")
        if not -math.pi / 2 < u[0] < math.pi / 2:
            raise ArgumentError(f"u[theta_td] (rad) must lie in (-pi/2, pi/2), got {u[0]}")
        self._check_controls(u)
        return X, u, p

    def _check_controls(self, u: np.ndarray) -> None:
        """Model-specific control checks (raise ValueError)."""

    # ------------------------------------------------------------------ maps
    def map_options(self, kind: str, options: dict | None = None) -> dict[str, Any]:
        """The complete, validated options of a map, every default made explicit.

        Use ``tuple(sorted(model.map_options(kind, opts).items()))`` in cache keys of
        Functions derived from a map, so that ``{}`` and ``{"steps": 8}`` (the default
        written out) share one Function and one compiled library.

        Parameters
        ----------
        kind : {"exact", "approx"}
            :meth:`exact_map` (options ``steps``, ``looped``) or :meth:`approx_map`
            (see :mod:`slipcas.maps.approx.common`; a ``variant`` is expanded).
        options : dict, optional
            The caller's options.

        Raises
        ------
        ArgumentError
            A ``ValueError`` naming an unknown option or a bad value.
        """
        options = dict(options or {})
        if kind == "approx":
            from slipcas.maps.approx.common import normalize_options

            return normalize_options(self, options)
        if kind != "exact":
            raise ArgumentError(f"kind must be 'exact' or 'approx', got {kind!r}")
        from slipcas.maps.exact import DEFAULT_STEPS

        unknown = sorted(set(options) - {"steps", "looped", "precision"})
        if unknown:
            raise ArgumentError(f"unknown option(s) {unknown} for the exact map (known: ['looped', 'precision', "
                                "'steps'])")
        steps = options.get("steps")
        steps = DEFAULT_STEPS if steps is None else steps
        if (isinstance(steps, bool) or not isinstance(steps, numbers.Real) or not float(steps).is_integer()
                or steps < 1):
            raise ArgumentError(f"steps must be a positive integer, got {steps!r}")
        looped = options.get("looped", False)
        if looped not in (True, False):
            raise ArgumentError(f"looped must be True or False, got {looped!r}")
        return {"steps": int(steps), "looped": bool(looped), **precision_option(options.get("precision"))}

    def exact_map(self, steps: int | None = None, looped: bool = False, energy: bool = True,
                  precision: str | None = None) -> ca.Function:
        """The exact apex-to-apex return map (the thesis' ESM) as a ``casadi.Function``.

        Inputs ``X`` (2), ``u`` (3), ``p`` (2); outputs ``X_next`` (2), event times
        ``t_td`` (apex to touchdown, s), ``t_b``, ``t_lo`` (from touchdown, s),
        ``t_stride`` (apex to apex, s), the stance states ``x_td``, ``x_b``, ``x_lo``
        (:data:`STANCE_STATE`; ``x_lo`` before the stopper collision), ``valid`` (1/0) and ``status`` (:class:`Status`).

        Parameters
        ----------
        steps : int, optional
            RK8 steps per stance segment (default :data:`slipcas.maps.exact.DEFAULT_STEPS`).
        looped : bool
            Build the steps as a loop over one step Function instead of one unrolled
            expression: identical numbers, generated C ~10x smaller and compiled in
            seconds, cheaper TD-SLIP Jacobians; the unrolled form evaluates fastest.
        energy : bool
            False: leave the energy integrals ``E_damp``, ``W_hip`` out of the stance
            (rows 4 and 5 of ``x_td``, ``x_b``, ``x_lo`` are then 0). ``X_next``, the event
            times, the other stance states and ``status`` are identical to the last bit,
            and derivatives cost about 9 % less: what the Jacobians, the deadbeat and the
            study's plant use (:class:`slipcas.maps.exact.WithoutEnergy`).
        precision : {"double", "single"}, optional
            The arithmetic the event solves' stopping rules and checks are chosen for
            (:mod:`slipcas.precision`; default double). ``"single"`` is for a float C
            export; evaluated here (in double) it is a map with looser event tolerances.

        Built once per option set and cached.
        """
        from slipcas.maps.exact import build_exact_map

        opts = self.map_options("exact", {"steps": steps, "looped": looped, "precision": precision})
        if not isinstance(energy, bool):
            raise ArgumentError(f"energy must be True or False, got {energy!r}")
        prec = opts.get("precision", "double")
        key = (("exact", opts["steps"], opts["looped"]) + (() if energy else ("without_energy",))
               + (() if prec == "double" else (prec,)))
        return self.cached_function(
            key, lambda: build_exact_map(self, opts["steps"], opts["looped"], energy, precision=prec))

    def exact_tangent(self, directions: int, steps: int | None = None, looped: bool = False,
                      energy: bool = True, precision: str | None = None) -> ca.Function:
        """The exact map with forward tangents along ``directions`` seed columns:
        ``(X, u, p, dX, du, dp) -> (the map's outputs, dX_next, dt_td, ..., dx_lo)``
        (:func:`slipcas.maps.exact.build_exact_tangent`). Equal to CasADi's AD of
        :meth:`exact_map` to rounding, at about half the cost for up to four directions.
        Options as for :meth:`exact_map`; built once per option set and cached."""
        from slipcas.maps.exact import build_exact_tangent

        opts = self.map_options("exact", {"steps": steps, "looped": looped, "precision": precision})
        if not isinstance(energy, bool):
            raise ArgumentError(f"energy must be True or False, got {energy!r}")
        if isinstance(directions, bool) or not isinstance(directions, int) or directions < 1:
            raise ArgumentError(f"directions must be a positive int, got {directions!r}")
        prec = opts.get("precision", "double")
        key = (("exact_tangent", directions, opts["steps"], opts["looped"]) + (() if energy else ("without_energy",))
               + (() if prec == "double" else (prec,)))
        return self.cached_function(
            key, lambda: build_exact_tangent(self, directions, opts["steps"], opts["looped"], energy, precision=prec))

    def approx_map(self, **options) -> ca.Function:
        """The approximate analytic return map (the thesis' AAS), same signature as
        :meth:`exact_map`. Options are model specific (see :mod:`slipcas.maps.approx.common`)."""
        from slipcas.maps.approx.common import build_approx_map

        opts = self.map_options("approx", options)
        key = ("approx",) + tuple(sorted(opts.items()))
        return self.cached_function(key, lambda: build_approx_map(self, **opts))

    def map(self, kind: str = "exact", backend: str = "vm", **options) -> Any:
        """The return map as a :class:`~slipcas.maps.return_map.ReturnMap`: ``.step``,
        ``.function``, ``.jacobian(wrt)`` (inlined, compiled with ``backend="c"``) and
        ``.batch(n)``. One object per (kind, options, backend), cached and thread-safe.

        Parameters
        ----------
        kind : {"exact", "approx"}
            The exact map (options ``steps``, ``looped``) or the AAS map.
        backend : {"vm", "c"}
            CasADi's virtual machine, or C compiled by the system compiler (cached).
        **options
            The map's options (see :meth:`map_options`).

        Raises
        ------
        ArgumentError
            A ``ValueError`` naming a bad ``kind``, ``backend`` or option.
        """
        from slipcas.maps.return_map import BACKENDS, ReturnMap

        if backend not in BACKENDS:
            raise ArgumentError(f"backend must be 'vm' or 'c', got {backend!r}")
        opts = self.map_options(kind, options)
        key = ("return_map", kind, backend) + tuple(sorted(opts.items()))
        return self.cached_function(key, lambda: ReturnMap(self, kind, backend, opts))

    def cached_function(self, key: tuple, builder) -> Any:
        """Cache any Function (or other object) derived from this model, built once by
        ``builder()`` (used by controllers). Thread-safe: concurrent callers with the same
        key get the same object."""
        with self._maps_lock:
            if key not in self._maps:
                self._maps[key] = builder()
            return self._maps[key]

    # ------------------------------------------------------------------ numeric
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
            Options of that map (:meth:`map_options`).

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
        from slipcas.maps.trajectory import stride_trajectory

        return stride_trajectory(self, X, u, p, samples=samples)

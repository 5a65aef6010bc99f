"""The hopper model base: constants, the one definition of the stance dynamics, and the
hooks through which controllers, tables and code generation learn a model's differences.

Maps are *methods over a model*: :mod:`slipcas.maps.exact` and :mod:`slipcas.maps.approx.common`
build ``casadi.Function`` objects from the symbolic pieces defined here. A model gets its
map factory (``exact_map``, ``approx_map``, ``map``, ``map_options``, ``cached_function``:
:class:`~slipcas.maps.factory.MapFactory`) and its numeric front end (``check_arguments``,
``evaluate``, ``step``, ``trajectory``: :class:`~slipcas.maps.front_end.NumericFrontEnd`)
from its base classes; the maps are cached on the model by their option dataclasses.
"""
from __future__ import annotations

import abc
import math
from typing import Any, Callable, ClassVar, Sequence

import casadi as ca
import numpy as np

from slipcas.arguments import as_vector
from slipcas.arguments import finite_float as _finite_float
from slipcas.errors import ArgumentError
from slipcas.maps.cache import BuildCache
from slipcas.maps.factory import MapFactory, options_key
from slipcas.maps.front_end import NumericFrontEnd

__all__ = ["DEFAULT_TAU_MAX", "STANCE_STATE", "Expr", "HopperModel", "as_vector", "options_key"]

#: what the model's symbolic hooks take and return: a CasADi expression (SX or MX; the graph
#: builders are generic over both) or a plain number (the numeric reference evaluates the
#: same hooks on floats), so Any to a type checker
Expr = Any

#: state integrated in stance: leg angle (rad), its rate (rad/s), leg length (m),
#: its rate (m/s), energy dissipated by the damper (J), work done by the hip (J)
STANCE_STATE = ("theta", "theta_d", "rho", "rho_d", "E_damp", "W_hip")


#: the hip torque limit (N m) every part of the package assumes unless told otherwise: the
#: deadbeat's ``|tau0|`` bound (:class:`~slipcas.control.DeadbeatLimits`), so the tables and
#: the exported controller, and the torque clip of
#: :class:`~slipcas.control.plants.RobotPlant`; about three times the 7 N m constant stance
#: torque of the thesis robot's open-loop runs (section 4.3), so that a table built for the
#: default robot is not saturated by it
DEFAULT_TAU_MAX = 20.0


class HopperModel(MapFactory, NumericFrontEnd, abc.ABC):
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
    #: body mass (kg), leg rest length (m), gravity (m/s^2), leg mass (kg): set once in
    #: ``__init__`` (see :attr:`constants`)
    m: float
    rho0: float
    g: float
    m_leg: float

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
        self._maps = BuildCache()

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

    def __setstate__(self, state: dict) -> None:
        """After unpickling or copying: an empty cache of its own (CasADi Functions are
        rebuilt on demand); pickles without ``m_leg`` get 0."""
        state = dict(state)
        state.setdefault("m_leg", 0.0)
        state.pop("_maps_lock", None)
        state["_maps"] = BuildCache()
        self.__dict__.update(state)

    # ------------------------------------------------------------------ symbolic
    @abc.abstractmethod
    def touchdown_length(self, u: Expr) -> Expr:
        """Leg length at touchdown (m) as an expression of the controls."""

    def torque(self, t: Expr, u: Expr, on: Expr = 1) -> Expr:
        """Hip torque (N m) at stance time ``t`` (s since touchdown), times the switch
        ``on`` (1/0, may be symbolic) that selects the ramp's active part. Zero by default."""
        return 0 * t

    def torque_end_time(self, u: Expr) -> Expr | None:
        """Stance time (s) at which the hip torque switches off, or None if it has no kink."""
        return None

    @abc.abstractmethod
    def liftoff_residual(self, x: Expr, u: Expr, p: Expr) -> Expr:
        """A length (m), positive in stance after bottom, that falls through zero at
        liftoff."""

    @abc.abstractmethod
    def argument_ok(self, u: Expr, p: Expr) -> Expr:
        """Symbolic 1/0: the controls and parameters are admissible."""

    def leg_force(self, x: Expr, p: Expr) -> Expr:
        """Leg force along the leg, compression positive (N): ``k(rho0-rho) - d rho_d``."""
        return p[0] * (self.rho0 - x[2]) - p[1] * x[3]

    @property
    def liftoff_ratio(self) -> float:
        """``m/(m + m_leg)``: the factor (4.3) of the stopper collision on the radial speed."""
        return self.m / (self.m + self.m_leg)

    def stopper_collision(self, x: Expr) -> Expr:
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

    def stopper_loss(self, x: Expr) -> Expr:
        """Kinetic energy (J) of the body lost in the stopper collision at the liftoff state
        ``x``: ``m rho_d**2 (1 - r**2)/2`` with ``r = m/(m + m_leg)`` (0 when ``m_leg = 0``)."""
        if not self.m_leg:
            return 0
        r = self.liftoff_ratio
        return self.m * x[3] ** 2 * (1 - r**2) / 2

    def stance_rhs(self, t: Expr, x: Expr, u: Expr, p: Expr, torque_on: Expr = 1) -> Expr:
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

    def latch_length(self, u: Expr) -> Expr | None:
        """Leg length (m) at which the leg latches and lifts off before its force vanishes,
        as an expression of the controls, or None when the model has no latch."""
        return None

    def passive_controls(self, theta: Expr, t_s: Expr) -> Expr:
        """Controls (3) at touchdown angle ``theta`` (rad) that inject and remove no actuator
        energy (the deadbeat seed's reference stride); ``t_s`` (s) is a stance-time guess."""
        raise NotImplementedError(f"{type(self).__name__} defines no passive controls")

    def deadbeat_controls(self, v: Expr, latch_edge: Callable[[Expr], Expr]) -> Expr:
        """Controls (3) from the deadbeat unknowns ``v``; ``latch_edge(theta)`` gives the
        force-liftoff leg length (m) of the inverted map (built only when called).
        Default: the unknowns are the controls."""
        return ca.vertcat(*[v[i] for i in range(3)])

    def deadbeat_margins(self, v: Expr, u: Expr, t_lo: Expr, x_b: Expr,
                         limits: Any) -> tuple[list[Expr], Expr | None]:
        """Model-specific limit margins (each >= 0 when respected, in its own unit) and the
        extra residual of the deadbeat system (None when the unknowns are just the two apex
        equations' worth). ``t_lo`` (s) and ``x_b`` (stance state at bottom) are the map's."""
        return [], None

    def deadbeat_seed(self, theta: Expr, ok: Expr, dE: Expr, sweep: Expr, t_lo: Expr, t_s: Expr, p: Expr,
                      latch_edge: Callable[[Expr], Expr]) -> Expr:
        """Energy-balance seed of the deadbeat unknowns at touchdown angle ``theta`` (rad):
        ``dE`` (J) is the energy the stride must gain relative to the passive stride, which
        sweeps ``sweep`` (rad) in stance and lifts off after ``t_lo`` (s); ``ok`` (1/0) says
        that stride completed; ``t_s`` (s) is the stance-time guess; ``p`` is ``[k, d]``."""
        raise NotImplementedError(f"{type(self).__name__} defines no deadbeat seed")

    def deadbeat_bounds(self, limits: Any) -> tuple[list[float], list[float]]:
        """Lower and upper bounds of the deadbeat unknowns for the Ipopt fallback."""
        raise NotImplementedError(f"{type(self).__name__} defines no deadbeat bounds")

    def deadbeat_limit_defaults(self) -> dict[str, float]:
        """Default :class:`~slipcas.control.DeadbeatLimits` fields: touchdown angle in
        ``[-pi/3, pi/6]`` rad, leg length >= ``0.6 rho0`` m, latch margin ``0.01 rho0`` m,
        ``|tau0| <= 20`` N m, ``t_f`` in ``[0.02, 0.3]`` s."""
        return dict(theta_min=-math.pi / 3, theta_max=math.pi / 6, rho_min=0.6 * self.rho0,
                    latch_margin=0.01 * self.rho0, tau_max=DEFAULT_TAU_MAX, t_f_min=0.02, t_f_max=0.3)

    def deadbeat_limits_text(self, limits: Any) -> str:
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

    def _check_controls(self, u: np.ndarray) -> None:
        """Model-specific control checks (raise ValueError) of
        :meth:`~slipcas.maps.front_end.NumericFrontEnd.check_arguments`."""

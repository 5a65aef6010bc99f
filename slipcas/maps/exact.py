"""The exact apex-to-apex return map (the thesis' "ESM") as one ``casadi.Function``.

Construction (see README, "How the exact map works"):

1. apex -> touchdown in closed form (ballistic flight), converted to polar stance state;
2. touchdown -> bottom: a shooting segment of fixed-step 8th-order Runge-Kutta whose
   duration ``T_b`` is the unknown of a ``fast_newton`` rootfinder on ``rho_d = 0``;
3. bottom -> liftoff: a second segment whose duration is the root of the liftoff
   condition (:meth:`~slipcas.models.base.HopperModel.liftoff_residual`);
4. liftoff -> apex in closed form.

Each event is found with a *first-root guarantee*. The segment is integrated over
the duration the damped linear oscillator about its start predicts, plus one probe
step of half that past its end. On every step between two nodes the event function
(positive before the event) is represented by the cubic Hermite interpolant of its
values and rates at the nodes; the first step whose end node is non-positive, or whose
cubic dips to zero at one of :data:`DIP_POINTS`, brackets the event. Bisection on the
cubic seeds ``fast_newton`` on a short closing segment from the bracket's start node,
and a root outside the bracket is rejected (``SOLVER_FAILED``), never accepted. The
liftoff search also brackets the end of the leg's extension (``rho_d`` falling to 0):
if that comes first the stance ends without liftoff (``OVERDAMPED``). A liftoff segment
that ends with the leg still extending is continued (a CasADi ``conditional``: no cost
otherwise) over :data:`CONTINUATION_STEPS` more steps. The fall checks (leg length,
leg angle) cover every node up to the event, the Hermite midpoint of every step, the
closing segment and the event state. A segment in which the hip torque ramp ends is
split at the ramp's end, so the integrator never steps across the kink; its steps are
shared between the two parts (:func:`split_schedule`). The exact
derivatives of the discretised map with respect to ``X``, ``u`` and ``p`` are forward
tangents assembled piece by piece (:func:`build_exact_tangent`, :mod:`slipcas.maps.tangent`;
the bracket selection and seed are piecewise constant, each event time's tangent is the
implicit function theorem's on its closing segment). CasADi's AD through the rootfinders
agrees with them to the RK8 step's error (the rootfinders' derivative is the event's time
rate, :data:`NEWTON_STEP_TOL`'s neighbours), or exactly with ``event_jacobian="ad"``.
Everything here can be exported with CasADi's C code generator.
"""
from __future__ import annotations

import math
import numbers
from dataclasses import dataclass
from typing import Any, ClassVar

import casadi as ca

from slipcas.errors import ArgumentError, Status
from slipcas.maps.hybrid import cartesian_velocity, finite_all, status_chain, touchdown_state
from slipcas.maps.integrate import Rhs, integrate_fixed, rk8_step
from slipcas.maps.outputs import MAP_OUTPUTS, map_function
from slipcas.maps.tangent import Dual, NominalEvaluator, TangentEvaluator, nominal
from slipcas.precision import DOUBLE, Tolerances, check_precision, precision_option, tolerances

#: fixed RK8 steps per stance segment (per torque sub-interval for TD-SLIP)
DEFAULT_STEPS = 8
#: evaluate the RK8 steps as a loop over one step Function (see build_exact_map)
LOOPED = False


@dataclass(frozen=True)
class ExactMapOptions:
    """The complete, validated options of the exact map (:func:`build_exact_map`), every
    default written out: equal maps have equal options, so an instance is the map's cache
    key. Construction validates; :meth:`from_options` also refuses unknown names.

    Attributes
    ----------
    steps : int
        RK8 steps per stance segment (default :data:`DEFAULT_STEPS`; None means it).
    looped : bool
        The steps as a loop over one step Function (see :func:`build_exact_map`).
    precision : {"double", "single"}
        The arithmetic of the event solves' stopping rules (None means double).
    energy : bool
        False: the energy integrals left out of the stance (:class:`WithoutEnergy`).

    Raises
    ------
    ArgumentError
        A ``ValueError`` naming the option and its bad value.
    """

    # (the stored, validated types: construction also takes None for steps and precision, a
    # float steps with an integer value and 0/1 for looped, and stores them as these)
    steps: int = DEFAULT_STEPS
    looped: bool = LOOPED
    precision: str = "double"
    energy: bool = True

    #: the options :meth:`from_options` (the ``map_options("exact", ...)`` dict) knows
    NAMES: ClassVar[tuple[str, ...]] = ("looped", "precision", "steps")

    def __post_init__(self) -> None:
        steps = DEFAULT_STEPS if self.steps is None else self.steps
        if (isinstance(steps, bool) or not isinstance(steps, numbers.Real) or not float(steps).is_integer()
                or steps < 1):
            raise ArgumentError(f"steps must be a positive integer, got {steps!r}")
        if self.looped not in (True, False):
            raise ArgumentError(f"looped must be True or False, got {self.looped!r}")
        precision = "double" if self.precision is None else check_precision(self.precision)
        if not isinstance(self.energy, bool):
            raise ArgumentError(f"energy must be True or False, got {self.energy!r}")
        object.__setattr__(self, "steps", int(steps))
        object.__setattr__(self, "looped", bool(self.looped))
        object.__setattr__(self, "precision", precision)

    @classmethod
    def from_options(cls, options: dict[str, Any] | None = None, energy: bool = True) -> "ExactMapOptions":
        """The options from a dict of :attr:`NAMES` (``energy`` apart: it is not a map option of
        :meth:`~slipcas.models.base.HopperModel.map_options`)."""
        options = dict(options or {})
        unknown = sorted(set(options) - set(cls.NAMES))
        if unknown:
            raise ArgumentError(f"unknown option(s) {unknown} for the exact map (known: {list(cls.NAMES)})")
        return cls(options.get("steps", DEFAULT_STEPS), options.get("looped", LOOPED),
                   options.get("precision", "double"), energy)

    def as_dict(self) -> dict[str, Any]:
        """``steps``, ``looped`` and (only when single) ``precision``: the dict
        :meth:`~slipcas.models.base.HopperModel.map_options` returns."""
        return {"steps": self.steps, "looped": self.looped, **precision_option(self.precision)}
#: RK8 steps of the short closing segment on which each event time is solved (and of the
#: probe step): the segment is at most one step of its stance segment long (the probe's
#: bracket: a little past the guess), so one RK8 step integrates it about as accurately as
#: the stance's own steps; over 3,000 random strides per model the 8-step map's apex is as
#: far from a 48-step reference with 1 as with 2 (largest relative error SLIP 1.9e-13 /
#: 1.8e-13, TD-SLIP 1.2e-11 both) at 15-20 % less cost
REFINE_STEPS = 1
#: length of the probe step past the guessed segment end, as a fraction of the guess
#: (the SLIP liftoff guess falls short by more in ~0.5 % of Table 3.1 strides, up to a
#: factor 2.1: those take the continuation; a longer probe makes the Hermite dip test
#: on it too coarse)
MAX_REFINE = 0.5
#: rootfinder settings: stopping tolerance on the event residual, iteration cap
NEWTON_ABSTOL = DOUBLE.event_abstol  # (single precision: slipcas.precision.SINGLE)
NEWTON_MAX_ITER = 20
#: Newton's derivative on a closing segment (``event_jacobian="rate"``, the default of
#: :func:`build_exact_map`) is the event function's time rate at the segment's end
#: (:func:`_event_rate`, one stance right-hand side), not CasADi's AD of the RK8 steps
#: (``"ad"``: about 1.5 closing segments more, and much more for a closing segment split at
#: TD-SLIP's torque end): the two differ by the step's error, so Newton's steps change by
#: that fraction and its root (set by the residual, not the derivative) not at all.
#: CasADi's rootfinder also takes this derivative for its implicit-function sensitivities,
#: so CasADi's AD of the map agrees with the exact derivatives of the discretised map (the
#: forward tangents, :func:`build_exact_tangent`, and ``ReturnMap.jacobian``, which
#: differentiate the closing segments themselves) to that error only (1e-8 relative per
#: entry at worst in tests/test_exact_map_tangent.py)
#: ... and Newton stops after a step below this (s): convergence is quadratic, so the
#: iterate after such a step is off by about ``|r''/(2 r')| step**2`` (below 1e-15 s for
#: the stance events, whose ``|r''/(2 r')|`` is of order 10 /s) and its residual is far below
#: NEWTON_ABSTOL. The seed of :data:`SEED_BISECTIONS` bisections on the Hermite cubic is
#: already within this of the root on most strides, so one residual-and-Jacobian
#: evaluation of the closing segment usually settles the event (with 12 bisections and
#: 1e-10 it took two or three: the exact map 18 % cheaper for TD-SLIP, 11 % for SLIP)
NEWTON_STEP_TOL = DOUBLE.event_step_tol
#: the leg collapsing below this fraction of rho0 puts the hip on the ground (the
#: dynamics are singular at rho = 0); checked before the leg angle, which a collapse
#: sends spinning
HIP_MIN_LEG = 0.05
#: a solved event residual above this (m/s for bottom, m for liftoff) is a failure
RESIDUAL_TOL = DOUBLE.event_residual
#: fixed-point iterations of the damped linear-oscillator liftoff-time guess
LIFTOFF_GUESS_ITER = 6
#: interior points (fractions of a step) at which the cubic Hermite interpolant of an
#: event function, built from its values and rates at the two nodes, is checked for a
#: dip below zero between nodes
DIP_POINTS = (0.25, 0.5, 0.75)
#: bisection steps on that cubic that seed Newton inside the bracket: the seed is the
#: cubic's root to ``2**-30`` of a step, so its error is the cubic's own (below
#: NEWTON_STEP_TOL on most strides), not the bisection's
SEED_BISECTIONS = 30
#: RK8 steps of the continuation searched, only when needed, past a liftoff segment
#: that ends with the leg still extending and no liftoff (a slow, heavily damped
#: extension that lifts off late, usually falling), and their length in steps of the
#: main segment: it covers 32 guessed liftoff durations. A stride that takes it costs
#: about 13x an ordinary one (222 us against 17 us for the compiled SLIP Jacobian).
CONTINUATION_STEPS = 128
CONTINUATION_STRIDE = 2
#: ... evaluated as a loop of CONTINUATION_STEPS / CONTINUATION_CHUNK loops of this many
CONTINUATION_CHUNK = 16
#: a Newton root counts as inside its bracket within this fraction of the bracket's step
BRACKET_SLACK = DOUBLE.bracket_slack


def _oscillator(model, x, p):
    """Damped linear radial oscillator about stance state x: (sigma, omega_d, offset)."""
    theta, theta_d, rho = x[0], x[1], x[2]
    k, d = p[0], p[1]
    m = model.m
    w2 = k / m + 3 * theta_d**2
    f0 = rho * theta_d**2 - model.g * ca.cos(theta) + k / m * (model.rho0 - rho)
    e = f0 / w2
    sigma = d / (2 * m)
    wd = ca.sqrt(ca.fmax(w2 - sigma**2, 0.01 * w2))
    return sigma, wd, e


def bottom_time_guess(model, x, p):
    """Time (s) from touchdown to the first zero of rho_d of the linear oscillator."""
    sigma, wd, e = _oscillator(model, x, p)
    A = -e
    B = (x[3] + sigma * A) / wd
    C = x[3]
    D = -sigma * B - wd * A
    return ca.atan2(-C, D) / wd


def _rise_time(sigma, wd, a, b, q, iterations: int = LIFTOFF_GUESS_ITER, tiny: float = DOUBLE.tiny):
    """First ``t > 0`` at which ``exp(-sigma t) (a cos(wd t) + b sin(wd t))`` rises to
    ``q`` (fixed-point iteration on the phase), capped at its first maximum."""
    R = ca.fmax(ca.sqrt(a**2 + b**2), tiny)
    phi = ca.atan2(b, -a)
    t = 0 * sigma
    for _ in range(iterations):
        c = -q / R * ca.exp(sigma * t)
        # acos of c clamped to [-1, 1], written so that a clamped c has derivative 0: acos'
        # is infinite at -1 and 1, and infinity times the clamp's zero slope was NaN in every
        # derivative of the map (same values: acos(1) = 0, acos(-1) = pi exactly)
        c_in = ca.fmin(ca.fmax(c, -1), 1)
        arc = ca.if_else(c >= 1, 0, ca.if_else(c <= -1, math.pi, ca.acos(c_in)))
        t = (arc - phi) / wd
    return ca.fmax(t, 0)


def liftoff_time_guess(model, x, u, p, tiny: float = DOUBLE.tiny):
    """Time (s) from bottom to liftoff of the damped linear radial oscillator about the
    bottom state ``x``: the leg force falling to zero, or (SLIP) the leg reaching
    ``rho_lo``, whichever is first; at most the time of the force's first minimum."""
    sigma, wd, e = _oscillator(model, x, p)
    k, d = p[0], p[1]
    # xi = rho - (rho_b + e) = exp(-sigma t) (A cos + B sin); xi' = exp(-sigma t) (C cos + D sin)
    A = -e
    B = (x[3] + sigma * A) / wd
    C = x[3]
    D = -sigma * B - wd * A
    rho_eq = x[2] + e
    # force residual (rho0 - rho) - d/k rho_d = 0  <=>  xi + d/k xi' = rho0 - rho_eq
    t_force = _rise_time(sigma, wd, A + d / k * C, B + d / k * D, model.rho0 - rho_eq, tiny=tiny)
    latch = model.latch_length(u)
    if latch is not None:
        t_len = _rise_time(sigma, wd, A, B, ca.fmin(latch, model.rho0) - rho_eq, tiny=tiny)
        t_force = ca.fmin(t_force, t_len)
    return ca.fmax(t_force, 0.05 * math.pi / wd)


def split_steps(steps: int) -> int:
    """RK8 steps of a segment split at the torque's end (:func:`split_schedule`): the
    segment's ``steps``, or two when ``steps == 1`` (one per part)."""
    return 2 if steps == 1 else steps


def split_schedule(model, t0, T, u, steps: int):
    """Per-step start times, lengths and torque switches of ``steps`` RK8 steps over
    ``[t0, t0+T]`` (``T`` of either sign), or None when the model's hip torque never
    switches off (one uniform schedule, :func:`integrate_fixed`).

    If the torque switches off inside the interval (TD-SLIP ramp end), the interval is
    split there: the part before gets ``n1`` of the ``steps`` steps, the part after the
    rest, ``n1`` the nearest integer to ``steps`` times the first part's share of the
    interval (at least 1 and at most ``steps - 1``), so that no step straddles the kink
    and the steps are about as long as without a split. The node at the switch is node
    ``n1``. ``n1`` is piecewise constant in the inputs (no derivative). With a single
    step (``steps == 1``) each part gets one step instead (two steps in all).

    Returns
    -------
    (t_rows, h_rows, on_rows, times) or None
        Lists of ``n`` expressions each (the steps' start times (s), lengths (s), and
        torque switches 1/0 from each part's midpoint), and the ``n + 1`` node times;
        ``n = split_steps(steps)``.
    """
    t_switch = model.torque_end_time(u)
    if t_switch is None:
        return None
    t_end = t0 + T
    ts = _switch_point(t_switch, t0, t_end)
    # torque switch of each part, from its midpoint (T may be negative: backward)
    on1 = (t0 + ts) / 2 < t_switch
    on2 = (ts + t_end) / 2 < t_switch
    if steps == 1:
        return [t0, ts], [ts - t0, t_end - ts], [on1, on2], [t0, ts, t_end]
    share = ca.if_else(T != 0, (ts - t0) / ca.if_else(T != 0, T, 1), 0)
    n1 = ca.fmin(ca.fmax(ca.floor(steps * share + 0.5), 1), steps - 1)
    h1 = (ts - t0) / n1
    h2 = (t_end - ts) / (steps - n1)
    t_rows, h_rows, on_rows = [], [], []
    for i in range(steps):
        first = i < n1
        t_rows.append(ca.if_else(first, t0 + i * h1, ts + (i - n1) * h2))
        h_rows.append(ca.if_else(first, h1, h2))
        on_rows.append(ca.if_else(first, on1, on2))
    return t_rows, h_rows, on_rows, t_rows + [t_end]


def segment_nodes(model, x0, t0, T, u, p, steps: int) -> list:
    """Stance states at the nodes of ``[t0, t0+T]`` integrated with ``steps`` RK8 steps
    (split at the hip torque's switch as :func:`split_schedule` says; a part of zero
    length repeats its start node)."""
    plan = split_schedule(model, t0, T, u, steps)
    if plan is None:
        return integrate_fixed(lambda t, x: model.stance_rhs(t, x, u, p), x0, t0, T, steps)
    nodes = [x0]
    for t_i, h_i, on_i in zip(*plan[:3]):
        nodes.append(rk8_step(_switched_rhs(model, u, p, on_i), nodes[-1], t_i, h_i))
    return nodes


def _switched_rhs(model, u, p, on) -> Rhs:
    """The stance right-hand side ``(t, x)`` with the torque switch ``on`` of one step."""
    return lambda t, x: model.stance_rhs(t, x, u, p, on)


def rk8_step_function(model) -> ca.Function:
    """SX Function ``(x, t, h, u, p, on) -> x_next``: one RK8 step of the stance, the
    hip-torque switch ``on`` (1/0) held over the step. Cached on the model."""

    def build():
        x = ca.SX.sym("x", 6)
        t, h, on = ca.SX.sym("t"), ca.SX.sym("h"), ca.SX.sym("on")
        u, p = ca.SX.sym("u", 3), ca.SX.sym("p", 2)
        x_next = rk8_step(lambda tt, xx: model.stance_rhs(tt, xx, u, p, on), x, t, h)
        return ca.Function("stance_rk8_step", [x, t, h, u, p, on], [x_next],
                           ["x", "t", "h", "u", "p", "on"], ["x_next"])

    return model.cached_function(("stance_rk8_step",), build)


def _looped_rows(model, x0, t_row, h_row, on_row, u, p) -> list:
    """RK8 steps with the given start times, lengths and torque switches (1 x n rows)
    as one ``mapaccum`` call (MX)."""
    n = t_row.size2()
    acc = rk8_step_function(model).mapaccum("stance_steps", n)
    out = acc(x0, t_row, h_row, ca.repmat(u, 1, n), ca.repmat(p, 1, n), on_row)
    return [x0] + ca.horzsplit(out)


def _looped(model, x0, t0, T, u, p, on, steps: int) -> list:
    """``steps`` equal RK8 steps over ``[t0, t0+T]`` as one ``mapaccum`` call (MX)."""
    h = T / steps
    t_row = t0 + h * ca.DM(range(steps)).T
    return _looped_rows(model, x0, t_row, ca.repmat(h, 1, steps), ca.repmat(on, 1, steps), u, p)


def segment_nodes_looped(model, x0, t0, T, u, p, steps: int) -> list:
    """As :func:`segment_nodes`, with the steps as a loop over one step Function:
    much smaller code and cheaper derivatives than the unrolled expression."""
    plan = split_schedule(model, t0, T, u, steps)
    if plan is None:
        return _looped(model, x0, t0, T, u, p, 1, steps)
    t_rows, h_rows, on_rows = (ca.hcat(r) for r in plan[:3])
    return _looped_rows(model, x0, t_rows, h_rows, on_rows, u, p)


def _switch_point(t_switch, t0, t_end):
    """``t_switch`` clamped into the interval between ``t0`` and ``t_end`` (either order)."""
    return ca.fmin(ca.fmax(t_switch, ca.fmin(t0, t_end)), ca.fmax(t0, t_end))


def stance_nodes(model, steps: int, looped: bool = False) -> ca.Function:
    """Function ``(x0, t0, T, u, p) -> (nodes, times)``: the stance integrated over
    ``[t0, t0+T]``, all node states (6 x M) and their times (1 x M).

    For a model whose hip torque switches off (TD-SLIP), both forms select at run time
    between the torque on throughout, off throughout, and the split at the switch
    (:func:`split_schedule`: the ``steps`` steps shared between the two parts); all three
    lay out the same ``steps + 1`` nodes and cost ``steps`` steps. The unrolled form
    (``steps >= 2``) selects the steps' schedule in one SX graph
    (:func:`selected_schedule`), the looped one with a CasADi ``conditional``.
    """
    if model.torque_end_time(ca.SX.sym("u", 3)) is None:
        return _stance_nodes_plain(model, steps, looped)
    if not looped and steps >= 2:
        return _stance_nodes_selected(model, steps)
    parts = [_stance_nodes_single(model, steps, on, looped) for on in (1, 0)]
    return _switched(model, "stance_nodes", parts, _stance_nodes_plain(model, steps, looped),
                     ["nodes", "times"])


def _stance_nodes_plain(model, steps: int, looped: bool) -> ca.Function:
    sym = ca.MX if looped else ca.SX
    x0 = sym.sym("x0", 6)
    t0 = sym.sym("t0")
    T = sym.sym("T")
    u = sym.sym("u", 3)
    p = sym.sym("p", 2)
    nodes = (segment_nodes_looped if looped else segment_nodes)(model, x0, t0, T, u, p, steps)
    times = segment_times(model, t0, T, u, steps)
    return ca.Function(
        "stance_nodes_split" if model.torque_end_time(u) is not None else "stance_nodes",
        [x0, t0, T, u, p], [ca.hcat(nodes), ca.hcat(times)],
        ["x0", "t0", "T", "u", "p"], ["nodes", "times"],
    )


def selected_schedule(model, t0, T, u, steps: int):
    """The per-step schedule of :func:`stance_nodes` for a model whose hip torque switches
    off, as one SX expression: ``(t_rows, h_rows, on_rows, times)`` (as
    :func:`split_schedule`), selecting per step between the torque on throughout, off
    throughout (``steps`` equal steps, node times ``t0 + T i / steps``) and the split
    (:func:`split_schedule`).

    The steps' start times, lengths and torque switches are scalar selections, and the RK8
    steps take the switch as a symbol (``on * tau``: exact for 0 and 1), so one set of
    ``steps`` RK8 steps serves all three cases. It gives the numbers of the CasADi
    ``conditional`` over the three (:func:`_switched`, kept for ``looped``) to the last
    bit, as a plain SX graph: the event rootfinders' oracles stay SX, and their Jacobians
    one SX graph (the conditional made each TD-SLIP event's ``fast_newton`` cost three to
    four closing segments instead of one and a half). Needs ``steps >= 2`` (with one step
    the split has two and the single cases one)."""
    t_switch = model.torque_end_time(u)
    lo, hi = ca.fmin(t0, t0 + T), ca.fmax(t0, t0 + T)
    on_all = t_switch >= hi
    off_all = ca.logic_and(ca.logic_not(on_all), t_switch <= lo)
    single = ca.logic_or(on_all, off_all)
    t_s, h_s, on_s, times_s = split_schedule(model, t0, T, u, steps)
    h = T / steps
    t_rows, h_rows, on_rows, times = [], [], [], []
    for i in range(steps):
        t_rows.append(ca.if_else(single, t0 + i * h, t_s[i]))
        h_rows.append(ca.if_else(single, h, h_s[i]))
        on_rows.append(ca.if_else(on_all, 1, ca.if_else(off_all, 0, on_s[i])))
    for i in range(steps + 1):
        times.append(ca.if_else(single, t0 + T * i / steps, times_s[i]))
    return t_rows, h_rows, on_rows, times


def _stance_nodes_selected(model, steps: int) -> ca.Function:
    """:func:`stance_nodes` over :func:`selected_schedule` (SX)."""
    x0, t0, T = ca.SX.sym("x0", 6), ca.SX.sym("t0"), ca.SX.sym("T")
    u, p = ca.SX.sym("u", 3), ca.SX.sym("p", 2)
    nodes = _selected_nodes(model, x0, t0, T, u, p, steps)
    times = selected_schedule(model, t0, T, u, steps)[3]
    return ca.Function("stance_nodes", [x0, t0, T, u, p], [ca.hcat(nodes), ca.hcat(times)],
                       ["x0", "t0", "T", "u", "p"], ["nodes", "times"])


def _selected_nodes(model, x0, t0, T, u, p, steps: int) -> list:
    nodes = [x0]
    for t_i, h_i, on_i in zip(*selected_schedule(model, t0, T, u, steps)[:3]):
        nodes.append(rk8_step(_switched_rhs(model, u, p, on_i), nodes[-1], t_i, h_i))
    return nodes


def _stance_nodes_single(model, steps: int, on: int, looped: bool = False) -> ca.Function:
    """One part with the torque switch fixed, in the split's node layout."""
    sym = ca.MX if looped else ca.SX
    x0, t0, T = sym.sym("x0", 6), sym.sym("t0"), sym.sym("T")
    u, p = sym.sym("u", 3), sym.sym("p", 2)
    if looped:
        nodes = _looped(model, x0, t0, T, u, p, on, steps)
    else:
        nodes = integrate_fixed(lambda t, x: model.stance_rhs(t, x, u, p, on), x0, t0, T, steps)
    times = [t0 + T * i / steps for i in range(steps + 1)]
    pad = split_steps(steps) - steps  # the split's layout: split_steps(steps) + 1 nodes (one more for steps == 1)
    nodes += [nodes[-1]] * pad
    times += [times[-1]] * pad
    return ca.Function(f"stance_nodes_{'on' if on else 'off'}", [x0, t0, T, u, p],
                       [ca.hcat(nodes), ca.hcat(times)], ["x0", "t0", "T", "u", "p"], ["nodes", "times"])


def _switched(model, name: str, cases: list, split: ca.Function, out_names: list) -> ca.Function:
    """MX Function ``(x0, t0, T, u, p) -> outputs`` evaluating only one of
    ``cases[0]`` (torque on over the whole interval), ``cases[1]`` (off) or ``split``."""
    x0, t0, T = ca.MX.sym("x0", 6), ca.MX.sym("t0"), ca.MX.sym("T")
    u, p = ca.MX.sym("u", 3), ca.MX.sym("p", 2)
    t_switch = model.torque_end_time(u)
    lo, hi = ca.fmin(t0, t0 + T), ca.fmax(t0, t0 + T)
    index = ca.if_else(t_switch >= hi, 0, ca.if_else(t_switch <= lo, 1, 2))
    sw = ca.Function.conditional(f"{name}_switch", cases, split)
    out = sw(index, x0, t0, T, u, p)
    out = out if isinstance(out, (list, tuple)) else [out]
    return ca.Function(name, [x0, t0, T, u, p], list(out), ["x0", "t0", "T", "u", "p"], out_names)


def segment_times(model, t0, T, u, steps: int) -> list:
    """Times (s) of the nodes returned by :func:`segment_nodes`."""
    plan = split_schedule(model, t0, T, u, steps)
    if plan is None:
        return [t0 + T * i / steps for i in range(steps + 1)]
    return plan[3]


def _hermite(g0, m0, g1, m1, s):
    """Cubic Hermite interpolant on ``s in [0, 1]`` of values ``g0``, ``g1`` and slopes
    ``m0``, ``m1`` (already multiplied by the step length)."""
    s2 = s * s
    s3 = s2 * s
    return (2 * s3 - 3 * s2 + 1) * g0 + (s3 - 2 * s2 + s) * m0 + (3 * s2 - 2 * s3) * g1 + (s3 - s2) * m1


def _step_crosses(g0, m0, g1, m1, h):
    """1 where a step of length ``h`` brackets a zero of the event function: its end node is
    non-positive or its Hermite cubic dips to zero at one of ``DIP_POINTS`` (a repeated node,
    as an empty torque part gives, is no step)."""
    c = g1 <= 0
    for sj in DIP_POINTS:
        c = ca.logic_or(c, _hermite(g0, m0, g1, m1, sj) <= 0)
    return ca.logic_and(c, h > 0)


def _cubic_first_root(g0, m0, g1, m1):
    """First root of the Hermite cubic of a bracketing step, as a fraction of the step.

    Sub-bracket: the first of the dip points (or the end) where the cubic is <= 0, then
    ``SEED_BISECTIONS`` bisections inside it (fixed count: code-generatable).
    """
    pts = (0.0,) + tuple(DIP_POINTS) + (1.0,)
    sa, sb = ca.SX(pts[-2]), ca.SX(1.0)
    for j in reversed(range(1, len(pts))):
        c = _hermite(g0, m0, g1, m1, pts[j]) <= 0
        sa = ca.if_else(c, pts[j - 1], sa)
        sb = ca.if_else(c, pts[j], sb)
    for _ in range(SEED_BISECTIONS):
        mid = (sa + sb) / 2
        pos = _hermite(g0, m0, g1, m1, mid) > 0
        sa = ca.if_else(pos, mid, sa)
        sb = ca.if_else(pos, sb, mid)
    return (sa + sb) / 2


def first_crossing(model, name: str, g, n_nodes: int, stop=None) -> ca.Function:
    """SX Function bracketing the *first* zero of an event function over a segment's nodes.

    ``g(x, u, p)`` is positive from the segment's start until the event. Over each step
    between two nodes, ``g`` is represented by the cubic Hermite interpolant of its
    values and time rates (``dg/dx * f(x)``) at the nodes; a step contains a crossing if
    ``g`` is non-positive at its end node or the cubic dips to zero at one of
    :data:`DIP_POINTS`. The first such step is the bracket; bisection on the cubic
    inside it gives the Newton seed.

    ``(nodes, times, u, p) -> (found, x_a, t_a, h_a, seed, index, stop_before, t_stop)``:
    ``x_a``, ``t_a`` the bracket's start node and time, ``h_a`` its length (s),
    ``seed`` the seed offset from ``t_a`` (s), ``index`` the bracket's step (or
    ``n_nodes - 1``). With ``stop(x, u, p)`` (positive, falling through zero when the
    segment ends without the event: the leg stops extending), ``stop_before`` is 1 if it
    crosses in a step before the bracket and ``t_stop`` is the end time of that step.
    """
    nodes = ca.SX.sym("nodes", 6, n_nodes)
    times = ca.SX.sym("times", 1, n_nodes)
    u, p = ca.SX.sym("u", 3), ca.SX.sym("p", 2)
    xs = ca.SX.sym("x", 6)
    gx = g(xs, u, p)
    f_g = ca.Function(f"{name}_g", [xs, u, p], [gx, ca.jtimes(gx, xs, model.stance_rhs(0, xs, u, p, 0))])
    gv = [f_g(nodes[:, i], u, p) for i in range(n_nodes)]
    none = n_nodes - 1
    index = ca.SX(none)
    sel = ca.SX.zeros(12)
    found = ca.SX(0)
    for i in reversed(range(n_nodes - 1)):
        h = times[i + 1] - times[i]
        g0, m0 = gv[i][0], h * gv[i][1]
        g1, m1 = gv[i + 1][0], h * gv[i + 1][1]
        c = _step_crosses(g0, m0, g1, m1, h)
        sel = ca.if_else(c, ca.vertcat(nodes[:, i], times[i], h, g0, m0, g1, m1), sel)
        index = ca.if_else(c, i, index)
        found = ca.logic_or(found, c)
    x_a, t_a, h_a = sel[:6], sel[6], sel[7]
    g0, m0, g1, m1 = sel[8], sel[9], sel[10], sel[11]
    seed = _cubic_first_root(g0, m0, g1, m1) * h_a
    stop_before, t_stop = ca.SX(0), ca.SX(ca.inf)
    if stop is not None:
        sx = stop(xs, u, p)
        f_s = ca.Function(f"{name}_stop", [xs, u, p], [sx, ca.jtimes(sx, xs, model.stance_rhs(0, xs, u, p, 0))])
        sv = [f_s(nodes[:, i], u, p) for i in range(n_nodes)]
        s_index = ca.SX(none)
        for i in reversed(range(n_nodes - 1)):
            h = times[i + 1] - times[i]
            g0, m0 = sv[i][0], h * sv[i][1]
            g1, m1 = sv[i + 1][0], h * sv[i + 1][1]
            c = _step_crosses(g0, m0, g1, m1, h)
            s_index = ca.if_else(c, i, s_index)
            t_stop = ca.if_else(c, times[i + 1], t_stop)
        stop_before = s_index < index
    return ca.Function(
        name, [nodes, times, u, p], [found, x_a, t_a, h_a, seed, index, stop_before, t_stop],
        ["nodes", "times", "u", "p"], ["found", "x_a", "t_a", "h_a", "seed", "index", "stop_before", "t_stop"],
    )


def segment_checks(model, n_nodes: int) -> ca.Function:
    """SX Function ``(nodes, times, t_check, x_a, x_ev, delta, use_ev) -> (theta_absmax, rho_min)``.

    The largest ``|theta|`` (rad) and smallest leg length (m) over the nodes up to
    ``t_check``, the cubic Hermite midpoint of every step between them (a fall between
    nodes), and, if ``use_ev``, the event state ``x_ev`` and the midpoint of the closing
    segment from node ``x_a`` to it (length ``delta``, s).
    """
    nodes = ca.SX.sym("nodes", 6, n_nodes)
    times = ca.SX.sym("times", 1, n_nodes)
    t_check = ca.SX.sym("t_check")
    x_a, x_ev = ca.SX.sym("x_a", 6), ca.SX.sym("x_ev", 6)
    delta, use_ev = ca.SX.sym("delta"), ca.SX.sym("use_ev")

    def midpoint(xa, xb, h):
        th = (xa[0] + xb[0]) / 2 + h * (xa[1] - xb[1]) / 8
        rho = (xa[2] + xb[2]) / 2 + h * (xa[3] - xb[3]) / 8
        return th, rho

    theta_abs = ca.fabs(nodes[0, 0])
    rho_min = nodes[2, 0]
    for i in range(1, n_nodes):
        n = nodes[:, i]
        upto = times[i] <= t_check
        th_m, rho_m = midpoint(nodes[:, i - 1], n, times[i] - times[i - 1])
        theta_abs = ca.if_else(upto, ca.fmax(theta_abs, ca.fmax(ca.fabs(n[0]), ca.fabs(th_m))), theta_abs)
        rho_min = ca.if_else(upto, ca.fmin(rho_min, ca.fmin(n[2], rho_m)), rho_min)
    th_m, rho_m = midpoint(x_a, x_ev, delta)
    theta_abs = ca.if_else(use_ev, ca.fmax(theta_abs, ca.fmax(ca.fabs(x_ev[0]), ca.fabs(th_m))), theta_abs)
    rho_min = ca.if_else(use_ev, ca.fmin(rho_min, ca.fmin(x_ev[2], rho_m)), rho_min)
    return ca.Function(
        "segment_checks", [nodes, times, t_check, x_a, x_ev, delta, use_ev], [theta_abs, rho_min],
        ["nodes", "times", "t_check", "x_a", "x_ev", "delta", "use_ev"], ["theta_absmax", "rho_min"],
    )


def _refinement(model, name: str, event, steps: int, looped: bool = False,
                event_jacobian: str = "rate", tol: Tolerances = DOUBLE) -> tuple[ca.Function, ca.Function]:
    """The short closing segment of an event and its rootfinder.

    Returns ``(refine, rootfinder)``: ``refine(x0, t0, delta, u, p) -> x_end``
    integrates ``[t0, t0 + delta]`` (``delta`` of either sign) in ``steps`` RK8 steps;
    ``rootfinder(delta0, [x0; t0; u; p]) -> delta`` is ``fast_newton`` on
    ``event(refine(...)) = 0`` with the derivative ``event_jacobian`` (``"rate"`` or
    ``"ad"``, see :data:`NEWTON_STEP_TOL`'s neighbours).
    """
    sym = ca.MX if looped else ca.SX
    x0 = sym.sym("x0", 6)
    t0 = sym.sym("t0")
    delta = sym.sym("delta")
    u = sym.sym("u", 3)
    p = sym.sym("p", 2)
    x_end = (segment_nodes_looped if looped else segment_nodes)(model, x0, t0, delta, u, p, steps)[-1]
    refine = ca.Function(f"{name}_refine", [x0, t0, delta, u, p], [x_end],
                         ["x0", "t0", "delta", "u", "p"], ["x_end"])
    if model.torque_end_time(u) is not None and not looped and steps >= 2:  # one SX graph
        x_end = _selected_nodes(model, x0, t0, delta, u, p, steps)[-1]
        refine = ca.Function(f"{name}_refine", [x0, t0, delta, u, p], [x_end],
                             ["x0", "t0", "delta", "u", "p"], ["x_end"])
    elif model.torque_end_time(u) is not None:  # one part, unless the switch is inside
        cases = []
        for on in (1, 0):
            if looped:
                xe = _looped(model, x0, t0, delta, u, p, on, steps)[-1]
            else:
                xe = integrate_fixed(lambda t, x: model.stance_rhs(t, x, u, p, on), x0, t0, delta, steps)[-1]
            cases.append(ca.Function(f"{name}_refine_{'on' if on else 'off'}", [x0, t0, delta, u, p], [xe]))
        refine = _switched(model, f"{name}_refine", cases, refine, ["x_end"])
        x0, t0, delta = ca.MX.sym("x0", 6), ca.MX.sym("t0"), ca.MX.sym("delta")
        u, p = ca.MX.sym("u", 3), ca.MX.sym("p", 2)
        x_end = refine(x0, t0, delta, u, p)
    par = ca.vertcat(x0, t0, u, p)
    r = event(x_end, u, p)
    residual = ca.Function(f"{name}_residual", [delta, par], [r], ["delta", "par"], ["r"])
    opts = {"abstol": tol.event_abstol, "abstolStep": tol.event_step_tol, "max_iter": NEWTON_MAX_ITER,
            "error_on_fail": False}
    if event_jacobian == "rate":  # the event's time rate at the segment's end
        rate = _event_rate(model, name, event)(x_end, t0 + delta, u, p)
        opts["jacobian_function"] = ca.Function(f"{name}_residual_rate", [delta, par], [rate, r], ["delta", "par"],
                                                ["J", "r"])
    elif event_jacobian != "ad":
        raise ValueError(f"event_jacobian must be 'rate' or 'ad', got {event_jacobian!r}")
    rf = ca.rootfinder(name, "fast_newton", residual, opts)
    return refine, rf


def _event_rate(model, name: str, event) -> ca.Function:
    """SX Function ``(x, t, u, p) -> dg/dt``: the time rate ``dg/dx f(t, x)`` of the event
    function ``g = event(x, u, p)`` along the stance dynamics (hip torque on before its end
    time), the derivative of the closing segment's residual in its length up to the RK8
    steps' error."""
    x, t = ca.SX.sym("x", 6), ca.SX.sym("t")
    u, p = ca.SX.sym("u", 3), ca.SX.sym("p", 2)
    t_switch = model.torque_end_time(u)
    on = 1 if t_switch is None else t < t_switch
    g = event(x, u, p)
    return ca.Function(f"{name}_rate", [x, t, u, p], [ca.jtimes(g, x, model.stance_rhs(t, x, u, p, on))],
                       ["x", "t", "u", "p"], ["rate"])


def _interval_flags(model, name: str, g, stop) -> ca.Function:
    """SX Function over one step ``(x0, x1, t0, t1, u, p) -> (c, c_stop, v, theta_abs, rho_min)``:
    the crossing flags of :func:`first_crossing` for the event ``g`` and ``stop``, the
    bracket data ``v = [x0; t0; h; g0; m0; g1; m1]``, and the fall-check values of the
    end node and the step's Hermite midpoint."""
    x0, x1 = ca.SX.sym("x0", 6), ca.SX.sym("x1", 6)
    t0, t1 = ca.SX.sym("t0"), ca.SX.sym("t1")
    u, p = ca.SX.sym("u", 3), ca.SX.sym("p", 2)
    h = t1 - t0
    flags = []
    for fn in (g, stop):
        a, b = fn(x0, u, p), fn(x1, u, p)
        ma = h * ca.jtimes(a, x0, model.stance_rhs(0, x0, u, p, 0))
        mb = h * ca.jtimes(b, x1, model.stance_rhs(0, x1, u, p, 0))
        flags.append((_step_crosses(a, ma, b, mb, h), a, ma, b, mb))
    (c, g0, m0, g1, m1), (c_stop, *_) = flags
    th_m = (x0[0] + x1[0]) / 2 + h * (x0[1] - x1[1]) / 8
    rho_m = (x0[2] + x1[2]) / 2 + h * (x0[3] - x1[3]) / 8
    return ca.Function(
        name, [x0, x1, t0, t1, u, p],
        [c, c_stop, ca.vertcat(x0, t0, h, g0, m0, g1, m1), ca.fmax(ca.fabs(x1[0]), ca.fabs(th_m)), ca.fmin(x1[2], rho_m)],
    )


def _bracket_seed(name: str) -> ca.Function:
    """SX Function ``(g0, m0, g1, m1, h) -> seed`` (s): bisection on the Hermite cubic."""
    g0, m0, g1, m1, h = (ca.SX.sym(n) for n in ("g0", "m0", "g1", "m1", "h"))
    return ca.Function(name, [g0, m0, g1, m1, h], [_cubic_first_root(g0, m0, g1, m1) * h])


def _continuation_step(model) -> ca.Function:
    """SX Function ``(acc, h, u, p) -> acc``: one RK8 step of the liftoff continuation and
    the bookkeeping of :func:`first_crossing` on it, carried in ``acc`` = ``[x (6), t,
    found, x_a (6), t_a, h_a, g0, m0, g1, m1, stopped, t_stop, theta_absmax, rho_min]``."""
    acc = ca.SX.sym("acc", 24)
    h = ca.SX.sym("h")
    u, p = ca.SX.sym("u", 3), ca.SX.sym("p", 2)
    x, t, found, stopped, th, rho = acc[:6], acc[6], acc[7], acc[20], acc[22], acc[23]
    t_switch = model.torque_end_time(u)
    on = 1 if t_switch is None else t + h / 2 < t_switch
    x1 = rk8_step(lambda tt, xx: model.stance_rhs(tt, xx, u, p, on), x, t, h)
    c, c_stop, v, th1, rho1 = _interval_flags(model, "liftoff_continuation_flags", model.liftoff_residual,
                                              lambda x, u, p: x[3])(x, x1, t, t + h, u, p)
    searching = ca.logic_not(ca.logic_or(found, stopped))
    hit = ca.logic_and(searching, c)
    stop = ca.logic_and(ca.logic_and(searching, ca.logic_not(c)), c_stop)
    # the step's end node and midpoint count for the fall checks unless the event is in it
    upto = ca.logic_and(searching, ca.logic_not(c))
    out = ca.vertcat(
        x1, t + h, ca.logic_or(found, hit), ca.if_else(hit, v, acc[8:20]),
        ca.logic_or(stopped, stop), ca.if_else(stop, t + h, acc[21]),
        ca.if_else(upto, ca.fmax(th, th1), th), ca.if_else(upto, ca.fmin(rho, rho1), rho),
    )
    return ca.Function("liftoff_continuation_step", [acc, h, u, p], [out], ["acc", "h", "u", "p"], ["acc_next"])


def liftoff_continuation(model) -> ca.Function:
    """MX Function searching a long continuation of the liftoff segment.

    ``(x0, t0, h, u, p) -> (found, x_a, t_a, h_a, seed, stop_before, t_stop, theta_absmax, rho_min)``:
    :data:`CONTINUATION_STEPS` RK8 steps of length ``h`` from ``x0`` at ``t0`` as one
    ``fold`` over a step Function (small code and work memory), with the first liftoff
    bracket over them as in :func:`first_crossing` and the fall checks over the nodes
    before the bracket.
    """
    n = CONTINUATION_STEPS
    x0, t0, h = ca.MX.sym("x0", 6), ca.MX.sym("t0"), ca.MX.sym("h")
    u, p = ca.MX.sym("u", 3), ca.MX.sym("p", 2)
    acc0 = ca.vertcat(x0, t0, 0, ca.MX.zeros(12), 0, ca.inf, ca.fabs(x0[0]), x0[2])
    # a loop over chunks of CONTINUATION_CHUNK steps; the torque switch is held per step
    # (t_f inside a continuation step costs accuracy there, not correctness of the status)
    inner_n = CONTINUATION_CHUNK
    inner = _continuation_step(model).fold(inner_n)
    a, hh, uu, pp = ca.MX.sym("acc", 24), ca.MX.sym("h"), ca.MX.sym("u", 3), ca.MX.sym("p", 2)
    chunk = ca.Function("liftoff_continuation_chunk", [a, hh, uu, pp],
                        [inner(a, ca.repmat(hh, 1, inner_n), ca.repmat(uu, 1, inner_n), ca.repmat(pp, 1, inner_n))])
    m = n // inner_n
    acc = chunk.fold(m)(acc0, ca.repmat(h, 1, m), ca.repmat(u, 1, m), ca.repmat(p, 1, m))
    found, x_a, t_a, h_a = acc[7], acc[8:14], acc[14], acc[15]
    seed = _bracket_seed("liftoff_continuation_seed")(acc[16], acc[17], acc[18], acc[19], h_a)
    stop_before = acc[20]
    return ca.Function(
        "liftoff_continuation", [x0, t0, h, u, p],
        [found, x_a, t_a, h_a, seed, stop_before, acc[21], acc[22], acc[23]],
        ["x0", "t0", "h", "u", "p"],
        ["found", "x_a", "t_a", "h_a", "seed", "stop_before", "t_stop", "theta_absmax", "rho_min"],
    )


def _continued(model, cont: ca.Function) -> ca.Function:
    """``(need, x0, t0, h, u, p)``: the outputs of ``cont`` if ``need``, else constants,
    as a CasADi ``conditional``, so that the continuation costs nothing when not needed
    (the caller selects between these and the main search's results)."""
    x0, t0, h = ca.MX.sym("x0", 6), ca.MX.sym("t0"), ca.MX.sym("h")
    u, p = ca.MX.sym("u", 3), ca.MX.sym("p", 2)
    ins = [x0, t0, h, u, p]
    zeros = [ca.MX.zeros(cont.sparsity_out(i)) for i in range(cont.n_out())]
    skip = ca.Function("liftoff_no_continuation", ins, zeros)
    return ca.Function.conditional("liftoff_continued", [skip, cont], skip)


class WithoutEnergy:
    """A view of a model whose stance dynamics leave out the two energy integrals
    (``E_damp``, ``W_hip``: rows 4 and 5 of :data:`~slipcas.models.base.STANCE_STATE`,
    which nothing else in the stance depends on). Everything else is the model's own;
    Functions it caches are kept apart from the model's (their keys are prefixed).

    A map built on it gives the same ``X_next``, event times, first four stance states
    and status to the last bit (the RK8 stages of the other states do not involve the
    integrals), with 0 in rows 4 and 5; its derivatives cost about 9 % less (TD-SLIP).
    """

    def __init__(self, model):
        self._model = model

    def __getattr__(self, name: str):
        return getattr(self._model, name)

    def __repr__(self) -> str:
        return f"WithoutEnergy({self._model!r})"

    def stance_rhs(self, t, x, u, p, torque_on=1):
        f = self._model.stance_rhs(t, x, u, p, torque_on)
        return ca.vertcat(f[:4], type(f).zeros(2))

    def cached_function(self, key: tuple, builder):
        return self._model.cached_function(("without_energy",) + tuple(key), builder)


def build_exact_map(model, steps: int = DEFAULT_STEPS, looped: bool = LOOPED, energy: bool = True,
                    event_jacobian: str = "rate", precision: str = "double") -> ca.Function:
    """Build the exact return map of ``model`` (see module docstring).

    ``looped=True`` evaluates the RK8 steps as a loop over one step Function
    (``mapaccum``) instead of one unrolled expression: same numbers, much smaller
    generated code and faster derivatives. ``energy=False`` builds it on
    :class:`WithoutEnergy` (rows 4 and 5 of the stance states 0; everything else
    identical, cheaper derivatives). ``event_jacobian``: the event Newton's derivative
    (:data:`NEWTON_STEP_TOL`'s neighbours); ``"ad"`` makes CasADi's AD of the map exact for
    the discretised map (what the tests compare the tangents with). ``precision``: the
    arithmetic its stopping rules and checks are chosen for (:mod:`slipcas.precision`;
    ``"single"`` for a float C export)."""
    X, u, p = ca.MX.sym("X", 2), ca.MX.sym("u", 3), ca.MX.sym("p", 2)
    out = _assemble(model, steps, looped, energy, NominalEvaluator(), X, u, p, event_jacobian,
                    tolerances(precision))
    return map_function(f"{model.name}_exact_map", (X, u, p), out)


#: the outputs of the exact map that have tangents (all but ``valid``, ``status``)
TANGENT_OUTPUTS = ("X_next", "t_td", "t_b", "t_lo", "t_stride", "x_td", "x_b", "x_lo")


def build_exact_tangent(model, k: int, steps: int = DEFAULT_STEPS, looped: bool = LOOPED,
                        energy: bool = True, precision: str = "double") -> ca.Function:
    """The exact map with ``k`` forward tangents (:mod:`slipcas.maps.tangent`).

    ``(X, u, p, dX, du, dp) -> (X_next, ..., valid, status, dX_next, dt_td, ..., dx_lo)``:
    the map's outputs (:data:`~slipcas.maps.outputs.MAP_OUTPUTS`, the same numbers as
    :func:`build_exact_map`), then for each of :data:`TANGENT_OUTPUTS` its derivative
    along the seeds ``dX`` (2 x k), ``du`` (3 x k), ``dp`` (2 x k), one column per
    direction (``numel x k``; seeds of identity columns give Jacobian blocks). It equals
    CasADi's AD of the map (the bracket selections are piecewise constant; each event
    time's tangent is the implicit function theorem's on its closing segment) at about
    half the cost: every piece is one graph of its values and tangents."""
    X, u, p = ca.MX.sym("X", 2), ca.MX.sym("u", 3), ca.MX.sym("p", 2)
    dX, du, dp = ca.MX.sym("dX", 2, k), ca.MX.sym("du", 3, k), ca.MX.sym("dp", 2, k)
    Xd, ud, pd = (Dual(v, [d[:, j] for j in range(k)]) for v, d in ((X, dX), (u, du), (p, dp)))
    out = _assemble(model, steps, looped, energy, TangentEvaluator(k), Xd, ud, pd, tol=tolerances(precision))
    outs = [nominal(out[name]) for name in MAP_OUTPUTS]
    tans = []
    for name in TANGENT_OUTPUTS:
        d = out[name].d if isinstance(out[name], Dual) else None
        v = nominal(out[name])
        tans.append(ca.MX.zeros(v.numel(), k) if d is None else ca.horzcat(*[ca.vec(t) for t in d]))
    names_t = ["d" + n for n in TANGENT_OUTPUTS]
    return ca.Function(f"{model.name}_exact_tangent{k}", [X, u, p, dX, du, dp], outs + tans,
                       ["X", "u", "p", "dX", "du", "dp"], list(MAP_OUTPUTS) + names_t)


def _bottom_residual(x, u, p):
    """The bottom event: ``rho_d`` (m/s) rising through 0."""
    return x[3]


@dataclass(frozen=True)
class _Pieces:
    """The Functions one assembly of the exact map calls: the stance nodes and their checks,
    the event refinements and bracket searches, and the closed-form helpers."""

    main: ca.Function
    checks: ca.Function
    refine_b: ca.Function
    rf_b: Any
    refine_lo: ca.Function
    rf_lo: Any
    search_b: ca.Function
    search_lo: ca.Function
    continued: ca.Function
    touchdown: ca.Function
    guess_b: ca.Function
    guess_lo: ca.Function
    liftoff_residual: ca.Function
    cartesian: ca.Function
    argument_ok: ca.Function


def _pieces(model, steps: int, looped: bool, event_jacobian: str, tol: Tolerances) -> _Pieces:
    """Build (or read from the model's cache) the pieces of :func:`_assemble`."""
    main = stance_nodes(model, steps, looped)
    n_nodes = main.size2_out(0) + 1  # + the probe node past the segment's end
    checks_fn = segment_checks(model, n_nodes)
    refine_b, rf_b = _refinement(model, "bottom_time", _bottom_residual, REFINE_STEPS, looped, event_jacobian, tol)
    refine_lo, rf_lo = _refinement(model, "liftoff_time", model.liftoff_residual, REFINE_STEPS, looped,
                                   event_jacobian, tol)
    search_b = first_crossing(model, "bottom_bracket", lambda x, u, p: -x[3], n_nodes)
    search_lo = first_crossing(model, "liftoff_bracket", model.liftoff_residual, n_nodes,
                               stop=lambda x, u, p: x[3])
    continued = _continued(model, liftoff_continuation(model))
    # closed-form helpers as SX Functions
    Xs, us, ps = ca.SX.sym("X", 2), ca.SX.sym("u", 3), ca.SX.sym("p", 2)
    xs = ca.SX.sym("x", 6)
    x_td_s, t_td_s, drop_s = touchdown_state(model, Xs, us)
    ydot_s, zdot_s, z_s = cartesian_velocity(model.stopper_collision(xs))  # (4.3) at liftoff
    return _Pieces(
        main, checks_fn, refine_b, rf_b, refine_lo, rf_lo, search_b, search_lo, continued,
        touchdown=ca.Function("touchdown", [Xs, us], [x_td_s, t_td_s, drop_s]),
        guess_b=ca.Function("bottom_guess", [xs, ps], [bottom_time_guess(model, xs, ps)]),
        guess_lo=ca.Function("liftoff_guess", [xs, us, ps], [liftoff_time_guess(model, xs, us, ps, tol.tiny)]),
        liftoff_residual=ca.Function("liftoff_residual", [xs, us, ps], [model.liftoff_residual(xs, us, ps)]),
        cartesian=ca.Function("cartesian", [xs], [ydot_s, zdot_s, z_s]),
        argument_ok=ca.Function(
            "argument_ok", [Xs, us, ps],
            [ca.logic_and(ca.logic_and(model.argument_ok(us, ps), Xs[0] > 0), finite_all(Xs, us, ps))],
        ),
    )


class _Assembly:
    """One assembly of the exact map with the evaluator ``ev`` over the inputs ``u``, ``p``:
    the stance events (:meth:`event`) and the status checks (:meth:`checks`)."""

    def __init__(self, model, steps: int, ev, pieces: _Pieces, u, p, tol: Tolerances):
        self.model, self.steps, self.ev, self.pc, self.u, self.p, self.tol = model, steps, ev, pieces, u, p, tol

    def event(self, x0, t0, guess, refine, rf, event_fn, search, residual, residual_tol, continue_search=False):
        """Nodes over the guessed duration and a probe past it; Newton inside the first
        bracket; the fall checks up to the event (or the segment's natural end)."""
        ev, u, p, N = self.ev, self.u, self.p, nominal
        nodes, times = ev.call(self.pc.main, [x0, t0, guess, u, p], want=(0, 1))
        t_end = t0 + guess
        x_end = nodes[:, -1]
        d_probe = MAX_REFINE * guess
        # the probe node is never a bracket's start node (the last one), so the bracket's
        # tangents do not depend on it: it is evaluated without tangents
        (x_probe,) = ev.call(refine, [x_end, t_end, d_probe, u, p])
        nodes = ev.hcat([nodes, x_probe])
        times = ev.hcat([times, N(t_end) + N(d_probe)])
        found, x_a, t_a, h_a, seed, _, stop_before, t_stop = ev.call(search, [nodes, times, u, p], want=(1, 2))
        th_more, rho_more = ca.MX(0), ca.MX(self.model.rho0)
        if continue_search:
            main_out = [found, x_a, t_a, h_a, seed, stop_before, t_stop]
            main_out, th_more, rho_more = self._continued(main_out, x_probe, x_end, t_end, guess)
            found, x_a, t_a, h_a, seed, stop_before, t_stop = main_out
        delta, x_ev = ev.root(rf, refine, event_fn, seed, x_a, t_a, u, p)
        t_ev = t_a + delta
        found, stop_before, h_a, delta_n = N(found), N(stop_before), N(h_a), N(delta)
        slack = self.tol.bracket_slack * h_a
        inside = ca.logic_and(delta_n >= -slack, delta_n <= h_a + slack)
        converged = ca.logic_and(ca.fabs(residual(N(x_ev))) < residual_tol, inside)
        accepted = ca.logic_and(ca.logic_and(found, ca.logic_not(stop_before)), converged)
        # if no event, the segment is checked up to its natural end (a fall explains it)
        t_check = ca.if_else(accepted, N(t_ev), ca.if_else(stop_before, N(t_stop), ca.inf))
        th, rho_min = self.pc.checks(N(nodes), N(times), t_check, N(x_a), N(x_ev), delta_n, accepted)
        th, rho_min = ca.fmax(th, th_more), ca.fmin(rho_min, rho_more)
        return dict(x=x_ev, t=t_ev, found=found, converged=converged, accepted=accepted,
                    stop_before=stop_before, theta=th, rho_min=rho_min)

    def _continued(self, main_out, x_probe, x_end, t_end, guess):
        """The search continued from the last main node (the long probe step searched again
        finely) where the main nodes found no bracket and the leg still extends."""
        ev, N = self.ev, nominal
        found, stop_before = main_out[0], main_out[5]
        need = ca.logic_and(ca.logic_not(ca.logic_or(N(found), N(stop_before))), N(x_probe)[3] > 0)
        h_cont = CONTINUATION_STRIDE * guess / self.steps
        more = ev.call(self.pc.continued, [need, x_end, t_end, h_cont, self.u, self.p], want=(1, 2))
        out = [ev.if_else(need, a, b) for a, b in zip(more[:7], main_out)]
        return out, ca.if_else(need, N(more[7]), 0), ca.if_else(need, N(more[8]), self.model.rho0)

    def checks(self, X, x_td, drop, ev_b, ev_lo, zdot_lo, X_next, t_stride) -> list:
        """The status checks of the stride, in the order :func:`status_chain` reads them."""
        model, pc, N = self.model, self.pc, nominal
        Xn, un, pn = N(X), N(self.u), N(self.p)
        b_ok = ev_b["accepted"]
        fall_free_b = ev_b["rho_min"] > HIP_MIN_LEG * model.rho0
        # the liftoff segment's checks mean something only once the bottom is found
        rho_lo_min = ca.if_else(b_ok, ev_lo["rho_min"], model.rho0)
        th_lo_max = ca.if_else(b_ok, ev_lo["theta"], 0)
        overdamped = ca.logic_or(
            ev_lo["stop_before"],
            ca.logic_and(ca.logic_not(ev_lo["found"]), pn[1] ** 2 >= 4 * pn[0] * model.m),
        )
        xtd, xb, xlo, tb, tlo = N(x_td), N(ev_b["x"]), N(ev_lo["x"]), N(ev_b["t"]), N(ev_lo["t"])
        return [
            (pc.argument_ok(Xn, un, pn), Status.INVALID_ARGUMENT),
            (N(drop) > 0, Status.APEX_BELOW_TOUCHDOWN),
            (xtd[3] < 0, Status.NO_COMPRESSION),
            (ca.logic_and(fall_free_b, rho_lo_min > HIP_MIN_LEG * model.rho0), Status.HIP_HITS_GROUND),
            (ca.logic_and(ev_b["theta"] < math.pi / 2, th_lo_max < math.pi / 2), Status.LEG_ANGLE_OUT_OF_RANGE),
            (ev_b["found"], Status.NO_BOTTOM),
            (ca.logic_and(ev_b["converged"], tb > 0), Status.SOLVER_FAILED),
            (pc.liftoff_residual(xb, un, pn) > 0, Status.NO_LIFTOFF),
            (ca.logic_or(ev_lo["accepted"], ca.logic_not(overdamped)), Status.OVERDAMPED),
            (ev_lo["found"], Status.NO_LIFTOFF),
            (ca.logic_and(ca.logic_and(ev_lo["converged"], tlo > tb), xlo[3] > 0), Status.SOLVER_FAILED),
            (N(zdot_lo) > 0, Status.NO_NEXT_APEX),
            (finite_all(N(X_next), ca.vertcat(N(t_stride))), Status.SOLVER_FAILED),
        ]


def _assemble(model, steps: int, looped: bool, energy: bool, ev, X, u, p, event_jacobian: str = "rate",
              tol: Tolerances = DOUBLE) -> dict:
    """The exact map's outputs by name, assembled with the evaluator ``ev``
    (:mod:`slipcas.maps.tangent`): plain MX, or :class:`~slipcas.maps.tangent.Dual`
    values carrying tangents. The map's one assembly."""
    if not energy:
        model = WithoutEnergy(model)
    pc = _pieces(model, steps, looped, event_jacobian, tol)
    asm = _Assembly(model, steps, ev, pc, u, p, tol)
    N = nominal
    x_td, t_td, drop = ev.call(pc.touchdown, [X, u], want=(0, 1))
    zero = ca.MX(0)
    (Tb0,) = ev.call(pc.guess_b, [x_td, p], want=(0,))
    ev_b = asm.event(x_td, zero, Tb0, pc.refine_b, pc.rf_b, _bottom_residual, pc.search_b, lambda x: x[3],
                     tol.event_residual)
    x_b, t_b = ev_b["x"], ev_b["t"]
    (Tl0,) = ev.call(pc.guess_lo, [x_b, u, p], want=(0,))
    ev_lo = asm.event(x_b, t_b, Tl0, pc.refine_lo, pc.rf_lo, model.liftoff_residual, pc.search_lo,
                      lambda x: pc.liftoff_residual(x, N(u), N(p)), tol.event_residual * model.rho0,
                      continue_search=True)
    x_lo, t_lo = ev_lo["x"], ev_lo["t"]
    ydot_lo, zdot_lo, z_lo = ev.call(pc.cartesian, [x_lo], want=(0, 1, 2))
    z_next = z_lo + zdot_lo**2 / (2 * model.g)
    X_next = ev.vcat([z_next, ydot_lo])
    t_stride = t_td + t_lo + zdot_lo / model.g
    valid, status = status_chain(asm.checks(X, x_td, drop, ev_b, ev_lo, zdot_lo, X_next, t_stride))
    return dict(X_next=X_next, t_td=t_td, t_b=t_b, t_lo=t_lo, t_stride=t_stride, x_td=x_td, x_b=x_b, x_lo=x_lo,
                valid=valid, status=status)

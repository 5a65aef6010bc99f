"""Vertical-hop stride model (thesis section 4.2.2) as cached CasADi Functions.

One stride starts at an apex of height ``h`` (m) and ends at the next apex:

1. ballistic fall to touchdown at ``z = rho0`` with ``zd_td = -sqrt(2 g (h - rho0))``;
2. stance ``m zdd = k (rho0 - z) - d zd - m g`` (4.1), solved in closed form (4.2):
   with ``a = d/(2m)``, ``w = sqrt(4 m k - d**2)/(2m)``, ``c1 = m g/k`` and
   ``c2 = (2 k zd_td + d g)/(2 k w)`` (the thesis' ``rho`` in ``c2`` is the touchdown
   velocity, see CONVENTIONS.md),
   ``z(s) = rho0 - c1 + exp(-a s) (c1 cos(w s) + c2 sin(w s))``, ``s`` from touchdown;
3. bottom (maximum compression) in closed form: the velocity (4.4) is
   ``exp(-a s) (A cos(w s) + B sin(w s))`` with ``A = zd_td < 0`` and
   ``B = -(a c2 + w c1)``, whose first positive zero is ``s_b = -atan2(A, B)/w``
   (quadrant safe, ``s_b`` in ``(0, pi/w)``);
4. liftoff.  ``liftoff="stopper"`` (the thesis): the body rises back to ``z = rho0``,
   where the stopper picks up the leg; ``liftoff="force"``: the body leaves the ground
   when the leg force ``F = k (rho0 - z) - d zd`` (2.4) falls to zero and flies
   ballistically up to ``rho0``.  In both cases the stopper collision at ``z = rho0``
   costs velocity by (4.3), ``zd+ = zd- m/(m + m_leg)``;
5. ballistic rise to the next apex ``h_next = rho0 + zd+**2/(2 g)``.

The liftoff time has no closed form.  It is found by a fixed number of bisection
steps on the bracket ``[s_b, s_b + pi/w]`` (on which the rebound is monotonic),
followed by two Newton steps: the derivative of the last Newton step at a converged
root equals the implicit-function derivative, so the Functions' AD derivatives are
exact to machine precision.  Everything is closed-form SX (no integrator, no
rootfinder plugin), so the Functions can be code-generated.

Parameter vector ``theta = [k, d, m]`` (N/m, N s/m, kg); constants
``c = [rho0, m_leg, g]`` (m, kg, m/s^2).
"""
from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from slipcas.errors import ArgumentError
from slipcas.models.base import _finite_float

__all__ = [
    "LIFTOFF_MODES",
    "EVENT_NAMES",
    "stride_function",
    "events_function",
    "sample_function",
    "stride",
    "sample_stride",
]

LIFTOFF_MODES = ("stopper", "force")

#: Names of the rows of the ``events`` output of :func:`events_function`.
EVENT_NAMES = (
    "t_fall",  # apex -> touchdown, s
    "t_lo",  # touchdown -> liftoff (leg force / stopper), s
    "z_lo",  # height at liftoff, m
    "zd_lo",  # velocity at liftoff (before the stopper collision), m/s
    "s_c",  # liftoff -> stopper collision at rho0, s (0 for liftoff="stopper")
    "zd_plus",  # velocity just after the stopper collision, m/s
    "a",  # d/(2m), 1/s
    "w",  # damped natural frequency, rad/s
    "c1",  # m g / k, m
    "c2",  # (2 k zd_td + d g)/(2 k w), m
)

_N_BISECT = 34
_N_NEWTON = 2


def _stance(s, a, w, c1, c2):
    """Stance offset ``u = z - (rho0 - c1)`` and its velocity at time ``s``."""
    e = ca.exp(-a * s)
    cs, sn = ca.cos(w * s), ca.sin(w * s)
    u = e * (c1 * cs + c2 * sn)
    ud = e * ((w * c2 - a * c1) * cs - (a * c2 + w * c1) * sn)
    return u, ud


def _root(fun, lo, hi):
    """Root of ``fun`` (negative at ``lo``, non-negative at ``hi``): bisection + Newton."""
    for _ in range(_N_BISECT):
        mid = 0.5 * (lo + hi)
        f_mid = fun(mid)[0]
        neg = f_mid < 0
        lo = ca.if_else(neg, mid, lo)
        hi = ca.if_else(neg, hi, mid)
    s = 0.5 * (lo + hi)
    for _ in range(_N_NEWTON):
        f, df = fun(s)
        df = ca.if_else(ca.fabs(df) > 1e-12, df, 1e-12)
        s = s - f / df
    return s


def _liftoff_stopper(h, s_stop, a, w, c1, c2, rho0):
    """Stopper liftoff: the body back at ``rho0`` at stance time ``s_stop``.  Returns
    ``(t_lo, z_lo, zd_lo, s_c, zd_c, fly_ok)``."""
    _, zd_lo = _stance(s_stop, a, w, c1, c2)
    return s_stop, rho0, zd_lo, 0 * h, zd_lo, zd_lo > 0


def _liftoff_force(s_b, s_stop, a, w, c1, c2, k, d, rho0, g):
    """Force liftoff: ``F = k (c1 - u) - d ud = 0`` between the bottom (``F > 0``) and
    ``s_stop`` (``F <= 0``), then ballistic up to ``rho0`` (time ``s_c``, speed ``zd_c``).
    Returns ``(t_lo, z_lo, zd_lo, s_c, zd_c, fly_ok)``."""
    def g_force(s):
        u, ud = _stance(s, a, w, c1, c2)
        udd = -2 * a * ud - w**2 * u - a**2 * u  # u'' = -(d/m) u' - (k/m) u
        return -(k * (c1 - u) - d * ud), -(-k * ud - d * udd)

    t_lo = _root(g_force, s_b, s_stop)
    u_lo, zd_lo = _stance(t_lo, a, w, c1, c2)
    z_lo = rho0 - c1 + u_lo
    v2 = zd_lo**2 - 2 * g * (rho0 - z_lo)
    fly_ok = ca.logic_and(zd_lo > 0, v2 > 0)
    zd_c = ca.sqrt(ca.fmax(v2, 0))
    return t_lo, z_lo, zd_lo, (zd_lo - zd_c) / g, zd_c, fly_ok


def _stride_functions(liftoff: str, ins, stride_outs, events):
    """The stride and events Functions of ``(h, theta, c)``."""
    valid = stride_outs[2]
    stride_f = ca.Function(f"vertical_stride_{liftoff}", ins, stride_outs, ["h", "theta", "c"],
                           ["z_bottom", "h_next", "valid", "t_bottom", "t_stride"])
    events_f = ca.Function(f"vertical_events_{liftoff}", ins, [events, valid],
                           ["h", "theta", "c"], ["events", "valid"])
    return stride_f, events_f


@lru_cache(maxsize=None)
def _build(liftoff: str):
    """The stride and events Functions of one liftoff mode (built once per mode)."""
    if liftoff not in LIFTOFF_MODES:
        raise ValueError(f"liftoff must be one of {LIFTOFF_MODES}, got {liftoff!r}")
    h = ca.SX.sym("h")
    theta = ca.SX.sym("theta", 3)
    c = ca.SX.sym("c", 3)
    k, d, m = theta[0], theta[1], theta[2]
    rho0, m_leg, g = c[0], c[1], c[2]

    drop = ca.fmax(h - rho0, 0)
    zd_td = -ca.sqrt(2 * g * drop)
    t_fall = ca.sqrt(2 * drop / g)
    a = d / (2 * m)
    disc = 4 * m * k - d**2
    w = ca.sqrt(ca.fmax(disc, 1e-12 * 4 * m * k)) / (2 * m)
    c1 = m * g / k
    c2 = (2 * k * zd_td + d * g) / (2 * k * w)

    # bottom, closed form
    A = zd_td
    B = -(a * c2 + w * c1)
    s_b = -ca.atan2(A, B) / w
    u_b, _ = _stance(s_b, a, w, c1, c2)
    z_bottom = rho0 - c1 + u_b

    # stopper liftoff: u returns to c1 on the monotonic rebound [s_b, s_b + pi/w]
    s_top = s_b + ca.pi / w
    u_top, _ = _stance(s_top, a, w, c1, c2)

    def g_stop(s):
        u, ud = _stance(s, a, w, c1, c2)
        return u - c1, ud

    s_stop = _root(g_stop, s_b, s_top)
    rebound_ok = u_top >= c1

    if liftoff == "stopper":
        t_lo, z_lo, zd_lo, s_c, zd_c, fly_ok = _liftoff_stopper(h, s_stop, a, w, c1, c2, rho0)
    else:
        t_lo, z_lo, zd_lo, s_c, zd_c, fly_ok = _liftoff_force(s_b, s_stop, a, w, c1, c2,
                                                              k, d, rho0, g)

    zd_plus = zd_c * m / (m + m_leg)
    h_next = rho0 + zd_plus**2 / (2 * g)
    valid = ca.logic_and(
        ca.logic_and(h > rho0, disc > 0),
        ca.logic_and(ca.logic_and(k > 0, m > 0), ca.logic_and(rebound_ok, fly_ok)),
    )
    valid = ca.logic_and(valid, ca.logic_and(d >= 0, m_leg >= 0))
    # constants out of range (rho0 <= 0, an infinite leg mass, g <= 0) are not a stride
    valid = ca.logic_and(valid, ca.logic_and(ca.logic_and(rho0 > 0, m_leg < ca.inf), g > 0))
    events = ca.vertcat(t_fall, t_lo, z_lo, zd_lo, s_c, zd_plus, a, w, c1, c2)
    t_stride = t_fall + t_lo + s_c + zd_plus / g
    return _stride_functions(liftoff, [h, theta, c], [z_bottom, h_next, valid, s_b, t_stride],
                             events)


def stride_function(liftoff: str = "stopper") -> ca.Function:
    """The one-stride map ``(h, theta, c) -> (z_bottom, h_next, valid, t_bottom, t_stride)``.

    Parameters
    ----------
    liftoff : {"stopper", "force"}
        Liftoff event: body back at ``rho0`` (thesis) or leg force zero (2.34).

    Returns
    -------
    casadi.Function
        Inputs ``h`` (apex height, m), ``theta = [k, d, m]`` (N/m, N s/m, kg),
        ``c = [rho0, m_leg, g]`` (m, kg, m/s^2).  Outputs ``z_bottom`` (m), ``h_next``
        (m), ``valid`` (1 if the stride completes: ``h > rho0``, underdamped stance,
        the rebound reaches liftoff, the body gets back to ``rho0`` moving up),
        ``t_bottom`` (touchdown to bottom, s) and ``t_stride`` (apex to apex, s).
        Built once per mode and cached.
    """
    return _build(liftoff)[0]


def events_function(liftoff: str = "stopper") -> ca.Function:
    """Stride event quantities ``(h, theta, c) -> (events[10], valid)``; rows in :data:`EVENT_NAMES`."""
    return _build(liftoff)[1]


@lru_cache(maxsize=None)
def sample_function() -> ca.Function:
    """Height at time ``tau`` after the apex, ``(tau, h, events, c) -> z`` (s, m, -, - -> m).

    Piecewise: ballistic fall, closed-form stance (4.2), ballistic flight from liftoff to
    the stopper collision at ``rho0``, ballistic rise after the collision (4.3).
    """
    tau = ca.SX.sym("tau")
    h = ca.SX.sym("h")
    ev = ca.SX.sym("events", len(EVENT_NAMES))
    c = ca.SX.sym("c", 3)
    t_fall, t_lo, z_lo, zd_lo, s_c, zd_plus, a, w, c1, c2 = (ev[i] for i in range(10))
    rho0, g = c[0], c[2]
    z_fall = h - 0.5 * g * tau**2
    s = tau - t_fall
    u, _ = _stance(s, a, w, c1, c2)
    z_stance = rho0 - c1 + u
    r = s - t_lo
    z_air = z_lo + zd_lo * r - 0.5 * g * r**2
    q = r - s_c
    z_up = rho0 + zd_plus * q - 0.5 * g * q**2
    z = ca.if_else(
        tau < t_fall,
        z_fall,
        ca.if_else(s < t_lo, z_stance, ca.if_else(r < s_c, z_air, z_up)),
    )
    return ca.Function("vertical_sample", [tau, h, ev, c], [z], ["tau", "h", "events", "c"], ["z"])


def check_constants(rho0: float, m_leg: float, g: float) -> tuple[float, float, float]:
    """``(rho0, m_leg, g)`` as floats, or :class:`~slipcas.ArgumentError` (a ``ValueError``)
    naming the argument: ``rho0`` (m) and ``g`` (m/s^2) finite and positive, ``m_leg`` (kg)
    finite and non-negative."""
    rho0, m_leg, g = _finite_float("rho0", rho0), _finite_float("m_leg", m_leg), _finite_float("g", g)
    if rho0 <= 0:
        raise ArgumentError(f"rho0 (leg rest length, m) must be positive, got {rho0}")
    if m_leg < 0:
        raise ArgumentError(f"m_leg (leg mass, kg) must be non-negative, got {m_leg}")
    if g <= 0:
        raise ArgumentError(f"g (gravity, m/s^2) must be positive, got {g}")
    return rho0, m_leg, g


def stride(
    h: float,
    k: float,
    d: float,
    m: float,
    rho0: float,
    m_leg: float = 0.0,
    g: float = 9.81,
    liftoff: str = "stopper",
) -> dict[str, float]:
    """Evaluate one stride numerically.

    Parameters
    ----------
    h : float
        Apex height, m.
    k, d, m : float
        Spring (N/m), damping (N s/m), body mass (kg).
    rho0 : float
        Leg rest length = touchdown/liftoff height, m.
    m_leg : float
        Leg mass picked up by the stopper at liftoff, kg.
    g : float
        Gravity, m/s^2.
    liftoff : {"stopper", "force"}
        Liftoff event.

    Returns
    -------
    dict
        ``z_bottom``, ``h_next`` (m), ``valid`` (bool), ``t_bottom``, ``t_stride`` (s).

    Raises
    ------
    ArgumentError
        A ``ValueError`` naming ``rho0``, ``m_leg`` or ``g`` when it is not finite, or
        ``rho0 <= 0``, ``m_leg < 0``, ``g <= 0``.
    """
    rho0, m_leg, g = check_constants(rho0, m_leg, g)
    out = stride_function(liftoff)(h, [k, d, m], [rho0, m_leg, g])
    names = stride_function(liftoff).name_out()
    res = {n: float(v) for n, v in zip(names, out)}
    res["valid"] = bool(res["valid"])
    return res


def sample_stride(
    tau: np.ndarray,
    h: float,
    theta: np.ndarray,
    c: np.ndarray,
    liftoff: str = "stopper",
) -> np.ndarray:
    """Dense model heights (m) at times ``tau`` (s) after an apex of height ``h`` (m).

    ``theta = [k, d, m]``, ``c = [rho0, m_leg, g]`` (checked as in :func:`stride`).
    """
    try:
        cv = np.asarray(c, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ArgumentError(f"c must be 3 real numbers [rho0, m_leg, g], got {c!r}") from None
    if cv.size != 3:
        raise ArgumentError(f"c must be 3 real numbers [rho0, m_leg, g], got {cv.size}")
    c = np.array(check_constants(*cv))
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    ev, _ = events_function(liftoff)(h, theta, c)
    f = sample_function().map(tau.size)
    z = f(tau.reshape(1, -1), h, ev, c)
    return np.asarray(z).ravel()

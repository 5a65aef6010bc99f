"""Approximate analytic stance solution (AAS) of the damped SLIP, thesis section 2.2.1,
and the closed-form SLIP return map built on it.

Everything is non-dimensional inside (lengths / ``rho0``, time / ``lam`` with
``lam = sqrt(rho0/g)``, energies / ``m g rho0``); the map's inputs and outputs are SI.

Thesis pieces and the choices made where the thesis is silent or sloppy:

* Assumption 1 (``cos theta ~ 1``, ``sin theta ~ 0``) conserves the angular momentum
  ``p = rho**2 theta_d``; Assumption 2 linearises ``1/rho**3`` about ``rho = 1``, giving
  the damped oscillator (2.24) with ``w0**2 = kappa + 3 p**2``, ``F = kappa - 1 + 4 p**2``,
  ``xi = c/(2 w0)``, ``wd = w0 sqrt(1 - xi**2)``.
* (2.29) ``rho = M exp(-xi w0 t) cos(wd t + phi) + F/w0**2`` with
  ``phi = atan2(-B, A)`` (not ``arctan(-B/A)``: ``A < 0`` happens when the
  touchdown length is below the oscillator's centre, and then ``arctan`` puts ``phi`` in
  the wrong half-plane with ``M > 0``); ``phi2 = atan2(-sqrt(1-xi**2), xi)`` in
  ``[-pi/2, 0)``, defined also for ``xi = 0`` where the thesis' ratio is 0/0.
* (2.36)-(2.39): the exponential is frozen at ``exp(-xi w0 gamma t_b)`` (``gamma = 2``)
  and the increasing branch ``2 pi - arccos(.)`` is taken (decompression: with the
  frozen exponential the approximate ``rho`` rises on ``wd t + phi in (pi, 2 pi)``);
  ``phi3 = atan2(c wd, kappa - c**2/2)``, the quadrant-safe form of (2.39) (its
  numerator ``c w0 sin(phi2) = -c wd`` and denominator ``c w0 cos(phi2) - kappa``
  both change sign together).
* A liftoff condition whose arccos argument is above 1 has no root (the leg never
  reaches ``rho_lo``, or the force never vanishes, in the approximation); the other
  condition then decides. An argument below -1 (the condition would already hold at the
  approximate bottom), or no root at all, is outside the approximation.
* The liftoff state: ``rho``, ``rho_d`` from (2.29)/(2.30) with the *true* exponential
  at ``t_lo`` (option ``liftoff_state="unfrozen"``, default, picked by accuracy; the
  alternative ``"frozen"`` uses the frozen one so that ``rho(t_lo) = rho_lo`` exactly
  for a length liftoff), ``theta`` from the integral of (2.32) and ``theta_d`` as
  ``p/rho**2`` (``liftoff_rate="momentum"``, default, picked by accuracy) or from the
  linearised (2.32) (``"linear"``).
* The damping loss (3.12) ``E_damp = int_0^t_lo d rho_d**2 dt`` is integrated in
  closed form over the unfrozen (2.30).

Improvements over the thesis (options, off by default):

* ``gravity_correction``: the averaged gravity impulse (2.44) on the angular momentum,
  ``p_hat = p0 + t_lo/6 (2 rho_td sin theta_td + rho_lo sin theta_lo)`` (dimensionless),
  iterated ``iterations`` times (refs [14, 53] of the thesis do this for SLIP).
* ``liftoff_momentum="end"``: the liftoff angular rate from the momentum at the end of
  stance (``p0`` plus the whole impulse) instead of the stance average.
* ``liftoff_newton``: closed-form Newton corrections of the liftoff time on the
  unfrozen (2.29)/(2.30), removing the frozen-exponential (``gamma``) approximation.
* ``gamma``: any freezing instant.
"""
from __future__ import annotations

import math
from typing import Any

import casadi as ca

from slipcas.errors import Status
from slipcas.maps.hybrid import cartesian_velocity, finite_all, status_chain, touchdown_state
from slipcas.maps.outputs import map_function
from slipcas.precision import BRANCH_GUARD

#: below this value of (decay rate x time) a closed-form integral uses its series
_SERIES_EPS = 1e-6


# ---------------------------------------------------------------------- radial
def radial_solution(kappa, c, p, rho_td, rhod_td, gz=1) -> dict:
    """The damped linear radial solution (2.24)-(2.30), dimensionless.

    Parameters
    ----------
    kappa, c : SX
        Dimensionless stiffness ``k rho0/(m g)`` and damping ``d lam/m``.
    p : SX
        Dimensionless angular momentum ``rho**2 theta_d`` used in the oscillator.
    rho_td, rhod_td : SX
        Dimensionless touchdown length and rate.
    gz : SX
        Radial gravity, ``cos(theta)`` in (2.17); Assumption 1 sets it to 1.

    Returns
    -------
    dict
        ``w0, xi, wd, sigma, e0`` (oscillator centre ``F/w0**2``), ``M, phi, phi2, t_b``.
    """
    w0sq = kappa + 3 * p**2
    w0 = ca.sqrt(w0sq)
    F = kappa - gz + 4 * p**2
    e0 = F / w0sq
    xi = c / (2 * w0)
    sq = ca.sqrt(ca.fmax(1 - xi**2, 0))
    wd = w0 * sq
    sigma = c / 2
    A = rho_td - e0
    B = (rhod_td + sigma * A) / wd
    M = ca.sqrt(A**2 + B**2)
    phi = ca.atan2(-B, A)
    phi2 = ca.atan2(-sq, xi)
    t_b = (math.pi / 2 - phi - phi2) / wd
    return dict(w0=w0, w0sq=w0sq, xi=xi, wd=wd, sigma=sigma, e0=e0, F=F, M=M, phi=phi,
                phi2=phi2, t_b=t_b, p=p)


def rho_at(s: dict, t, frozen=None):
    """(2.29): dimensionless leg length at time ``t``; ``frozen`` replaces the exponential."""
    e = ca.exp(-s["sigma"] * t) if frozen is None else frozen
    return s["M"] * e * ca.cos(s["wd"] * t + s["phi"]) + s["e0"]


def rhod_at(s: dict, t, frozen=None):
    """(2.30): dimensionless leg rate at time ``t``."""
    e = ca.exp(-s["sigma"] * t) if frozen is None else frozen
    return -s["M"] * s["w0"] * e * ca.cos(s["wd"] * t + s["phi"] + s["phi2"])


def rhodd_at(s: dict, t):
    """Dimensionless radial acceleration from the oscillator (2.24)."""
    return s["F"] - s["w0sq"] * rho_at(s, t) - 2 * s["sigma"] * rhod_at(s, t)


def theta_at(s: dict, t, theta_td):
    """Integral of (2.32) (the thesis' (2.33) for theta): leg angle (rad) at ``t``."""
    p, w0 = s["p"], s["w0"]
    X = 3 * p - 2 * p * s["e0"]
    Y = 2 * p * s["M"] / w0
    d = s["phi"] - s["phi2"]
    return theta_td + X * t + Y * (ca.exp(-s["sigma"] * t) * ca.cos(s["wd"] * t + d) - ca.cos(d))


def thetad_linear_at(s: dict, t, p=None):
    """(2.32): dimensionless leg angular rate, ``p (3 - 2 rho)``."""
    p = s["p"] if p is None else p
    return p * (3 - 2 * rho_at(s, t))


# ---------------------------------------------------------------------- liftoff
def frozen_exponential(s: dict, gamma):
    """``exp(-xi w0 gamma t_b)``, the thesis' freezing of the decay for liftoff."""
    return ca.exp(-s["sigma"] * gamma * s["t_b"])


def liftoff_force(s: dict, kappa, c, efr):
    """(2.36): force liftoff time (dimensionless) and its arccos argument ``r1``."""
    wd = s["wd"]
    Mbar = ca.sqrt((c * s["w0"]) ** 2 + kappa**2 - kappa * c**2)  # (2.38), cos(phi2) = xi
    phi3 = ca.atan2(c * wd, kappa - c**2 / 2)  # (2.39), quadrant-safe
    r1 = kappa * (1 - s["e0"]) / (Mbar * s["M"] * efr)
    t1 = (2 * math.pi - ca.acos(ca.fmin(ca.fmax(r1, -1), 1)) - s["phi"] - phi3) / wd
    return t1, r1


def liftoff_length(s: dict, rho_lo, efr):
    """(2.37): length liftoff time (dimensionless) and its arccos argument ``r2``."""
    r2 = (rho_lo - s["e0"]) / (s["M"] * efr)
    t2 = (2 * math.pi - ca.acos(ca.fmin(ca.fmax(r2, -1), 1)) - s["phi"]) / s["wd"]
    return t2, r2


def newton_force(s: dict, kappa, c, t, steps: int):
    """Newton steps on the unfrozen force condition ``kappa (1 - rho) - c rho_d = 0``."""
    for _ in range(steps):
        h = kappa * (1 - rho_at(s, t)) - c * rhod_at(s, t)
        dh = -kappa * rhod_at(s, t) - c * rhodd_at(s, t)
        t = t - h / dh
    return t


def newton_length(s: dict, rho_lo, t, steps: int):
    """Newton steps on the unfrozen length condition ``rho = rho_lo``."""
    for _ in range(steps):
        t = t - (rho_at(s, t) - rho_lo) / rhod_at(s, t)
    return t


def liftoff_time(s: dict, kappa, c, rho_lo, opts: dict):
    """``t_lo = min(t_c1, t_c2)`` over the conditions that have a root.

    ``rho_lo`` is None for force-only liftoff (TD-SLIP). Returns
    ``(t_lo, t_c1, t_c2, root_ok)``; ``root_ok`` is 0 when no condition has a real root
    or an arccos argument is below -1.
    """
    efr = frozen_exponential(s, opts["gamma"])
    t1, r1 = liftoff_force(s, kappa, c, efr)
    t1 = newton_force(s, kappa, c, t1, opts["liftoff_newton"])
    has1 = r1 <= 1
    ok = r1 >= -1
    if rho_lo is None:
        return t1, t1, t1, ca.logic_and(ok, has1)
    t2, r2 = liftoff_length(s, rho_lo, efr)
    t2 = newton_length(s, rho_lo, t2, opts["liftoff_newton"])
    has2 = r2 <= 1
    ok = ca.logic_and(ok, r2 >= -1)
    t_lo = ca.if_else(ca.logic_and(has1, has2), ca.fmin(t1, t2), ca.if_else(has1, t1, t2))
    return t_lo, t1, t2, ca.logic_and(ok, ca.logic_or(has1, has2))


def liftoff_radial(s: dict, t_lo, opts: dict):
    """Leg length and rate at liftoff per option ``liftoff_state``."""
    if opts["liftoff_state"] == "frozen" and opts["liftoff_newton"] == 0:
        efr = frozen_exponential(s, opts["gamma"])
        return rho_at(s, t_lo, efr), rhod_at(s, t_lo, efr)
    return rho_at(s, t_lo), rhod_at(s, t_lo)


# ---------------------------------------------------------------------- integrals
def _decay_integral(a, T):
    """``int_0^T exp(-a t) dt`` for ``a >= 0``, with the series near ``a T = 0``."""
    aT = a * T
    series = T * (1 - aT / 2 + aT**2 / 6)
    exact = -ca.expm1(-aT) / ca.fmax(a, BRANCH_GUARD)  # a >= 1e-6 / T there
    return ca.if_else(aT < _SERIES_EPS, series, exact)


def _cmul(a, b):
    return (a[0] * b[0] - a[1] * b[1], a[0] * b[1] + a[1] * b[0])


def _cdiv(a, b):
    den = b[0] ** 2 + b[1] ** 2
    return ((a[0] * b[0] + a[1] * b[1]) / den, (a[1] * b[0] - a[0] * b[1]) / den)


def _cexp(a):
    r = ca.exp(a[0])
    return (r * ca.cos(a[1]), r * ca.sin(a[1]))


def osc_integrals(sigma, w, phase, T):
    """``int_0^T exp(-sigma t) cos(w t + phase) dt`` and the same with a factor ``t``.

    Requires ``sigma**2 + w**2 > 0`` (true for the stance oscillator).
    """
    s = (-sigma, w)
    eph = (ca.cos(phase), ca.sin(phase))
    esT = _cexp((s[0] * T, s[1] * T))
    i0 = _cdiv((esT[0] - 1, esT[1]), s)  # (e^{sT} - 1)/s
    inv_s = _cdiv((1, 0 * T), s)
    inv_s2 = _cmul(inv_s, inv_s)
    i1 = _cmul(esT, (T * inv_s[0] - inv_s2[0], T * inv_s[1] - inv_s2[1]))
    i1 = (i1[0] + inv_s2[0], i1[1] + inv_s2[1])
    return _cmul(eph, i0)[0], _cmul(eph, i1)[0]


def damping_integral(s: dict, T):
    """``int_0^T rho_d**2 dt`` over the unfrozen (2.30), dimensionless (times ``c``
    and ``m g rho0`` this is the damping loss (3.12)/(3.20))."""
    amp2 = (s["M"] * s["w0"]) ** 2
    # rho_d**2 = amp2 e^{-2 sigma t} (1 + cos(2 wd t + 2 (phi + phi2)))/2
    base = _decay_integral(2 * s["sigma"], T) / 2
    osc, _ = osc_integrals(2 * s["sigma"], 2 * s["wd"], 2 * (s["phi"] + s["phi2"]), T)
    return amp2 * (base + osc / 2)


# ---------------------------------------------------------------------- map
def gravity_impulse_average(t_lo, rho_td, theta_td, rho_lo, theta_lo):
    """(2.44), dimensionless: stance average of the gravity impulse on ``p``, from a
    linear interpolation of ``rho sin(theta)`` between touchdown and liftoff."""
    return t_lo / 6 * (2 * rho_td * ca.sin(theta_td) + rho_lo * ca.sin(theta_lo))


def gravity_impulse_total(t_lo, rho_td, theta_td, rho_lo, theta_lo):
    """Dimensionless gravity impulse over the whole stance (trapezoid)."""
    return t_lo / 2 * (rho_td * ca.sin(theta_td) + rho_lo * ca.sin(theta_lo))


def scales(model, p):
    """Dimensionless ``kappa``, ``c`` and the scales ``lam`` (s), energy (J)."""
    lam = math.sqrt(model.rho0 / model.g)
    kappa = p[0] * model.rho0 / (model.m * model.g)
    c = p[1] * lam / model.m
    return kappa, c, lam, model.m * model.g * model.rho0


def stance_state(s, t, theta_td, opts, p_rate, rho_d=None, rho=None) -> tuple[Any, Any, Any, Any]:
    """Dimensionless ``(theta, theta_d, rho, rho_d)`` of the AAS at ``t``."""
    rho = rho_at(s, t) if rho is None else rho
    rho_d = rhod_at(s, t) if rho_d is None else rho_d
    theta = theta_at(s, t, theta_td)
    if opts["liftoff_rate"] == "linear":
        theta_d = p_rate * (3 - 2 * rho)
    else:
        theta_d = p_rate / rho**2
    return theta, theta_d, rho, rho_d


def to_si(model, lam, estar, th, thd, rho, rhod, E_damp, W_hip):
    """A dimensionless AAS state as the SI :data:`slipcas.models.base.STANCE_STATE` vector."""
    r0 = model.rho0
    return ca.vertcat(th, thd / lam, rho * r0, rhod * r0 / lam, E_damp * estar, W_hip * estar)


def apex_energy(model, X):
    """Mechanical energy at an apex ``[z, ydot]`` (J): ``m g z + m ydot**2/2``."""
    return model.m * (model.g * X[0] + X[1] ** 2 / 2)


def self_consistency(model, X, X_next, energy_in, x_lo, p_hat, p_next, opts: dict):
    """The AAS' checks on itself (1 = consistent), see :mod:`slipcas.maps.approx.common`.

    * energy: the apex energy change must equal the energy the approximation itself
      says entered the body (``energy_in``: spring pre-load release minus the energy
      left in the leg for SLIP (3.10), the hip work for TD-SLIP) minus its damping loss
      (3.12), within ``energy_tolerance * m g rho0``. The exact map meets this identity
      to 1e-2 m g rho0 (its hip work is the integral on its own nodes); the AAS' apex
      and its work terms come from different parts of the approximation, so their
      disagreement is a lower bound of its own energy error.
    * momentum: ``p_hat`` (2.42) after the fixed number of iterations must be within
      ``momentum_tolerance`` (dimensionless, ``m rho0 sqrt(g rho0)``) of the value one
      more update gives; far from it the fixed-point iteration has not converged and
      the stance time it produced means nothing.
    """
    residual = apex_energy(model, X_next) - apex_energy(model, X) - (energy_in - x_lo[4])
    if model.m_leg:  # the stopper collision (4.3) at liftoff
        residual = residual + model.stopper_loss(x_lo)
    e_ok = ca.fabs(residual) <= opts["energy_tolerance"] * model.m * model.g * model.rho0
    p_ok = ca.fabs(p_next - p_hat) <= opts["momentum_tolerance"]
    return ca.logic_and(e_ok, p_ok), residual


def finish_map(model, name, X, u, p, x_td, t_td, drop, x_b, x_lo, t_b, t_lo, domain_ok,
               extra_checks=(), consistency=None):
    """Flight to apex, statuses and the Function, shared by SLIP and TD-SLIP AAS maps.

    ``consistency(X_next)`` returns the self-consistency flag (see
    :func:`self_consistency`); None skips it.
    """
    ydot_lo, zdot_lo, z_lo = cartesian_velocity(model.stopper_collision(x_lo))  # (4.3) at liftoff
    X_next = ca.vertcat(z_lo + zdot_lo**2 / (2 * model.g), ydot_lo)
    t_stride = t_td + t_lo + zdot_lo / model.g
    consistent = 1 if consistency is None else consistency(X_next)
    argok = ca.logic_and(ca.logic_and(model.argument_ok(u, p), X[0] > 0), finite_all(X, u, p))
    checks = [
        (argok, Status.INVALID_ARGUMENT),
        (drop > 0, Status.APEX_BELOW_TOUCHDOWN),
        (x_td[3] < 0, Status.NO_COMPRESSION),
        *extra_checks,
        (domain_ok, Status.OUTSIDE_APPROXIMATION),
        (ca.logic_and(ca.fabs(x_b[0]) < math.pi / 2, ca.fabs(x_lo[0]) < math.pi / 2),
         Status.LEG_ANGLE_OUT_OF_RANGE),
        (ca.logic_and(x_b[2] * ca.cos(x_b[0]) > 0, z_lo > 0), Status.HIP_HITS_GROUND),
        (zdot_lo > 0, Status.NO_NEXT_APEX),
        (finite_all(X_next, x_lo, ca.vertcat(t_stride)), Status.OUTSIDE_APPROXIMATION),
        (consistent, Status.OUTSIDE_APPROXIMATION),
    ]
    valid, status = status_chain(checks)
    return map_function(name, (X, u, p), dict(
        X_next=X_next, t_td=t_td, t_b=t_b, t_lo=t_lo, t_stride=t_stride, x_td=x_td, x_b=x_b, x_lo=x_lo,
        valid=valid, status=status))


def mean_cos(theta_a, theta_b):
    """Mean of ``cos(theta)`` for ``theta`` linear in time from ``theta_a`` to ``theta_b``."""
    h = (theta_b - theta_a) / 2
    sinc = ca.if_else(ca.fabs(h) < 1e-4, 1 - h**2 / 6, ca.sin(h) / h)
    return ca.cos(theta_a + h) * sinc


def solve_stance(kappa, c, p0, rho_td, rhod_td, th_td, rho_lo_cmd, opts: dict,
                 impulse_average=None, impulse_total=None, iterations: int = 0) -> dict:
    """The AAS stance with a corrected angular momentum (2.42), iterated.

    Each of ``iterations`` passes solves the stance with the current ``p_hat`` (and
    radial gravity ``gz``), then updates ``p_hat = p0 + dp_tau + dp_g`` from its liftoff
    time and angle. ``impulse_average(T)`` / ``impulse_total(T)`` give the torque
    terms (None: no torque). Returns the final solution ``s`` and liftoff quantities.
    """
    p_hat, gz, domain = p0, 1, 1

    def solve(p_hat, gz):
        s = radial_solution(kappa, c, p_hat, rho_td, rhod_td, gz)
        t_lo, t1, t2, ok = liftoff_time(s, kappa, c, rho_lo_cmd, opts)
        return s, t_lo, t1, t2, ca.logic_and(ok, s["xi"] < 1)

    for _ in range(iterations):
        s, t_lo, _, _, ok = solve(p_hat, gz)
        domain = ca.logic_and(domain, ok)
        rho_lo, _ = liftoff_radial(s, t_lo, opts)
        th_lo = theta_at(s, t_lo, th_td)
        p_hat = p0
        if impulse_average is not None:
            p_hat += impulse_average(t_lo)
        if opts["gravity_correction"]:
            p_hat += gravity_impulse_average(t_lo, rho_td, th_td, rho_lo, th_lo)
        if opts["radial_gravity"]:
            gz = mean_cos(th_td, th_lo)
    s, t_lo, t1, t2, ok = solve(p_hat, gz)
    domain = ca.logic_and(ca.logic_and(domain, ok), t_lo > s["t_b"])
    rho_lo, rhod_lo = liftoff_radial(s, t_lo, opts)
    # the momentum one more update would give: its distance to p_hat says how far the
    # fixed number of iterations is from the self-consistent (2.42)
    p_next = p0
    if iterations > 0 and impulse_average is not None:
        p_next += impulse_average(t_lo)
    if iterations > 0 and opts["gravity_correction"]:
        p_next += gravity_impulse_average(t_lo, rho_td, th_td, rho_lo, theta_at(s, t_lo, th_td))
    p_rate = p_hat
    if opts["liftoff_momentum"] == "end":
        p_rate = p0
        if impulse_total is not None:
            p_rate += impulse_total(t_lo)
        if opts["gravity_correction"]:
            p_rate += gravity_impulse_total(t_lo, rho_td, th_td, rho_lo, theta_at(s, t_lo, th_td))
    return dict(s=s, t_lo=t_lo, t_c1=t1, t_c2=t2, rho_lo=rho_lo, rhod_lo=rhod_lo,
                p_hat=p_hat, p_next=p_next, p_rate=p_rate, domain=domain)


def slip_stance(model, X, u, p, opts: dict) -> dict:
    """All dimensionless AAS quantities of one SLIP stride (used by the map and tests)."""
    kappa, c, lam, estar = scales(model, p)
    x_td, t_td, drop = touchdown_state(model, X, u)
    r0 = model.rho0
    rho_td = x_td[2] / r0
    p0 = rho_td**2 * x_td[1] * lam
    rho_lo_cmd = u[2] / r0
    corrected = opts["gravity_correction"] or opts["radial_gravity"]
    q = solve_stance(kappa, c, p0, rho_td, x_td[3] * lam / r0, x_td[0], rho_lo_cmd, opts,
                     iterations=opts["iterations"] if corrected else 0)
    q.update(kappa=kappa, c=c, lam=lam, estar=estar, x_td=x_td, t_td=t_td, drop=drop,
             rho_lo_cmd=rho_lo_cmd)
    return q


def build_slip_approx_map(model, **opts) -> ca.Function:
    """The SLIP AAS return map (see module docstring); options already normalised."""
    X = ca.SX.sym("X", 2)
    u = ca.SX.sym("u", 3)
    p = ca.SX.sym("p", 2)
    q = slip_stance(model, X, u, p, opts)
    s, lam, estar, th_td = q["s"], q["lam"], q["estar"], q["x_td"][0]
    t_b, t_lo = s["t_b"], q["t_lo"]
    c = q["c"]
    # bottom state (always unfrozen: rho_d(t_b) = 0 exactly), momentum rate p_hat
    b = stance_state(s, t_b, th_td, opts, q["p_hat"])
    x_b = to_si(model, lam, estar, *b, c * damping_integral(s, t_b), 0)
    lo = stance_state(s, t_lo, th_td, opts, q["p_rate"], rho_d=q["rhod_lo"], rho=q["rho_lo"])
    x_lo = to_si(model, lam, estar, *lo, c * damping_integral(s, t_lo), 0)
    # the latch length below the predicted bottom: no liftoff (as in the exact map);
    # overdamped solutions are left to the OUTSIDE_APPROXIMATION check
    extra = [(ca.logic_or(s["xi"] >= 1, q["rho_lo_cmd"] > rho_at(s, t_b)), Status.NO_LIFTOFF)]
    # (3.10): the released pre-load minus what the leg keeps at its liftoff length
    energy_in = p[0] / 2 * ((model.rho0 - u[1]) ** 2 - (model.rho0 - x_lo[2]) ** 2)
    consistency = lambda X_next: self_consistency(  # noqa: E731
        model, X, X_next, energy_in, x_lo, q["p_hat"], q["p_next"], opts)[0]
    return finish_map(model, f"{model.name}_approx_map", X, u, p, q["x_td"], q["t_td"],
                      q["drop"], x_b, x_lo, t_b * lam, t_lo * lam, q["domain"], extra,
                      consistency)


def slip_liftoff_times(model, **opts) -> ca.Function:
    """Diagnostic ``(X, u, p) -> (t_c1, t_c2, rho_c1, rho_c2)`` (s, s, m, m): the two
    liftoff conditions' times and the unfrozen leg length at each."""
    X = ca.SX.sym("X", 2)
    u = ca.SX.sym("u", 3)
    p = ca.SX.sym("p", 2)
    q = slip_stance(model, X, u, p, opts)
    s, lam, r0 = q["s"], q["lam"], model.rho0
    return ca.Function(
        f"{model.name}_approx_liftoff_times", [X, u, p],
        [q["t_c1"] * lam, q["t_c2"] * lam, rho_at(s, q["t_c1"]) * r0, rho_at(s, q["t_c2"]) * r0],
        ["X", "u", "p"], ["t_c1", "t_c2", "rho_c1", "rho_c2"],
    )

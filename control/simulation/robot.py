"""A plant as the robot of the thesis' chapter 4 would be: the true stride with a leg mass,
a saturated hip torque and a servoed touchdown angle, and an apex state that is *measured*.

:class:`RobotPlant` is a plant callable ``(X, u) -> X_measured`` like every plant of
:mod:`slipcas.control.simulation.plants`:

1. the commanded touchdown angle is servoed with a bias and noise (``angle_error``), every
   torque control (a control whose unit is ``"N m"``) is clipped to ``+-tau_max``;
2. the true stride runs on the model with the plant's leg mass (the stopper collision
   (4.3) at liftoff, :meth:`~slipcas.models.base.HopperModel.stopper_collision`), by the
   exact map or the scipy reference;
3. the sensor measures the next apex: :class:`Encoder` samples the hip's flight from
   liftoff on a fixed clock (1 kHz), quantised to the encoder count (0.2 mm) with noise,
   and :func:`slipcas.estimation.apex_from_flight` fits it; :class:`ApexNoise` adds
   Gaussian noise to the true apex directly; ``sensor=None`` returns the true apex.

Everything random comes from one ``numpy`` generator seeded by ``seed``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from slipcas.arguments import ArrayLike, check_parameters
from slipcas.errors import ArgumentError, SensorError
from slipcas.estimation.apex import MIN_FLIGHT_SAMPLES, ApexEstimate, FlightFitError, apex_from_flight
from slipcas.maps.reference import reference_stride
from slipcas.models.base import DEFAULT_TAU_MAX, HopperModel, as_vector

__all__ = ["ApexNoise", "Encoder", "Flight", "RobotPlant", "SensorError", "THESIS_TAU_MAX",
           "with_leg_mass"]

#: the plant's default hip torque limit (N m): the package's one default,
#: :data:`slipcas.models.base.DEFAULT_TAU_MAX`, also the deadbeat's and the tables' bound
#: (the thesis robot's open-loop runs used a constant 7 N m, section 4.3: give
#: ``tau_max=7`` to model that actuator)
THESIS_TAU_MAX = DEFAULT_TAU_MAX


def _nonneg(name: str, v: Any, unit: str) -> float:
    try:
        x = float(v)
    except (TypeError, ValueError):
        raise ArgumentError(f"{name} must be a non-negative number ({unit}), got {v!r}") from None
    if not (x >= 0 and math.isfinite(x)):
        raise ArgumentError(f"{name} must be a non-negative finite number ({unit}), got {v!r}")
    return x


@dataclass(frozen=True)
class Flight:
    """One flight phase from liftoff to the next apex, on the plant's clock.

    Attributes: ``t_lo`` (s, liftoff time), ``y_lo``, ``z_lo`` (m, hip at liftoff, after the
    stopper collision), ``ydot`` (m/s), ``zdot_lo`` (m/s, upwards at liftoff), ``g`` (m/s^2).
    """

    t_lo: float
    y_lo: float
    z_lo: float
    ydot: float
    zdot_lo: float
    g: float

    @property
    def t_apex(self) -> float:
        """Time of the apex (s)."""
        return self.t_lo + self.zdot_lo / self.g

    def position(self, t: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Hip ``(y, z)`` (m) at the times ``t`` (s, a float or an array) of this flight."""
        s = np.asarray(t, float) - self.t_lo
        return self.y_lo + self.ydot * s, self.z_lo + self.zdot_lo * s - self.g * s**2 / 2


@dataclass(frozen=True)
class ApexNoise:
    """The apex measured directly with independent Gaussian errors.

    Parameters
    ----------
    sigma_z : float
        Standard deviation of the apex height (m).
    sigma_ydot : float
        Standard deviation of the horizontal speed (m/s).
    """

    sigma_z: float = 0.0
    sigma_ydot: float = 0.0

    def __post_init__(self):
        _nonneg("sigma_z", self.sigma_z, "m")
        _nonneg("sigma_ydot", self.sigma_ydot, "m/s")

    def measure(self, flight: Flight, rng: np.random.Generator, stride: int = 0) -> ApexEstimate:
        """The apex ``[z, ydot]`` of ``flight`` plus noise, with its covariance."""
        X = np.array([flight.z_lo + flight.zdot_lo**2 / (2 * flight.g), flight.ydot])
        sd = np.array([self.sigma_z, self.sigma_ydot], float)
        X = X + sd * rng.standard_normal(2)
        return ApexEstimate(X=X, cov=np.diag(sd**2), t_apex=flight.t_apex, var_t_apex=0.0,
                            y_apex=flight.position(flight.t_apex)[0].item(), sigma=np.zeros(2), n_used=0)


@dataclass(frozen=True)
class Encoder:
    """Planarizer encoders read at a fixed rate: the hip position quantised to the count,
    with noise, from liftoff to the apex (plus ``lookahead``).

    Parameters
    ----------
    rate : float
        Sample rate (Hz), default 1000 (the thesis robot's control loop).
    resolution : float
        Hip displacement per encoder count (m), default 0.2e-3.
    noise : float
        Standard deviation of the position noise before quantisation (m), default 0.2e-3.
    lookahead : float
        Time past the apex the samples run on (s), default 0: a controller acting at the
        apex has only the ascent.
    glitch : float
        Probability that a sample is a glitch (a wrong reading off by ``glitch_size``),
        default 0; the apex fit rejects a few.
    glitch_size : float
        Size of a glitch (m), default 0.02.
    dropout : float
        Probability that a sample is missing (NaN: the reading failed), default 0;
        missing samples are left out of the fit.
    """

    rate: float = 1000.0
    resolution: float = 0.2e-3
    noise: float = 0.2e-3
    lookahead: float = 0.0
    glitch: float = 0.0
    glitch_size: float = 0.02
    dropout: float = 0.0

    def __post_init__(self):
        if not (_nonneg("rate", self.rate, "Hz") > 0):
            raise ArgumentError(f"rate must be positive (Hz), got {self.rate!r}")
        _nonneg("resolution", self.resolution, "m per count")
        _nonneg("noise", self.noise, "m")
        _nonneg("lookahead", self.lookahead, "s")
        _nonneg("glitch_size", self.glitch_size, "m")
        for name in ("glitch", "dropout"):
            v = _nonneg(name, getattr(self, name), "probability")
            if v >= 1:
                raise ArgumentError(f"{name} must be a probability in [0, 1), got {v!r}")

    @property
    def sigma(self) -> float:
        """Standard deviation of one sample's error (m): noise and quantisation
        ``resolution/sqrt(12)``."""
        return math.sqrt(self.noise**2 + self.resolution**2 / 12)

    def samples(self, flight: Flight, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Sample times (s) and readings ``y``, ``z`` (m, NaN where missing) of ``flight``
        on the clock ``k/rate``."""
        dt = 1.0 / self.rate
        k0 = math.floor(flight.t_lo / dt) + 1
        k1 = math.floor((flight.t_apex + self.lookahead) / dt)
        t = np.arange(k0, k1 + 1) * dt
        y, z = flight.position(t)
        out = []
        for c in (y, z):
            c = c + self.noise * rng.standard_normal(t.size)
            if self.glitch:
                c = c + np.where(rng.random(t.size) < self.glitch, self.glitch_size, 0.0)
            if self.resolution:
                c = np.round(c / self.resolution) * self.resolution
            out.append(c)
        if self.dropout:
            missing = rng.random(t.size) < self.dropout
            out = [np.where(missing, np.nan, c) for c in out]
        return t, out[0], out[1]

    def measure(self, flight: Flight, rng: np.random.Generator, stride: int = 0) -> ApexEstimate:
        """The apex estimate of ``flight`` from its samples.

        Raises
        ------
        SensorError
            Fewer than :data:`~slipcas.estimation.apex.MIN_FLIGHT_SAMPLES` valid samples,
            or samples the apex fit refuses (more outliers than it may reject, not ballistic).
        """
        t, y, z = self.samples(flight, rng)
        ok = np.isfinite(y) & np.isfinite(z)
        n_ok = int(ok.sum())
        if n_ok < MIN_FLIGHT_SAMPLES:
            raise SensorError(
                f"stride {stride}: too few flight samples for the apex fit: {n_ok} valid of {t.size} "
                f"in {flight.t_apex + self.lookahead - flight.t_lo:.4g} s at {self.rate:g} Hz (needs "
                f"{MIN_FLIGHT_SAMPLES})")
        sigma = self.sigma if self.sigma > 0 else None
        try:
            return apex_from_flight(t[ok], y[ok], z[ok], g=flight.g, sigma_y=sigma, sigma_z=sigma)
        except FlightFitError as exc:
            raise SensorError(f"stride {stride}: bad sensor samples, the apex fit refused them: {exc}") from exc


def with_leg_mass(model: HopperModel, m_leg: float) -> HopperModel:
    """A copy of ``model`` (same class and constants) with leg mass ``m_leg`` (kg)."""
    if float(m_leg) == model.m_leg:
        return model
    consts = {c: getattr(model, c) for c in type(model).constants}
    consts["m_leg"] = float(m_leg)
    return type(model)(**consts)


class RobotPlant:
    """The thesis robot as a plant: ``plant(X, u)`` runs one true stride and returns the
    *measured* next apex ``[z, ydot]`` (m, m/s).

    Parameters
    ----------
    model : HopperModel
        The model family of the robot (the thesis robot: ``slipcas.TdSlip()``).
    p_true : array (2,)
        True ``[k, d]`` (N/m, N s/m).
    m_leg : float, optional
        Leg mass of the robot (kg): the stopper collision (4.3) at liftoff. Default: the
        model's own ``m_leg``.
    tau_max : float
        Hip torque limit (N m), default :data:`THESIS_TAU_MAX` = 20 (the package's one default,
        as the deadbeat's and the tables' ``tau_max``); every control whose unit is
        ``"N m"`` is clipped to ``[-tau_max, tau_max]`` (``inf``: no limit; a model
        without a torque control is not affected).
    angle_error : float or (float, float)
        Touchdown-angle servo error: a bias (rad), or ``(bias, standard deviation)`` (rad).
    sensor : Encoder, ApexNoise or None
        How the apex is measured (default :class:`Encoder` ``()``: 1 kHz, 0.2 mm per count,
        0.2 mm noise); ``None``: the true apex.
    seed : int, optional
        Seed of the plant's random numbers (servo and sensor noise, sample clock phase).
    kind : {"exact", "reference"}
        The true stride: the exact map, or the scipy reference (about 10x slower).

    Attributes
    ----------
    p : numpy.ndarray (2,)
        True parameters.
    n : int
        Strides run.
    last : dict
        Of the latest stride: event times ``t_td``, ``t_b``, ``t_lo``, ``t_stride`` (s),
        the applied control ``u_applied``, the true next apex ``X_true``, whether the torque
        ``saturated``.
    last_estimate : ApexEstimate or None
        The latest apex measurement with its covariance ``cov`` (m^2, m^2/s^2).
    X_true : list of numpy.ndarray
        True apex states, starting with the first one the plant was called from.

    Raises
    ------
    slipcas.StepError
        From a call, when the true stride cannot complete (a fall).
    slipcas.SensorError
        From a call, when the sensor cannot measure the apex.
    """

    def __init__(self, model: HopperModel, p_true: ArrayLike, m_leg: float | None = None,
                 tau_max: float = THESIS_TAU_MAX, angle_error: float | ArrayLike = 0.0,
                 sensor: Encoder | ApexNoise | None = Encoder(), seed: int | None = None,
                 kind: str = "exact"):
        if kind not in ("exact", "reference"):
            raise ArgumentError(f"kind must be 'exact' or 'reference', got {kind!r}")
        self.p_true = as_vector("p_true", p_true, 2, ("k", "d"))
        check_parameters(self.p_true[0], self.p_true[1], name="p_true")
        m_leg = model.m_leg if m_leg is None else _nonneg("m_leg", m_leg, "kg")
        self.model = with_leg_mass(model, m_leg)
        try:
            tau = float(tau_max)
        except (TypeError, ValueError):
            raise ArgumentError(f"tau_max must be a positive number (N m) or inf, got {tau_max!r}") from None
        if not tau > 0:
            raise ArgumentError(f"tau_max must be a positive number (N m) or inf, got {tau_max!r}")
        self.tau_max = tau
        err = np.atleast_1d(np.asarray(angle_error, dtype=float)).reshape(-1)
        if err.size == 1:
            err = np.array([err[0], 0.0])
        if err.size != 2 or not np.all(np.isfinite(err)) or err[1] < 0 or abs(err[0]) >= math.pi / 4:
            raise ArgumentError(f"angle_error must be a bias (rad, |bias| < pi/4) or (bias, sd >= 0) (rad), "
                                f"got {angle_error!r}")
        self.angle_bias, self.angle_sd = float(err[0]), float(err[1])
        if sensor is not None and not hasattr(sensor, "measure"):
            raise ArgumentError(f"sensor must be an Encoder, an ApexNoise or None, got {sensor!r}")
        self.sensor = sensor
        self.seed = seed
        self.kind = kind
        self._torque = [i for i, unit in enumerate(model.control_units) if unit == "N m"]
        if kind == "exact":
            self.model.exact_map()  # build now, not inside the first stride
        self.reset()

    def __repr__(self) -> str:
        return (f"RobotPlant({self.model!r}, p_true={self.p_true.tolist()}, tau_max={self.tau_max!r}, "
                f"angle_error=({self.angle_bias!r}, {self.angle_sd!r}), sensor={self.sensor!r}, "
                f"seed={self.seed!r}, kind={self.kind!r})")

    @property
    def p(self) -> np.ndarray:
        return self.p_true.copy()

    @property
    def m_leg(self) -> float:
        return self.model.m_leg

    def reset(self) -> None:
        """Start again: stride 0, clock and position 0, the random numbers from ``seed``."""
        self.rng = np.random.default_rng(self.seed)
        self.n = 0
        self.t = self.rng.uniform(0, 1e-3)  # the apex time on the sample clock: a random phase
        self.y = 0.0
        self.last: dict = {}
        self.last_estimate: ApexEstimate | None = None
        self.X_true: list[np.ndarray] = []

    def applied_control(self, u: ArrayLike) -> tuple[np.ndarray, bool]:
        """The control the robot applies for the command ``u``: servoed touchdown angle (bias
        plus a noise draw), torques clipped to ``tau_max``; and whether one was clipped."""
        ua = np.array(u, dtype=float).reshape(-1)
        if ua.size != 3:
            raise ArgumentError(f"u must have 3 entries {list(self.model.control_names)}, got {ua.size}")
        ua[0] += self.angle_bias + (self.angle_sd * self.rng.standard_normal() if self.angle_sd else 0.0)
        saturated = False
        for i in self._torque:
            if abs(ua[i]) > self.tau_max:
                saturated = True
                ua[i] = math.copysign(self.tau_max, ua[i])
        return ua, saturated

    def __call__(self, X: ArrayLike, u: ArrayLike) -> np.ndarray:
        model = self.model
        X_now = self.X_true[-1] if self.X_true else np.asarray(X, float).reshape(-1)
        ua, saturated = self.applied_control(u)
        if self.kind == "exact":
            res = model.evaluate(X_now, ua, self.p_true)
            t_td, t_b, t_lo, t_stride = res.t_td, res.t_b, res.t_lo, res.t_stride
            X_next, x_lo = np.asarray(res.X_next, float), np.asarray(res.x_lo, float)
        else:
            Xc, uc, pc = model.check_arguments(X_now, ua, self.p_true)
            r = reference_stride(model, Xc, uc, pc)
            t_td, t_b, t_lo, t_stride = r.t_td, r.t_b, r.t_lo, r.t_stride
            X_next, x_lo = np.asarray(r.X_next, float), np.asarray(r.x_lo, float)
        if not self.X_true:
            self.X_true.append(X_now.copy())
        # hip at liftoff (toe at y_toe) and its velocity after the stopper collision
        rho_td = float(model.touchdown_length(ua))
        y_toe = self.y + X_now[1] * t_td - rho_td * math.sin(ua[0])
        th, rho = float(x_lo[0]), float(x_lo[2])
        z_lo = rho * math.cos(th)
        flight = Flight(t_lo=self.t + t_td + t_lo, y_lo=y_toe + rho * math.sin(th), z_lo=z_lo,
                        ydot=float(X_next[1]), zdot_lo=math.sqrt(max(2 * model.g * (X_next[0] - z_lo), 0.0)),
                        g=model.g)
        stride = self.n
        self.n += 1
        self.t = flight.t_apex
        self.y = float(flight.position(flight.t_apex)[0])
        self.X_true.append(X_next.copy())
        self.last = {"t_td": t_td, "t_b": t_b, "t_lo": t_lo, "t_stride": t_stride, "u_applied": ua,
                     "X_true": X_next.copy(), "saturated": saturated}
        if self.sensor is None:
            self.last_estimate = ApexEstimate(X=X_next.copy(), cov=np.zeros((2, 2)), t_apex=self.t,
                                              var_t_apex=0.0, y_apex=self.y, sigma=np.zeros(2), n_used=0)
        else:
            self.last_estimate = self.sensor.measure(flight, self.rng, stride)
        return np.array(self.last_estimate.X, dtype=float)

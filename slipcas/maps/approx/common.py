"""Dispatcher for the approximate analytic return maps (the thesis' AAS).

``model.approx_map(**options)`` builds :class:`ApproxMapOptions` (which validates them and
is the map's cache key) then calls :func:`build_approx_map`. The maps are closed-form
CasADi SX expressions (no integrator, no rootfinder) with the exact map's signature:
inputs ``X`` (2), ``u`` (3), ``p`` (2); outputs
``X_next, t_td, t_b, t_lo, t_stride, x_td, x_b, x_lo, valid, status``.

Options (all optional). Without a ``variant`` the map starts from the model's
:attr:`~slipcas.models.base.HopperModel.default_approx_options` (SLIP: the thesis' map;
TD-SLIP: the ``end`` variant), so that ``model.approx_map()``, ``model.step(approx=True)``,
the deadbeat, the controller, the tables and the C export all use one map unless the
user passes others; the option defaults below are the thesis' version:

``variant`` : str
    A name from :data:`VARIANTS` for the model (``"thesis"``: the thesis' map); expands to
    its options over the thesis' defaults, which explicit options then override.
``precision`` : ``"double"`` (default) | ``"single"``
    The arithmetic the map is built for (:mod:`slipcas.precision`); the AAS map has no
    tolerance that depends on it, but the deadbeat built on it does.
``gamma`` : float > 0, default 2
    Freezing instant of the decay in the liftoff conditions, ``exp(-xi w0 gamma t_b)``.
``iterations`` : int >= 0, default 3
    Fixed number of angular-momentum updates (2.42) (TD-SLIP always; SLIP only with
    ``gravity_correction`` or ``radial_gravity``).
``gravity_correction`` : bool, default False
    Add the averaged gravity impulse (2.44) to the angular momentum.
``radial_gravity`` : bool, default False
    Replace ``cos(theta) = 1`` (Assumption 1) in the radial equation by its stance mean
    for ``theta`` linear in time between touchdown and the previous liftoff estimate.
``liftoff_momentum`` : ``"average"`` (default) | ``"end"``
    Momentum for the liftoff angular rate: the stance average ``p_hat`` used in the
    whole solution (thesis), or ``p0`` plus the whole stance impulse.
``liftoff_newton`` : int >= 0, default 0
    Closed-form Newton corrections of the liftoff time on the unfrozen radial solution.
``liftoff_state`` : ``"unfrozen"`` (default) | ``"frozen"``
    Exponential used for ``rho``, ``rho_d`` at liftoff (thesis silent; picked by accuracy).
    With ``liftoff_newton > 0`` the unfrozen solution is always used.
``liftoff_rate`` : ``"momentum"`` (default) | ``"linear"``
    Liftoff ``theta_d`` as ``p/rho**2`` or from the linearised (2.32) (thesis silent;
    picked by accuracy).
``energy_tolerance`` : float > 0 or inf, default 0.1 (SLIP), 0.5 (TD-SLIP)
    Self-check of the energy bookkeeping, in units of ``m g rho0``: the apex energy
    change must equal the energy the approximation says entered (SLIP (3.10): released
    pre-load minus the energy left in the leg; TD-SLIP: its predicted hip work) minus its
    damping loss (3.12). Its largest disagreement over deadbeat strides of the thesis'
    ranges is 0.031 (SLIP, Table 3.1), 0.37 (TD-SLIP thesis variant) and 0.13 (``end``)
    (Table 3.3); the exact map meets it to 0.01. A stride beyond it is
    ``OUTSIDE_APPROXIMATION``. ``inf`` switches the check off.
``momentum_tolerance`` : float > 0 or inf, default 0.05
    Self-check of the momentum fixed point (2.42) (dimensionless momentum
    ``p = rho**2 theta_d`` in units of ``rho0 sqrt(g rho0)``): after ``iterations``
    updates, ``p_hat`` must be this close to the value one more update gives (0 to
    1e-3 in the thesis' range; 0.17 to 0.97 for hip torques of 200 to 1000 N m, where
    the iteration diverges). Only where the momentum is iterated.
``torque_average`` : ``"ramp"`` (default) | ``"thesis"``  (TD-SLIP only)
    Torque correction of the momentum: the exact stance average of the ramp's impulse
    for any ``t_f`` (equal to (2.43) ``tau0 t_lo/3`` when ``t_f = t_lo``), or (2.43)
    literally, whatever ``t_f`` is.
"""
from __future__ import annotations

import importlib
import math
from dataclasses import dataclass
from typing import Any, Callable

import casadi as ca

from slipcas.errors import ArgumentError
from slipcas.precision import check_precision, precision_option

COMMON_DEFAULTS: dict[str, Any] = {
    "gamma": 2.0,
    "iterations": 3,
    "gravity_correction": False,
    "radial_gravity": False,
    "liftoff_momentum": "average",
    "liftoff_newton": 0,
    "liftoff_state": "unfrozen",
    "liftoff_rate": "momentum",
}
DEFAULTS: dict[str, dict[str, Any]] = {
    "slip": dict(COMMON_DEFAULTS, energy_tolerance=0.1, momentum_tolerance=0.05),
    "tdslip": dict(COMMON_DEFAULTS, torque_average="ramp", energy_tolerance=0.5,
                   momentum_tolerance=0.05),
}
_CHOICES = {
    "liftoff_momentum": ("average", "end"),
    "liftoff_state": ("unfrozen", "frozen"),
    "liftoff_rate": ("momentum", "linear"),
    "torque_average": ("ramp", "thesis"),
}

#: Named variants per model: name -> (options, one-line description). ``thesis`` is
#: the default map.
VARIANTS: dict[str, dict[str, tuple[dict[str, Any], str]]] = {
    "slip": {
        "thesis": ({}, "section 2.2.1 as printed: no gravity correction, gamma = 2"),
        "gravity": (
            {"gravity_correction": True},
            "plus the averaged gravity impulse (2.44) on the momentum, 3 iterations",
        ),
        "gravity_end": (
            {"gravity_correction": True, "liftoff_momentum": "end"},
            "gravity correction and the liftoff rate from the end-of-stance momentum",
        ),
        "newton": ({"liftoff_newton": 2}, "thesis plus 2 closed-form Newton steps on liftoff"),
        "best": (
            {"gravity_correction": True, "liftoff_momentum": "end", "liftoff_newton": 2},
            "gravity correction, end-of-stance momentum, Newton liftoff",
        ),
    },
    "tdslip": {
        "thesis": ({}, "section 2.2.2: p_hat = p0 + ramp impulse average, 3 iterations"),
        "end": (
            {"liftoff_momentum": "end"},
            "liftoff rate from the end-of-stance momentum p0 + int tau dt",
        ),
        "gravity": ({"gravity_correction": True}, "plus the gravity correction (2.44)"),
        "gravity_end": (
            {"gravity_correction": True, "liftoff_momentum": "end"},
            "gravity correction and the end-of-stance momentum",
        ),
    },
}


#: the builder of each AAS family (``module:function``)
BUILDERS = {"slip": "slipcas.maps.approx.slip:build_slip_approx_map",
            "tdslip": "slipcas.maps.approx.tdslip:build_tdslip_approx_map"}


def approx_family(model) -> str:
    """The AAS family of ``model`` (``"slip"`` or ``"tdslip"``): its
    :attr:`~slipcas.models.base.HopperModel.approx_family`, else its ``name`` (a subclass of
    Slip with its own name keeps SLIP's AAS); ArgumentError when there is none."""
    name = getattr(model, "approx_family", None) or getattr(model, "name", None)
    _check_family(name)
    return str(name)


def _check_family(name: Any) -> None:
    if name not in DEFAULTS:
        raise ArgumentError(f"no approximate map for model {name!r} (known: {sorted(DEFAULTS)})")


def _as_bool(name: str, v: Any) -> bool:
    if isinstance(v, bool) or v in (0, 1):
        return bool(v)
    raise ArgumentError(f"option {name} must be a bool, got {v!r}")


def _as_int(name: str, v: Any, lo: int, hi: int) -> int:
    if isinstance(v, bool) or not isinstance(v, (int,)) and not (isinstance(v, float) and v.is_integer()):
        raise ArgumentError(f"option {name} must be an integer in [{lo}, {hi}], got {v!r}")
    v = int(v)
    if not lo <= v <= hi:
        raise ArgumentError(f"option {name} must be an integer in [{lo}, {hi}], got {v}")
    return v


def _as_gamma(name: str, v: Any) -> float:
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ArgumentError(f"option gamma must be a positive number, got {v!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise ArgumentError(f"option gamma must be a positive number, got {v!r}")
    return v


def _as_tolerance(name: str, v: Any) -> float:
    try:
        v = float(v)
    except (TypeError, ValueError):
        raise ArgumentError(f"option {name} must be a positive number or inf, got {v!r}") from None
    if not v > 0:  # also refuses NaN; inf switches the check off
        raise ArgumentError(f"option {name} must be a positive number or inf, got {v!r}")
    return v


def _as_choice(name: str, v: Any) -> Any:
    if v not in _CHOICES[name]:
        raise ArgumentError(f"option {name} must be one of {list(_CHOICES[name])}, got {v!r}")
    return v


#: the check of each option: ``(name, value) -> value`` in its canonical type, or ArgumentError
_CHECKS: dict[str, Callable[[str, Any], Any]] = {
    "gamma": _as_gamma,
    "energy_tolerance": _as_tolerance,
    "momentum_tolerance": _as_tolerance,
    "iterations": lambda name, v: _as_int(name, v, 0, 20),
    "liftoff_newton": lambda name, v: _as_int(name, v, 0, 10),
    "gravity_correction": _as_bool,
    "radial_gravity": _as_bool,
    **{name: _as_choice for name in _CHOICES},
}


def _check_option(name: str, v: Any) -> Any:
    check = _CHECKS.get(name)
    return v if check is None else check(name, v)


def _start_values(model, family: str, options: dict[str, Any]) -> dict[str, Any]:
    """The options before the caller's own: the thesis' defaults, then the caller's
    ``variant`` (popped from ``options``) or else the model's own default map."""
    out = dict(DEFAULTS[family])
    if "variant" not in options:  # the model's own default map, unless the user names a variant
        defaults = dict(getattr(model, "default_approx_options", {}) or {})
        if "variant" in defaults:
            out.update(VARIANTS[family][defaults.pop("variant")][0])
        out.update(defaults)
        return out
    variant = options.pop("variant")
    if variant not in VARIANTS[family]:
        raise ArgumentError(f"option variant must be one of {sorted(VARIANTS[family])} for {family}, got {variant!r}")
    out.update(VARIANTS[family][variant][0])
    return out


@dataclass(frozen=True)
class ApproxMapOptions:
    """The complete, validated options of an AAS map (see the module docstring), every
    default written out: equal maps have equal options, so an instance is the map's cache
    key. Build one from a caller's keywords with :meth:`from_options` (variants and the
    model's :attr:`~slipcas.models.base.HopperModel.default_approx_options` applied);
    constructing it directly validates every field, and a field left None takes the
    thesis' default of the ``family`` (``"slip"`` or ``"tdslip"``).

    Raises
    ------
    ArgumentError
        A ``ValueError`` naming an unknown option, variant or a bad value.
    """

    family: str
    gamma: float | None = None
    iterations: int | None = None
    gravity_correction: bool | None = None
    radial_gravity: bool | None = None
    liftoff_momentum: str | None = None
    liftoff_newton: int | None = None
    liftoff_state: str | None = None
    liftoff_rate: str | None = None
    energy_tolerance: float | None = None
    momentum_tolerance: float | None = None
    #: TD-SLIP only (None for SLIP)
    torque_average: str | None = None
    precision: str = "double"

    def __post_init__(self) -> None:
        _check_family(self.family)
        check_precision(self.precision)
        names = DEFAULTS[self.family]
        if "torque_average" not in names and self.torque_average is not None:
            raise ArgumentError(f"unknown option 'torque_average' for the {self.family} approximate map "
                                f"(known: {sorted(names)})")
        for name, default in names.items():
            value = getattr(self, name)
            object.__setattr__(self, name, _check_option(name, default if value is None else value))

    @classmethod
    def from_options(cls, model, options: dict[str, Any] | None = None) -> "ApproxMapOptions":
        """The options of ``model``'s AAS map from the caller's ``options`` (the keywords of
        :meth:`~slipcas.models.base.HopperModel.approx_map`, possibly with a ``variant``)."""
        family = approx_family(model)
        options = dict(options or {})
        precision = precision_option(options.pop("precision", None)).get("precision", "double")
        values = _start_values(model, family, options)
        for name, v in options.items():
            if name not in values:
                raise ArgumentError(f"unknown option {name!r} for the {family} approximate map (known: {sorted(values)})")
            values[name] = _check_option(name, v)
        return cls(family=family, precision=precision, **values)

    def as_dict(self) -> dict[str, Any]:
        """Every option of the model's map by name (``precision`` only when single): the
        dict :func:`normalize_options` returns and the builders take."""
        out = {name: getattr(self, name) for name in DEFAULTS[self.family]}
        out.update(precision_option(self.precision))
        return out


def normalize_options(model, options: dict[str, Any]) -> dict[str, Any]:
    """Validate and complete approximate-map options for ``model``.

    Parameters
    ----------
    model : HopperModel
        A :class:`~slipcas.Slip` or :class:`~slipcas.TdSlip`.
    options : dict
        User options (see the module docstring), possibly with ``variant``.

    Returns
    -------
    dict
        Every option of the model with its value (a canonical cache key):
        ``ApproxMapOptions.from_options(model, options).as_dict()``.

    Raises
    ------
    ArgumentError
        A ``ValueError`` naming the option for an unknown name, variant or a bad value.
    """
    return ApproxMapOptions.from_options(model, options).as_dict()


def build_approx_map(model, **opts: Any) -> ca.Function:
    """Build the AAS return map of ``model`` (a ``casadi.Function`` named
    ``<model>_approx_map``); ``opts`` as returned by :func:`normalize_options`."""
    opts = normalize_options(model, opts)
    module, attr = BUILDERS[approx_family(model)].split(":")
    return getattr(importlib.import_module(module), attr)(model, **opts)

"""The model-dependent defaults of an export: the fallback control a failed deadbeat
returns (:func:`default_fallback_control`, checked by :func:`check_fallback_control`) and
the example inputs (:func:`example_defaults`) that ``example_main.c``, the firmware loop
and the finite guard's reference estimate start from. Needs only the model: every module
of :mod:`slipcas.codegen` may import it.
"""
from __future__ import annotations

import math
from typing import Sequence

__all__ = ["default_fallback_control", "check_fallback_control", "example_defaults"]


def default_fallback_control(model) -> list[float]:
    """The finite control ``deadbeat`` returns with a non-zero status (the model's
    ``fallback_control()``): SLIP ``[-0.2 rad, rho0, rho0]``, TD-SLIP ``[-0.25 rad, 0 N m,
    0.1 s]``. A placeholder that is safe to pass around, not a control to rely on: act on
    the status."""
    return list(model.fallback_control())


def check_fallback_control(model, fallback_control) -> list[float]:
    """``fallback_control`` as 3 floats, checked: finite, ``|theta_td| < pi/2`` rad; SLIP
    ``0 < rho_td, rho_lo <= rho0`` (m); TD-SLIP ``t_f > 0`` (s). None: the default.

    Raises
    ------
    ValueError
        Naming ``fallback_control`` and the entry.
    """
    if fallback_control is None:
        return default_fallback_control(model)
    try:
        v = [float(x) for x in fallback_control]
    except (TypeError, ValueError):
        raise ValueError(f"fallback_control must be 3 numbers, got {fallback_control!r}") from None
    names = list(model.control_names)
    if len(v) != 3:
        raise ValueError(f"fallback_control must be 3 numbers ({', '.join(names)}), got {len(v)}")
    for n, x, unit in zip(names, v, model.control_units):
        if not math.isfinite(x):
            raise ValueError(f"fallback_control {n} ({unit}) must be finite, got {x}")
    if not abs(v[0]) < math.pi / 2:
        raise ValueError(f"fallback_control theta_td (rad) must lie in (-pi/2, pi/2), got {v[0]}")
    model.check_control_entries("fallback_control", v)
    return v



def example_defaults(model, p: Sequence[float] | None = None) -> dict[str, list[float]]:
    """Inputs of ``example_main.c`` for this model: ``X`` (m, m/s), ``X_goal``, ``p_hat``
    (the estimate), ``p_true`` (the plant's parameters, N/m and N s/m).

    Without ``p`` the thesis' reference ranges (Table 3.1 / 3.3, for the class' default
    ``m``, ``rho0``, ``g``) are carried over to this model's constants in the AAS'
    dimensionless units (lengths / rho0, speeds / sqrt(g rho0), ``k rho0/(m g)``,
    ``d sqrt(rho0/g)/m``): mid-range plant, a goal 10 % of the range away, an estimate
    off by -20 % (k) and +25 % (d). With ``p = [k, d]`` the plant is ``p`` itself.
    """
    r = model.ranges
    ref = type(model)()
    z_s = model.rho0 / ref.rho0
    v_s = math.sqrt(model.g * model.rho0 / (ref.g * ref.rho0))
    k_s = (model.m * model.g / model.rho0) / (ref.m * ref.g / ref.rho0)
    d_s = (model.m * math.sqrt(model.g / model.rho0)) / (ref.m * math.sqrt(ref.g / ref.rho0))
    mid = lambda key: 0.5 * (r[key][0] + r[key][1])  # noqa: E731
    span = lambda key: r[key][1] - r[key][0]  # noqa: E731
    X = [mid("z") * z_s, mid("ydot") * v_s]
    goal = [X[0] + 0.1 * span("z") * z_s, X[1] + 0.1 * span("ydot") * v_s]
    if p is None:
        p_true = [mid("k") * k_s, mid("d") * d_s]
    else:
        p_true = [float(v) for v in p]
        if len(p_true) != 2 or not all(math.isfinite(v) for v in p_true) or p_true[0] <= 0 or p_true[1] < 0:
            raise ValueError(f"example_p must be [k > 0 (N/m), d >= 0 (N s/m)], finite, got {p!r}")
    p_hat = [0.8 * p_true[0], 1.25 * p_true[1]]
    return {"X": X, "X_goal": goal, "p_hat": p_hat, "p_true": p_true}

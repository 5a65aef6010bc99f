"""Random strides over the thesis' reference ranges (Table 3.1 / 3.3), for tests,
benchmarks and accuracy studies."""
from __future__ import annotations

import numpy as np

#: control ranges that give valid strides over the reference goal/parameter ranges
CONTROL_RANGES = {
    "slip": {"theta_td": (-0.4, -0.05), "rho_td": (0.9, 1.0), "rho_lo": (0.9, 1.0)},
    "tdslip": {"theta_td": (-0.45, -0.1), "tau0": (0.0, 10.0), "t_f": (0.04, 0.15)},
}


def random_stride(model, rng: np.random.Generator):
    """One random ``(X, u, p)`` over ``model.ranges`` and :data:`CONTROL_RANGES`.

    Leg lengths are scaled by ``model.rho0`` for SLIP. The stride is not guaranteed to
    be valid; callers keep the ones the map accepts.
    """
    r = model.ranges
    X = np.array([rng.uniform(*r["z"]), rng.uniform(*r["ydot"])])
    p = np.array([rng.uniform(*r["k"]), rng.uniform(*r["d"])])
    c = CONTROL_RANGES[model.name]
    u = np.array([rng.uniform(*c[name]) for name in model.control_names])
    if model.name == "slip":
        u[1:] *= model.rho0
    return X, u, p


def valid_strides(model, n: int, seed: int = 0, accept=None):
    """``n`` random strides for which ``accept(X, u, p)`` (default: the exact map's
    status is 0) holds."""
    rng = np.random.default_rng(seed)
    f = model.exact_map()
    out = []
    while len(out) < n:
        X, u, p = random_stride(model, rng)
        ok = accept(X, u, p) if accept else int(f(X=X, u=u, p=p)["status"]) == 0
        if ok:
            out.append((X, u, p))
    return out


def random_goal_cases(model, n: int, seed: int = 0, rel: float = 0.05):
    """``n`` random ``(X, X_goal, p)`` over ``model.ranges`` (Table 3.1 / 3.3) with the
    goal within ``+-rel`` (relative) of the current apex, for deadbeat studies."""
    rng = np.random.default_rng(seed)
    r = model.ranges
    out = []
    for _ in range(n):
        X = np.array([rng.uniform(*r["z"]), rng.uniform(*r["ydot"])])
        p = np.array([rng.uniform(*r["k"]), rng.uniform(*r["d"])])
        out.append((X, X * (1 + rng.uniform(-rel, rel, 2)), p))
    return out

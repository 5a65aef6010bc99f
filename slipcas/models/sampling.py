"""Random strides over the thesis' reference ranges (Table 3.1 / 3.3), for tests,
benchmarks and accuracy studies."""
from __future__ import annotations

import numpy as np

from slipcas.models.registry import model_class, model_names

#: control ranges that give valid strides over the reference goal/parameter ranges, by model
#: name (each model's ``typical_controls``; SLIP's leg lengths in units of ``rho0``)
CONTROL_RANGES = {name: dict(model_class(name).typical_controls) for name in model_names()}


def random_stride(model, rng: np.random.Generator):
    """One random ``(X, u, p)`` over ``model.ranges`` and ``model.typical_controls``
    (:data:`CONTROL_RANGES`) times ``model.typical_control_scale()`` (SLIP's leg lengths
    scaled by ``rho0``).

    The stride is not guaranteed to be valid; callers keep the ones the map accepts.
    """
    r = model.ranges
    X = np.array([rng.uniform(*r["z"]), rng.uniform(*r["ydot"])])
    p = np.array([rng.uniform(*r["k"]), rng.uniform(*r["d"])])
    c = model.typical_controls
    u = np.array([rng.uniform(*c[name]) for name in model.control_names])
    u *= np.asarray(model.typical_control_scale(), dtype=float)
    return X, u, p


def valid_strides(model, n: int, seed: int = 0, accept=None):
    """``n`` random strides for which ``accept(X, u, p)`` (default: the exact map's
    status is 0) holds."""
    rng = np.random.default_rng(seed)
    f = model.exact_map()
    out: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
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

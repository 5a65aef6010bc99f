"""The one check of the adapted parameters ``p = [k, d]`` (spring N/m, damping N s/m)."""
from __future__ import annotations

import math
from typing import Any

from slipcas.errors import ArgumentError


def check_parameters(k: Any, d: Any, name: str = "p") -> tuple[float, float]:
    """``(k, d)`` as floats, or :class:`~slipcas.ArgumentError` (a ``SlipcasError`` and a
    ``ValueError``) naming the entry: ``k`` must be a finite number > 0 (N/m), ``d`` a finite
    number >= 0 (N s/m).

    Parameters
    ----------
    k, d : float
        Spring stiffness (N/m) and damping (N s/m).
    name : str
        The argument's name in the message (``"p"`` gives ``p[k]``, ``p[d]``).
    """
    k, d = _real(name, "k", k), _real(name, "d", d)
    if not (math.isfinite(k) and k > 0):
        raise ArgumentError(f"{name}[k] (spring, N/m) must be positive and finite, got {k!r}")
    if not (math.isfinite(d) and d >= 0):
        raise ArgumentError(f"{name}[d] (damping, N s/m) must be non-negative and finite, got {d!r}")
    return k, d


def _real(name: str, entry: str, value: Any) -> float:
    if isinstance(value, (str, bytes)):
        raise ArgumentError(f"{name}[{entry}] must be a real number, got the text {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ArgumentError(f"{name}[{entry}] must be a real number, got {value!r}") from None

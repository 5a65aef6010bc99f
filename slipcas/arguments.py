"""Checks of numeric arguments: finite numbers, vectors of a given size, and the one check
of the adapted parameters ``p = [k, d]`` (spring N/m, damping N s/m).

Each raises :class:`~slipcas.ArgumentError` (a ``SlipcasError`` and a ``ValueError``)
naming the argument.
"""
from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

from slipcas.errors import ArgumentError

__all__ = ["ArrayLike", "as_vector", "check_parameters", "finite_float"]

#: a vector argument: a sequence of floats or a numpy array (read with :func:`as_vector`)
ArrayLike = Sequence[float] | np.ndarray


def finite_float(name: str, value: Any) -> float:
    """``value`` as a finite float, or ArgumentError naming ``name``."""
    if isinstance(value, (str, bytes)):
        raise ArgumentError(f"{name} must be a real number, got the text {value!r}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ArgumentError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(v):
        raise ArgumentError(f"{name} must be finite, got {v}")
    return v


def check_parameters(k: Any, d: Any, name: str = "p") -> tuple[float, float]:
    """``(k, d)`` as floats, or ArgumentError naming the entry: ``k`` must be a finite
    number > 0 (N/m), ``d`` a finite number >= 0 (N s/m).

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


def _short(value: Any, limit: int = 80) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def as_vector(name: str, value: Any, size: int, labels: Sequence[str]) -> np.ndarray:
    """A finite float vector of the given size, or :class:`~slipcas.ArgumentError`
    (a ``ValueError``) naming the argument.

    Text (``"1.5"``, ``["1", "2"]``), ragged nesting (``[[1.5], [2, 3]]``), objects that are
    not numbers and a wrong number of entries are refused; a nested sequence of the right
    total size (``[[1.5, 2.0]]``) is flattened.
    """
    expected = f"{size} real numbers {list(labels)}"
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting on numpy >= 1.24
        raise ArgumentError(f"{name} must be {expected}, got a ragged sequence {_short(value)}") from None
    if raw.dtype == object:
        raise ArgumentError(f"{name} must be {expected}, got a ragged or non-numeric {_short(value)}")
    if raw.dtype.kind in "USa":
        raise ArgumentError(f"{name} must be {expected}, got text {_short(value)}")
    if raw.dtype.kind not in "biuf":  # complex, dates, ...
        raise ArgumentError(f"{name} must be {expected}, got {raw.dtype.name} values {_short(value)}")
    arr = raw.astype(float).reshape(-1)
    if arr.size != size:
        raise ArgumentError(f"{name} must have {size} entries {list(labels)}, got {arr.size}")
    for lab, v in zip(labels, arr):
        if not math.isfinite(v):
            raise ArgumentError(f"{name}[{lab}] must be finite, got {v}")
    return arr

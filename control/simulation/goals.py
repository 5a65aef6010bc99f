"""Apex goal schedules for :func:`slipcas.control.simulate`.

A schedule is a callable ``(n, t) -> [z*, ydot*]`` (m, m/s) of the stride index ``n``
and the time ``t`` (s) of the apex that starts it. :func:`as_goal_schedule` turns a
constant goal or a per-stride sequence into one; :func:`step_goal` and
:func:`sinusoid_goal` build the thesis' step and sinusoidal references.
"""
from __future__ import annotations

import math
from typing import Callable, Sequence, Union

import numpy as np

__all__ = ["GoalSchedule", "Goals", "as_goal_schedule", "step_goal", "sinusoid_goal"]

#: the goal ``[z*, ydot*]`` (m, m/s) of stride ``n`` that starts at time ``t`` (s)
GoalSchedule = Callable[[int, float], np.ndarray]
#: what ``simulate(goals=)`` takes: one goal, one goal per stride (N, 2), or a schedule
Goals = Union[Sequence[float], Sequence[Sequence[float]], np.ndarray, GoalSchedule]


def _goal(name: str, value) -> np.ndarray:
    g = np.asarray(value, dtype=float).reshape(-1)
    if g.size != 2 or not np.all(np.isfinite(g)) or g[0] <= 0:
        raise ValueError(f"{name} must be a finite apex goal [z* > 0, ydot*] (m, m/s), got {value!r}")
    return g


def as_goal_schedule(goals: Goals) -> GoalSchedule:
    """A schedule from a constant ``[z*, ydot*]``, an ``(N, 2)`` sequence (stride ``n``
    gets row ``min(n, N-1)``) or a callable ``(n, t)`` (returned checked)."""
    if callable(goals):
        def checked(n: int, t: float) -> np.ndarray:
            return _goal(f"goal at stride {n}", goals(n, t))

        return checked
    arr = np.asarray(goals, dtype=float)
    if arr.ndim == 1:
        g = _goal("goals", arr)
        return lambda n, t: g.copy()
    if arr.ndim == 2 and arr.shape[1] == 2 and arr.shape[0] > 0:
        rows = [_goal(f"goals[{i}]", r) for i, r in enumerate(arr)]
        return lambda n, t: rows[min(n, len(rows) - 1)].copy()
    raise ValueError(f"goals must be [z*, ydot*], an (N, 2) array or a callable (n, t), got shape {arr.shape}")


def step_goal(before: Sequence[float], after: Sequence[float], at_stride: int | None = None,
              at_time: float | None = None) -> GoalSchedule:
    """``before`` until stride ``at_stride`` (or the first apex at or after ``at_time`` s),
    then ``after`` (m, m/s)."""
    b, a = _goal("before", before), _goal("after", after)
    if (at_stride is None) == (at_time is None):
        raise ValueError("give exactly one of at_stride, at_time")

    at = at_time if at_time is not None else np.inf  # exactly one of at_stride, at_time is given

    def schedule(n: int, t: float) -> np.ndarray:
        switched = n >= at_stride if at_stride is not None else t >= at
        return (a if switched else b).copy()

    return schedule


def sinusoid_goal(mean: Sequence[float], amplitude: Sequence[float], period: float,
                  phase: Sequence[float] = (0.0, 0.0)) -> GoalSchedule:
    """``mean + amplitude * sin(2 pi t / period + phase)`` per component, ``t`` the apex
    time (s) at which the stride starts; ``period`` in s, ``phase`` in rad."""
    m, a, ph = (np.asarray(v, dtype=float).reshape(2) for v in (mean, amplitude, phase))
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"period must be positive (s), got {period}")

    def schedule(n: int, t: float) -> np.ndarray:
        return m + a * np.sin(2 * math.pi * t / period + ph)

    return schedule

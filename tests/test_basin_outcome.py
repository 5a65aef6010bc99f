"""The basin runs the closed loop through the shared stride (closed_loop_step) and its
outcome words: a plant that raises, or returns an apex that is not finite, marks the cell
as failed (never converged, final error inf); one that lands on the goal converges at once.
The plant here is a stand-in map with a known answer per cell, not the model."""
from __future__ import annotations

import numpy as np

import slipcas
from slipcas.analysis import basin
from slipcas.control import Deadbeat

X_GOAL = np.array([1.5, 2.0])
P_SLIP = np.array([1200.0, 8.0])


class KnownMap:
    """``step`` lands on the goal from z >= 1.5 m; below it a fall (NoLiftoff); at exactly
    z = 1.45 m a NaN apex."""

    def step(self, X, u, p):
        assert np.array_equal(p, P_SLIP)  # the plant runs with the true parameters
        if X[0] == 1.45:
            return np.array([np.nan, 2.0])
        if X[0] < 1.5:
            raise slipcas.NoLiftoff(values={"z": X[0]})
        return X_GOAL.copy()


def test_failed_strides_are_failed_cells(slip):
    db = Deadbeat(slip, map="approx")
    res = basin(db, X_GOAL, P_SLIP, [1.42, 1.45, 1.5, 1.55], [1.9, 2.1], plant=KnownMap(), strides=3,
                progress=False)
    np.testing.assert_array_equal(res.converged, [[False, False], [False, False], [True, True], [True, True]])
    np.testing.assert_array_equal(res.strides_to_converge[:2], -1)
    np.testing.assert_array_equal(res.strides_to_converge[2:], 1)
    assert np.all(np.isinf(res.final_error[:2])) and np.all(res.final_error[2:] == 0.0)

"""The scipy reference stride has a time and a step limit (issue 28, item 12): stiff or
absurd inputs end in :class:`~slipcas.SolverFailed` (status SOLVER_FAILED) naming the limit
and the numbers, never an integration that runs for minutes; bad numbers are a ValueError
naming the argument. (SLIP with k = 1e200 ran past 300 s; the exact map answers at once.)"""
import math

import pytest

import slipcas
from slipcas.errors import Status
from slipcas.maps.reference import reference_stride

SLIP = slipcas.Slip()
X, U, P = [1.5, 2.0], [-0.25, 0.95, 0.97], [1400.0, 9.0]


def test_an_ordinary_stride_is_inside_the_limits():
    r = reference_stride(SLIP, X, U, P)
    assert 0 < r.nfev < 200_000


@pytest.mark.parametrize("k,d", [(1e200, 9.0), (1e300, 9.0), (1400.0, 1e300)])
def test_absurd_inputs_fail_with_a_status(k, d):
    with pytest.raises(slipcas.SolverFailed) as e:
        reference_stride(SLIP, X, U, [k, d])
    assert e.value.status == Status.SOLVER_FAILED
    assert "nfev" in e.value.values and "limit" in str(e.value)


@pytest.mark.parametrize("k", [1e9, 1e15])
def test_stiff_but_finite_strides_agree_with_the_exact_map(k):
    r = reference_stride(SLIP, X, U, [k, 9.0])
    exact = SLIP.step(X, U, [k, 9.0])
    assert abs(r.X_next[0] / exact[0] - 1) < 1e-6


def test_step_limit_is_an_option_and_is_reported():
    with pytest.raises(slipcas.SolverFailed) as e:
        reference_stride(SLIP, X, U, P, max_nfev=50)
    assert e.value.values["max_nfev"] == 50 and "50" in str(e.value)


def test_time_limit_is_an_option_and_is_reported():
    with pytest.raises(slipcas.SolverFailed) as e:
        reference_stride(SLIP, X, U, P, max_seconds=1e-9)
    assert "max_seconds" in e.value.values and "time limit" in str(e.value)


@pytest.mark.parametrize("name,X_,p_,kw", [
    ("k", X, [math.nan, 9.0], {}), ("k", X, [-1.0, 9.0], {}), ("d", X, [1400.0, math.inf], {}),
    ("X", [math.nan, 2.0], P, {}), ("max_nfev", X, P, {"max_nfev": 0}),
    ("max_seconds", X, P, {"max_seconds": -1.0}),
])
def test_bad_numbers_are_value_errors_naming_them(name, X_, p_, kw):
    with pytest.raises(ValueError, match=name):
        reference_stride(SLIP, X_, U, p_, **kw)

"""slipcas.backends.inline.inline_call: same numbers as a call, and the map is not a call node."""
import casadi as ca
import numpy as np
import pytest

import slipcas
from slipcas.backends.inline import inline_call

X0, U0, P0 = [1.5, 2.0], [-0.2, 0.97, 1.0], [1400.0, 9.0]


def _jacobians(f):
    X, u, p = ca.MX.sym("X", 2), ca.MX.sym("u", 3), ca.MX.sym("p", 2)
    called = f(X, u, p)[0]
    inlined = inline_call(f, [X, u, p])[0]
    return (ca.Function("called", [X, u, p], [called, ca.jacobian(called, p)]),
            ca.Function("inlined", [X, u, p], [inlined, ca.jacobian(inlined, p)]))


def test_inlined_map_gives_the_same_values_and_jacobian():
    f = slipcas.Slip().exact_map(steps=4)
    called, inlined = _jacobians(f)
    for a, b in zip(called(X0, U0, P0), inlined(X0, U0, P0)):
        np.testing.assert_allclose(np.asarray(b), np.asarray(a), rtol=1e-13, atol=0)
    # the Jacobian is a real one: against central differences of the map itself
    J = np.asarray(inlined(X0, U0, P0)[1])
    for j, h in enumerate((1e-2, 1e-4)):
        dp = np.zeros(2)
        dp[j] = h
        fd = (np.asarray(f(X0, U0, np.add(P0, dp))[0]) - np.asarray(f(X0, U0, np.subtract(P0, dp))[0])) / (2 * h)
        np.testing.assert_allclose(J[:, j], fd.ravel(), rtol=1e-5)


def test_inlined_graph_holds_no_call_of_the_map():
    f = slipcas.Slip().exact_map(steps=4)
    called, inlined = _jacobians(f)
    names_called = {g.name() for g in called.find_functions(1)}
    names_inlined = {g.name() for g in inlined.find_functions(1)}
    assert f.name() in names_called
    assert f.name() not in names_inlined and not any(f.name() in n for n in names_inlined)


def test_sx_and_numeric_arguments_are_plain_calls():
    f = slipcas.Slip().approx_map()
    X, u, p = ca.SX.sym("X", 2), ca.SX.sym("u", 3), ca.SX.sym("p", 2)
    out = inline_call(f, [X, u, p])
    g = ca.Function("g", [X, u, p], [out[0]])
    np.testing.assert_allclose(np.asarray(g(X0, U0, P0)), np.asarray(f(X0, U0, P0)[0]), rtol=1e-15)
    num = inline_call(f, [ca.DM(X0), ca.DM(U0), ca.DM(P0)])
    np.testing.assert_allclose(np.asarray(num[0]), np.asarray(f(X0, U0, P0)[0]), rtol=1e-15)


def test_wrong_number_of_arguments_raises():
    f = slipcas.Slip().approx_map()
    with pytest.raises(ValueError, match="takes 3 inputs, got 2"):
        inline_call(f, [ca.MX.sym("X", 2), ca.MX.sym("u", 3)])

"""AD Jacobians of the exact map against central differences of the scipy reference."""
import casadi as ca
import numpy as np
import pytest

import slipcas
from slipcas.maps.reference import reference_stride

CASES = [
    (slipcas.Slip(), [1.5, 2.0], [-0.22, 0.97, 1.0], [1500.0, 8.0]),
    (slipcas.Slip(), [1.4, 1.6], [-0.15, 1.0, 0.97], [1100.0, 4.0]),
    (slipcas.TdSlip(), [0.3, 1.5], [-0.3, 3.0, 0.05], [5000.0, 8.0]),
    (slipcas.TdSlip(), [0.28, 1.3], [-0.25, 5.0, 0.2], [4500.0, 12.0]),
]


def fd(model, X, u, p, which, rel=1e-5):
    args = {"X": np.array(X, float), "u": np.array(u, float), "p": np.array(p, float)}
    base = args[which]
    J = np.zeros((2, base.size))
    for j in range(base.size):
        h = rel * max(abs(base[j]), 1e-2)
        plus, minus = dict(args), dict(args)
        plus[which] = base.copy()
        plus[which][j] += h
        minus[which] = base.copy()
        minus[which][j] -= h
        J[:, j] = (reference_stride(model, **plus).X_next - reference_stride(model, **minus).X_next) / (2 * h)
    return J


@pytest.mark.parametrize("case", CASES, ids=["slip-inject", "slip-remove", "tdslip-ramp-inside", "tdslip-ramp-after"])
@pytest.mark.parametrize("which", ["p", "X", "u"])
def test_ad_jacobian_matches_reference_finite_differences(case, which):
    model, X, u, p = case
    f = model.exact_map()
    Xs, us, ps = ca.MX.sym("X", 2), ca.MX.sym("u", 3), ca.MX.sym("p", 2)
    wrt = {"X": Xs, "u": us, "p": ps}[which]
    J = ca.Function("J", [Xs, us, ps], [ca.jacobian(f(Xs, us, ps)[0], wrt)])
    J_ad = np.asarray(J(X, u, p))
    J_fd = fd(model, X, u, p, which)
    assert np.linalg.norm(J_ad - J_fd) <= 1e-6 * np.linalg.norm(J_fd)

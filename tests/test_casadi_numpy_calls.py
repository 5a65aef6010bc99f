"""No CasADi "a numpy function was called on a casadi value" FutureWarning from the
package's own code (issue 28, item 14). tests/conftest.py makes that warning an error for
calls made from the package's source folders, so every test of the suite checks it; this
file checks the guard itself: it fails a call from a package module and lets a test's own
call through with the warning."""
import os
import warnings

import casadi as ca
import numpy as np
import pytest
from conftest import PACKAGE_DIRS, casadi_numpy_calls_fail_in_the_package

pytestmark = pytest.mark.skipif(not casadi_numpy_calls_fail_in_the_package(),
                                reason="this casadi has no numpy-call FutureWarning")


def test_a_call_from_a_package_module_is_an_error():
    code = compile("np.sin(ca.SX.sym('x'))", os.path.join(PACKAGE_DIRS[0], "_probe.py"), "exec")
    with pytest.raises(FutureWarning, match="in the package"):
        exec(code, {"np": np, "ca": ca})


def test_a_call_from_a_test_only_warns():
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        np.sin(ca.SX.sym("x"))
    assert any(issubclass(w.category, FutureWarning) for w in rec)

"""The warm-started C deadbeat (``deadbeat_warm`` export): compiled and loaded
back through ctypes, it equals the Python solve warm and cold, falls back to the seed for
a NaN or nonsense previous control, and its ``v`` output feeds the next call; the
3-input ``deadbeat`` is unchanged, and example_main calls ``deadbeat_warm``."""
from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

import slipcas
from slipcas.codegen import DEFAULT_FUNCTIONS, generate
from slipcas.codegen.native import build_native
from slipcas.control.deadbeat.solver import Deadbeat
from slipcas.models.sampling import random_goal_cases

pytestmark = pytest.mark.skipif(shutil.which("gcc") is None, reason="needs gcc")


@pytest.mark.parametrize("model", [pytest.param(slipcas.Slip(), marks=pytest.mark.slow), slipcas.TdSlip()],
                         ids=lambda m: m.name)
def test_deadbeat_warm_export_equals_python(model, tmp_path):
    assert "deadbeat_warm" not in DEFAULT_FUNCTIONS  # the default export is unchanged
    gen = generate(model, tmp_path, functions=("deadbeat", "deadbeat_warm"))
    native, _ = build_native(gen)
    db = Deadbeat(model, map="approx", map_options=dict(model.default_approx_options))
    n = db.n
    for X, G, p in random_goal_cases(model, 4, seed=11, rel=0.03):
        ref = db.solve(X, G, p)
        (u_old,), s_old = native.call("deadbeat", X, G, p)  # the 3-input call, as before
        assert s_old == 0
        np.testing.assert_allclose(u_old, ref.u, atol=1e-12)
        (u, v), s = native.call("deadbeat_warm", X, G, p, np.full(n, np.nan))  # first stride: the seed
        assert s == 0
        np.testing.assert_allclose(u, ref.u, atol=1e-12)
        np.testing.assert_allclose(v, ref.command, atol=1e-12)
        # the next stride, warm-started from v: the Python warm solve, to the deadbeat's tolerance
        X2, p2 = X * (1 + 2e-3), p * (1 + 1e-3)
        warm = db.solve(X2, G, p2, previous=v)
        assert warm.warm
        (u2, v2), s2 = native.call("deadbeat_warm", X2, G, p2, v)
        assert s2 == 0
        np.testing.assert_allclose(u2, warm.u, atol=1e-12)
        # a nonsense previous control: the seeded solve
        (u3, _), s3 = native.call("deadbeat_warm", X, G, p, np.asarray(v) * 40)
        assert s3 == 0
        np.testing.assert_allclose(u3, ref.u, atol=1e-12)
    # a failing goal: the fallback control and v = NaN, so the next call starts from the seed
    (u, v), s = native.call("deadbeat_warm", X, [10 * X[0], X[1]], p, np.full(n, np.nan))
    assert s != 0 and np.all(np.isfinite(u)) and np.all(np.isnan(v))
    r = subprocess.run(["make", "-C", str(gen.out_dir), "example_main"], capture_output=True, text=True)
    assert r.returncode == 0 and "warning" not in r.stderr, r.stderr
    run = subprocess.run([str(gen.out_dir / "example_main")], capture_output=True, text=True, check=True)
    assert "deadbeat_warm_status 0" in run.stdout and "deadbeat_warm.v " in run.stdout

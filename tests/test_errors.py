"""Errors (issue 12, point 9): one base class ``slipcas.SlipcasError`` under every error
class of the package, built-in bases kept; text and ragged arguments name the argument;
the hop model refuses rho0 < 0 and an infinite leg mass; the adaptive controller refuses
a start estimate outside its bounds instead of clipping it."""
from __future__ import annotations

import importlib
import inspect
import pkgutil

import numpy as np
import pytest

import slipcas

U_SLIP = [-0.2, 0.97, 1.0]
P_SLIP = [1400.0, 9.0]


def _package_error_classes():
    """Every exception class defined in a module of the package (any depth)."""
    import slipcas.control
    import slipcas.identification

    found = {}
    # slipcas.control and slipcas.identification live in their own folders
    # (package-dir), so walk each package's own path
    for pkg in (slipcas, slipcas.control, slipcas.identification):
        for info in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + "."):
            if info.name.startswith("slipcas.__main__"):
                continue
            mod = importlib.import_module(info.name)
            for _, obj in inspect.getmembers(mod, inspect.isclass):
                if issubclass(obj, BaseException) and obj.__module__ == mod.__name__:
                    found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return found


def test_every_error_of_the_package_is_a_slipcas_error():
    classes = _package_error_classes()
    assert len(classes) >= 14, sorted(classes)  # StepError and its 10, InfeasibleGoal, HopLogError, ...
    outside = [name for name, cls in classes.items() if not issubclass(cls, slipcas.SlipcasError)]
    assert not outside, f"not under slipcas.SlipcasError: {outside}"


def test_built_in_bases_are_kept():
    from slipcas.control import InfeasibleGoal
    from slipcas.identification.log_io import HopLogError

    assert issubclass(slipcas.StepError, RuntimeError)
    assert issubclass(slipcas.NoLiftoff, slipcas.StepError)
    assert issubclass(InfeasibleGoal, ValueError)
    assert issubclass(HopLogError, ValueError)
    assert issubclass(slipcas.ArgumentError, ValueError)
    assert issubclass(slipcas.UnsafeCacheError, PermissionError)
    assert issubclass(slipcas.CompileError, RuntimeError)
    assert "SlipcasError" in slipcas.__all__


def test_a_failed_stride_is_caught_as_slipcas_error(slip):
    with pytest.raises(slipcas.SlipcasError) as info:
        slip.step([0.9, 2.0], U_SLIP, P_SLIP)  # apex below the touchdown height
    assert isinstance(info.value, slipcas.ApexBelowTouchdown)


@pytest.mark.parametrize("arg", ["X", "u", "p"])
@pytest.mark.parametrize("bad", [
    pytest.param(lambda n: ["a"] * n, id="list-of-strings"),
    pytest.param(lambda n: ["1.5"] * n, id="numeric-strings"),
    pytest.param(lambda n: [[1.0], [2.0, 3.0]] + [0.0] * (n - 2), id="ragged"),
    pytest.param(lambda n: [[1.0, 2.0], 3.0] + [0.0] * (n - 2), id="ragged-mixed"),
    pytest.param(lambda n: "1" * n, id="string"),
])
def test_text_and_ragged_arguments_name_the_argument(slip, arg, bad):
    args = {"X": [1.5, 2.0], "u": U_SLIP, "p": P_SLIP}
    args[arg] = bad(len(args[arg]))
    with pytest.raises(ValueError, match=rf"^{arg} must") as info:
        slip.step(**args)
    assert isinstance(info.value, slipcas.SlipcasError)


def test_controller_start_estimate_as_text_names_p0(slip):
    from slipcas.control import AdaptiveController

    with pytest.raises(ValueError, match=r"^p0 must"):
        AdaptiveController(slip, ["1400", "9"], compiled=False)


@pytest.mark.parametrize("kw, name", [
    ({"rho0": -0.225}, "rho0"),
    ({"rho0": 0.0}, "rho0"),
    ({"m_leg": float("inf")}, "m_leg"),
    ({"m_leg": float("nan")}, "m_leg"),
    ({"m_leg": -0.1}, "m_leg"),
    ({"g": float("inf")}, "g"),
])
def test_hop_model_refuses_bad_constants(kw, name):
    """At a196c83 ``rho0 = -0.225`` returned valid = True and a bottom below the ground,
    ``m_leg = inf`` valid = True with h_next = rho0."""
    from slipcas.identification import hop_model

    args = dict(h=0.33, k=2350.0, d=6.09, m=2.58, rho0=0.225, m_leg=0.3, g=9.81)
    args.update(kw)
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        hop_model.stride(**args)
    c = [args["rho0"], args["m_leg"], args["g"]]
    with pytest.raises(ValueError, match=rf"^{name}\b"):
        hop_model.sample_stride(np.linspace(0, 0.2, 5), 0.33, [2350.0, 6.09, 2.58], c)


def test_hop_stride_function_flags_bad_constants_invalid():
    """The CasADi Function (used by the fit and the C export) says valid = 0 for the same
    constants, so generated C cannot return a plausible number for them."""
    from slipcas.identification import hop_model

    f = hop_model.stride_function()
    theta = [2350.0, 6.09, 2.58]
    assert float(f(0.33, theta, [0.225, 0.3, 9.81])[2]) == 1.0
    assert float(f(0.33, theta, [-0.225, 0.3, 9.81])[2]) == 0.0
    assert float(f(0.33, theta, [0.225, float("inf"), 9.81])[2]) == 0.0


@pytest.mark.parametrize("p0, bounds, label", [
    ([1400.0, 9.0], ((1500.0, 2000.0), (3.0, 15.0)), "k"),
    ([2500.0, 9.0], ((800.0, 2000.0), (3.0, 15.0)), "k"),
    ([1400.0, 1.0], ((800.0, 2000.0), (3.0, 15.0)), "d"),
    ([1400.0, 20.0], ((800.0, 2000.0), (3.0, 15.0)), "d"),
])
def test_adaptive_controller_refuses_start_estimate_outside_bounds(slip, p0, bounds, label):
    """At a196c83 the start estimate was clipped silently onto the bound."""
    from slipcas.control import AdaptiveController

    with pytest.raises(ValueError, match=rf"p0\[{label}\].*bounds\[{label}\]") as info:
        AdaptiveController(slip, p0, bounds=bounds, compiled=False)
    assert isinstance(info.value, slipcas.SlipcasError)
    ctl = AdaptiveController(slip, [1500.0, 3.0], bounds=((1500.0, 2000.0), (3.0, 15.0)), compiled=False)
    np.testing.assert_array_equal(ctl.p, [1500.0, 3.0])  # on the bound is inside

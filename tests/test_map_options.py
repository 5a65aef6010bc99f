"""Map options as frozen dataclasses (validation, cache keys), the one parameter check and
the one build-once cache of the models and maps."""
from __future__ import annotations

import copy
import math
import pickle
import threading

import pytest

import slipcas
from slipcas.arguments import check_parameters
from slipcas.errors import ArgumentError, SlipcasError
from slipcas.maps.approx.common import DEFAULTS, ApproxMapOptions
from slipcas.maps.cache import BuildCache
from slipcas.maps.exact import DEFAULT_STEPS, ExactMapOptions
from slipcas.maps.reference import reference_stride


def test_exact_options_write_every_default_and_are_equal_keys():
    a, b = ExactMapOptions(), ExactMapOptions(steps=float(DEFAULT_STEPS), looped=0, precision=None)
    assert a == b and hash(a) == hash(b)
    assert (a.steps, a.looped, a.precision, a.energy) == (DEFAULT_STEPS, False, "double", True)
    assert type(b.steps) is int and type(b.looped) is bool
    assert ExactMapOptions(precision="single").as_dict() == {"steps": DEFAULT_STEPS, "looped": False,
                                                            "precision": "single"}
    with pytest.raises(AttributeError):
        a.steps = 4


@pytest.mark.parametrize("kw, word", [
    (dict(steps=0), "steps"), (dict(steps=2.5), "steps"), (dict(steps=True), "steps"), (dict(steps="8"), "steps"),
    (dict(looped="yes"), "looped"), (dict(precision="half"), "precision"), (dict(energy=1), "energy"),
])
def test_bad_exact_options_raise_an_argument_error_naming_them(kw, word):
    with pytest.raises(ArgumentError, match=word) as info:
        ExactMapOptions(**kw)
    assert isinstance(info.value, ValueError) and isinstance(info.value, SlipcasError)


def test_exact_options_from_a_dict_refuse_unknown_names():
    with pytest.raises(ArgumentError, match=r"unknown option\(s\) \['stepz'\]"):
        ExactMapOptions.from_options({"stepz": 3})
    assert ExactMapOptions.from_options({"steps": 4}) == ExactMapOptions(steps=4)


def test_approx_options_direct_construction_takes_the_family_defaults():
    for family, defaults in DEFAULTS.items():
        opts = ApproxMapOptions(family)
        assert opts.as_dict() == defaults
    assert ApproxMapOptions("slip").torque_average is None
    with pytest.raises(ArgumentError, match="torque_average"):
        ApproxMapOptions("slip", torque_average="ramp")
    with pytest.raises(ArgumentError, match="no approximate map"):
        ApproxMapOptions("monoped")
    with pytest.raises(ArgumentError, match="gamma"):
        ApproxMapOptions("tdslip", gamma=-1.0)


def test_a_variant_and_its_options_written_out_are_one_key():
    slip = slipcas.Slip()
    best = ApproxMapOptions.from_options(slip, {"variant": "best"})
    spelled = ApproxMapOptions.from_options(
        slip, {"gravity_correction": True, "liftoff_momentum": "end", "liftoff_newton": 2.0})
    assert best == spelled and hash(best) == hash(spelled)
    # TD-SLIP's own default map is the ``end`` variant
    td = slipcas.TdSlip()
    assert ApproxMapOptions.from_options(td, {}) == ApproxMapOptions.from_options(td, {"variant": "end"})
    assert ApproxMapOptions.from_options(td, {}) != ApproxMapOptions("tdslip")


def test_equal_options_give_one_cached_map():
    slip = slipcas.Slip()
    # ReturnMap objects are built lazily: the keys are checked without building a map
    assert slip.map("exact", steps=DEFAULT_STEPS, precision="double") is slip.map("exact")
    assert slip.map("exact", looped=True) is not slip.map("exact")
    assert slip.approx_map(variant="thesis") is slip.approx_map(gamma=2)
    assert slip.map("approx", variant="thesis") is slip.map("approx")


@pytest.mark.parametrize("k, d, entry", [
    (0.0, 1.0, r"p\[k\]"), (-5.0, 1.0, r"p\[k\]"), (math.nan, 1.0, r"p\[k\]"), (math.inf, 1.0, r"p\[k\]"),
    ("1e3", 1.0, r"p\[k\]"), (None, 1.0, r"p\[k\]"),
    (1e3, -1e-9, r"p\[d\]"), (1e3, math.nan, r"p\[d\]"), (1e3, -math.inf, r"p\[d\]"), (1e3, [1.0], r"p\[d\]"),
])
def test_check_parameters_raises_one_error_type_naming_the_entry(k, d, entry):
    with pytest.raises(ArgumentError, match=entry) as info:
        check_parameters(k, d)
    assert isinstance(info.value, ValueError) and isinstance(info.value, SlipcasError)


def test_check_parameters_returns_floats_and_accepts_zero_damping():
    assert check_parameters(1400, 0) == (1400.0, 0.0)
    assert check_parameters(1400.0, 9.0, name="p_true") == (1400.0, 9.0)
    with pytest.raises(ArgumentError, match=r"p_true\[k\]"):
        check_parameters(0, 9.0, name="p_true")


@pytest.mark.parametrize("p", [[0.0, 9.0], [1400.0, -1.0], [math.nan, 9.0]])
def test_the_model_and_the_reference_refuse_bad_parameters_alike(p):
    slip = slipcas.Slip()
    X, u = [1.5, 2.0], [-0.2, 0.97, 1.0]
    entry = "p[k]" if not p[0] > 0 else "p[d]"
    for call in (lambda: slip.step(X, u, p), lambda: reference_stride(slip, X, u, p)):
        with pytest.raises(ArgumentError) as info:
            call()
        assert entry in str(info.value)


def test_build_cache_builds_once_across_threads_and_is_reentrant():
    cache, calls, barrier = BuildCache(), [], threading.Barrier(4)

    def build():
        calls.append(1)
        return cache.get("inner", lambda: object())  # a builder may read the cache

    results = []

    def worker():
        barrier.wait()
        results.append(cache.get("outer", build))

    threads = [threading.Thread(target=worker) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(calls) == 1 and len({id(r) for r in results}) == 1
    assert "outer" in cache and len(cache) == 2
    assert len(pickle.loads(pickle.dumps(cache))) == 0


def test_a_model_copy_or_pickle_starts_with_its_own_empty_cache():
    slip = slipcas.Slip()
    slip.cached_function(("probe",), lambda: object())
    for other in (copy.copy(slip), copy.deepcopy(slip), pickle.loads(pickle.dumps(slip))):
        assert ("probe",) not in other._maps and ("probe",) in slip._maps
        assert other._maps is not slip._maps
    assert ("probe",) not in slipcas.Slip()._maps  # no module-level cache: a new model starts empty

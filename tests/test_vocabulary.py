"""One vocabulary (slipcas.vocabulary): the new spellings give the same numbers as the old
ones, the old ones warn once with the new name, bad values raise naming the argument."""
from __future__ import annotations

import numpy as np
import pytest

import slipcas
from slipcas.control import AdaptiveController, Deadbeat, build_table
from slipcas.control.adaptive.update_law import update_function
from slipcas.control.simulation.plants import plant_from_model
from slipcas.maps.outputs import MAP_OUTPUTS, StrideResult
from slipcas.vocabulary import check_compiled, check_kind

X, U, P = [1.5, 2.0], [-0.3, 1.0, 1.0], [1200.0, 8.0]


@pytest.fixture(scope="module")
def slip():
    return slipcas.Slip()


def test_evaluate_returns_a_stride_result_by_name(slip):
    r = slip.evaluate(X, U, P)
    assert isinstance(r, StrideResult)
    assert set(r.as_dict()) == set(MAP_OUTPUTS)
    out = slip.exact_map()(X=X, u=U, p=P)  # the Function's own outputs, by name
    np.testing.assert_array_equal(r.X_next, np.asarray(out["X_next"]).ravel())
    assert r.t_lo == float(out["t_lo"]) and r.valid and r.status == slipcas.Status.OK
    np.testing.assert_array_equal(slip.step(X, U, P), r.X_next)


def test_old_evaluate_spellings_warn_and_agree(slip):
    new = slip.evaluate(X, U, P, kind="approx")
    with pytest.warns(DeprecationWarning, match="kind='approx'"):
        old = slip.evaluate(X, U, P, approx=True)
    np.testing.assert_array_equal(old.X_next, new.X_next)
    with pytest.warns(DeprecationWarning, match=r"result\.t_lo"):
        assert new["t_lo"] == new.t_lo
    # model.step(approx=True) is the conventions' spelling: no warning
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", DeprecationWarning)
        np.testing.assert_array_equal(slip.step(X, U, P, approx=True), new.X_next)
        np.testing.assert_array_equal(slip.step(X, U, P, kind="approx"), new.X_next)


@pytest.mark.parametrize("bad", ["ESM", None, 1, "reference"])
def test_bad_kind_names_the_argument(slip, bad):
    with pytest.raises(slipcas.ArgumentError, match=r"kind must be 'exact' or 'approx'"):
        slip.evaluate(X, U, P, kind=bad)
    with pytest.raises(ValueError, match=r"map must be 'exact' or 'approx'"):
        Deadbeat(slip, map=bad)


@pytest.mark.parametrize("bad", ["yes", 1, 0, None, "AUTO"])
def test_compiled_is_true_false_or_auto(bad):
    with pytest.raises(slipcas.ArgumentError, match="compiled must be True, False or 'auto'"):
        check_compiled(bad)
    assert check_kind("exact") == "exact"


def test_deadbeat_options_keyword_and_old_kwargs_agree(slip):
    Xg = [1.55, 2.1]
    new = Deadbeat(slip, map="approx", map_options={"variant": "thesis"})
    with pytest.warns(DeprecationWarning, match="use map_options="):
        old = Deadbeat(slip, map="approx", variant="thesis")
    assert new.map_options == old.map_options == {"variant": "thesis"}
    np.testing.assert_array_equal(new(X, Xg, P), old(X, Xg, P))


def test_deadbeat_compiled_auto_on_the_vm_when_compiling_is_off(slip, monkeypatch):
    monkeypatch.setenv("SLIPCAS_NO_COMPILE", "1")
    db = Deadbeat(slip, map="approx", compiled="auto")
    u = db(X, [1.55, 2.1], P)
    assert db.compiled is False and db._native is None
    np.testing.assert_allclose(slip.step(X, u, P, approx=True), [1.55, 2.1], rtol=1e-9)


def test_build_table_old_kwargs_warn(slip):
    box = dict(z=(1.5, 1.5, 1), ydot=(2.0, 2.0, 1), z_goal=(1.55, 1.55, 1), ydot_goal=(2.1, 2.1, 1), p=P,
               map="approx", progress=False)
    new = build_table(slip, map_options={"variant": "thesis"}, **box)
    with pytest.warns(DeprecationWarning, match="use map_options="):
        old = build_table(slip, variant="thesis", **box)
    np.testing.assert_array_equal(new.u, old.u)


def test_plant_kind_and_old_method_agree(slip):
    new = plant_from_model(slip, P, kind="exact")
    with pytest.warns(DeprecationWarning, match="use kind="):
        old = plant_from_model(slip, P, method="exact")
    np.testing.assert_array_equal(new(X, U), old(X, U))
    assert old.kind == "exact"
    with pytest.raises(slipcas.ArgumentError, match="kind must be 'exact' or 'reference'"):
        plant_from_model(slip, P, kind="approximate")


def test_controller_approx_options_and_old_map_options_agree(slip):
    new = AdaptiveController(slip, [1300.0, 9.0], approx_options={"variant": "thesis"}, compiled=False)
    with pytest.warns(DeprecationWarning, match="use approx_options="):
        old = AdaptiveController(slip, [1300.0, 9.0], map_options={"variant": "thesis"}, compiled=False)
    assert new.approx_options == old.approx_options == {"variant": "thesis"}
    Xn = slip.step(X, U, P)
    a, b = new.observe(X, U, Xn), old.observe(X, U, Xn)
    np.testing.assert_array_equal(a.p_after, b.p_after)
    with pytest.warns(DeprecationWarning):
        assert old.map_options == {"variant": "thesis"}


def test_update_function_old_map_options_warn(slip):
    new = update_function(slip, approx_options={"variant": "thesis"})
    with pytest.warns(DeprecationWarning, match="use approx_options="):
        old = update_function(slip, map_options={"variant": "thesis"})
    assert new is old  # the same cached Function


def test_codegen_old_map_options_warn(slip):
    from slipcas.codegen import build_exports

    with pytest.warns(DeprecationWarning, match="use approx_options="):
        old = build_exports(slip, functions=["approx_map"], map_options={"variant": "thesis"})
    new = build_exports(slip, functions=["approx_map"], approx_options={"variant": "thesis"})
    assert old[0].function.name() == new[0].function.name()
    assert str(old[0].function) == str(new[0].function)


def test_study_takes_a_model_instance_or_a_name(tmp_path):
    from slipcas.control.studies.montecarlo import _model_spec

    assert _model_spec("slip") == ("slip", ())
    assert _model_spec(slipcas.TdSlip(m=4.5)) == ("tdslip", (("g", 9.81), ("m", 4.5), ("rho0", 0.225)))
    with pytest.raises(slipcas.ArgumentError, match="model must be 'slip' or 'tdslip', got 'hopper3000'"):
        _model_spec("hopper3000")
    with pytest.raises(slipcas.ArgumentError, match="HopperModel or a registered model name"):
        _model_spec(42)

    class Unregistered(slipcas.Slip):
        name = "unregistered_slip"

    with pytest.raises(slipcas.ArgumentError, match="register its class"):
        _model_spec(Unregistered())


def test_deprecations_name_the_release_that_removes_them(slip):
    """Every DeprecationWarning the package raises names the release that removes the old
    spelling: they all go through ``warn_deprecated`` (or, for module paths, the finder)."""
    import ast
    from pathlib import Path

    from slipcas._version import REMOVED_IN

    root = Path(__file__).resolve().parents[1]
    bad = []
    for folder in ("slipcas", "control", "identification"):
        for path in sorted((root / folder).rglob("*.py")):
            text = path.read_text()
            for node in ast.walk(ast.parse(text)):
                if (isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "warn"
                        and any(isinstance(a, ast.Name) and a.id == "DeprecationWarning"
                                for a in [*node.args, *(k.value for k in node.keywords)])):
                    src = ast.get_source_segment(text, node) or ""
                    if "REMOVED_IN" not in src:
                        bad.append(f"{path.relative_to(root)}:{node.lineno}")
    assert bad == []
    with pytest.warns(DeprecationWarning, match=f"removed in slipcas {REMOVED_IN}"):
        slip.evaluate(X, U, P, approx=True)

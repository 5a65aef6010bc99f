"""Options, variants, caching and the ``slipcas accuracy`` command."""
from __future__ import annotations

import numpy as np
import pytest

import slipcas
from slipcas.maps.approx.common import DEFAULTS, VARIANTS, normalize_options


@pytest.mark.parametrize("cls", [slipcas.Slip, slipcas.TdSlip])
def test_no_options_is_the_models_default_map_and_thesis_is_named(cls):
    """One default map per model: no options mean the model's default_approx_options
    (SLIP: the thesis' map; TD-SLIP: the 'end' variant), what the deadbeat, the controller,
    the tables and the C export use; variant='thesis' is the thesis' map."""
    model = cls()
    assert VARIANTS[model.name]["thesis"][0] == {}
    assert normalize_options(model, {"variant": "thesis"}) == DEFAULTS[model.name]
    assert normalize_options(model, {}) == normalize_options(model, dict(model.default_approx_options))
    assert model.approx_map() is model.approx_map(**model.default_approx_options)  # cached, same key
    if model.default_approx_options:  # TD-SLIP: the default is not the thesis' map
        assert normalize_options(model, {})["liftoff_momentum"] == "end"
        assert model.approx_map() is not model.approx_map(variant="thesis")
    # an explicit option over the default map keeps the rest of the default
    assert normalize_options(model, {"gamma": 3.0}) == {**normalize_options(model, {}), "gamma": 3.0}


@pytest.mark.parametrize(
    "opts, word",
    [
        ({"gama": 2.0}, "gama"),
        ({"gamma": -1.0}, "gamma"),
        ({"gamma": "x"}, "gamma"),
        ({"iterations": 1.5}, "iterations"),
        ({"iterations": -1}, "iterations"),
        ({"liftoff_newton": 99}, "liftoff_newton"),
        ({"liftoff_momentum": "start"}, "liftoff_momentum"),
        ({"gravity_correction": "yes"}, "gravity_correction"),
        ({"variant": "nope"}, "variant"),
        ({"torque_average": "ramp"}, "torque_average"),  # TD-SLIP only
    ],
)
def test_bad_options_name_the_option(opts, word):
    with pytest.raises(ValueError, match=word):
        slipcas.Slip().approx_map(**opts)


@pytest.mark.slow  # kept out of the fast suite's 3 minutes; python -m pytest -m slow runs it
def test_every_variant_builds_and_is_valid_on_a_typical_stride():
    for model, X, u, p in [
        (slipcas.Slip(), [1.5, 2.0], [-0.15, 0.95, 1.0], [1400.0, 9.0]),
        (slipcas.TdSlip(), [0.3, 1.5], [-0.3, 3.0, 0.09], [4800.0, 9.0]),
    ]:
        e = model.step(X, u, p)
        for v in VARIANTS[model.name]:
            a = model.evaluate(X, u, p, kind="approx", variant=v).X_next
            assert np.all(np.abs(a - e) / e < 0.15), v


def test_accuracy_command_small_run(tmp_path, capsys):
    from slipcas.cli import main

    out = tmp_path / "acc.png"
    assert main(["accuracy", "--model", "tdslip", "--samples", "40", "--quiet",
                 "--variant", "thesis", "--variant", "end", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "thesis" in text and "end" in text and "ydot" in text
    assert out.stat().st_size > 10_000


def test_accuracy_help_states_units(capsys):
    from slipcas.cli import main

    with pytest.raises(SystemExit):
        main(["accuracy", "--help"])
    text = capsys.readouterr().out
    for unit in ("N/m", "N s/m", "m/s", "rad"):
        assert unit in text

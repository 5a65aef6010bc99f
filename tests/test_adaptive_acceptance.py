"""Issue 5's headline numbers: 20 % initial error in k and d (fig3.3 / fig3.10 setup),
3 non-adaptive strides, then 15 adapted strides, against plants that are *not* the
predictor's own discretisation (scipy DOP853 in Cartesian coordinates; the exact map at
16 steps instead of 8)."""
from __future__ import annotations

import numpy as np
import pytest

import slipcas
from slipcas.control import AdaptiveController, simulate
from slipcas.control.simulation.plants import plant_from_model

CASES = {
    "slip": (slipcas.Slip, np.array([1200.0, 8.0]), np.array([1.5, 2.0])),
    "tdslip": (slipcas.TdSlip, np.array([4800.0, 9.0]), np.array([0.30, 1.5])),
}
NONADAPTIVE, ADAPTED = 3, 15
LIMIT = 0.01  # percent
#: which of SSE_a, SSE_k, SSE_d each configuration must bring below LIMIT
MUST = {"aas": ("sse_a",), "esm": ("sse_k", "sse_d"), "exact": ("sse_a", "sse_k", "sse_d")}


def run(model_name: str, config: str, method: str, steps=None):
    cls, p_true, goal = CASES[model_name]
    model = cls()
    ctl = AdaptiveController.from_config(config, model, 1.2 * p_true)
    plant = plant_from_model(model, p_true, kind=method, steps=steps)
    return simulate(ctl, plant, goal, goal, NONADAPTIVE + ADAPTED, adapt_from=NONADAPTIVE)


@pytest.mark.parametrize("model_name", list(CASES))
def test_headline_errors_against_scipy_plant(model_name, capsys):
    results = {c: run(model_name, c, "reference") for c in ("nonadaptive", "aas", "esm", "exact")}
    with capsys.disabled():
        print(f"\n{model_name} (scipy plant), after {ADAPTED} adapted strides, errors in %:")
        for c, r in results.items():
            s = r.sse()
            print(f"  {c:12s} SSE_a={s['sse_a']:.2e} SSE_k={s['sse_k']:.2e} SSE_d={s['sse_d']:.2e}")
    for r in results.values():
        assert r.ok, r.message
        assert r.n_strides == NONADAPTIVE + ADAPTED
    for config, keys in MUST.items():
        s = results[config].sse()
        for key in keys:
            assert s[key] <= LIMIT, (config, key, s)
    non = results["nonadaptive"].sse()
    # the non-adaptive controller keeps its 20 % estimate and a visible tracking error
    assert non["sse_k"] == pytest.approx(20.0) and non["sse_d"] == pytest.approx(20.0)
    assert non["sse_a"] > 100 * LIMIT
    # the thesis' trade-off: AAS tracks but does not identify, ESM identifies but does not track
    assert results["aas"].sse()["sse_k"] > 1.0
    assert results["esm"].sse()["sse_a"] > 10 * LIMIT


@pytest.mark.slow  # kept out of the fast suite's 3 minutes; python -m pytest -m slow runs it
@pytest.mark.parametrize("model_name", list(CASES))
def test_exact_config_against_finer_exact_map(model_name):
    r = run(model_name, "exact", "exact", steps=16)
    s = r.sse()
    assert r.ok and max(s.values()) <= LIMIT, s

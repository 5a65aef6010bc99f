"""Every result's ``.plot()`` takes the same targets (issue 28, item 7): None (a new
figure), a file path (written, returned) or matplotlib axes (drawn into, returned);
``DeadbeatTable.model`` is an attribute; reprs are short (sizes, not every array)."""
from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import slipcas  # noqa: E402
from slipcas import analysis  # noqa: E402

P = [1400.0, 9.0]
X_GOAL = np.array([1.5, 2.0])
U_PERIODIC = [-0.05161723386, 0.9303484624, 1.0]  # makes X_GOAL periodic for P (tests/test_analysis.py)


@pytest.fixture(scope="module")
def results():
    from slipcas.control import build_table

    model = slipcas.Slip()
    rmap = model.map("exact")
    fp = analysis.find_fixed_point(rmap, U_PERIODIC, P, X0=X_GOAL)
    fl = analysis.floquet(rmap, fp.X, U_PERIODIC, P)
    cont = analysis.continuation(rmap, U_PERIODIC, P, "k", [1400.0, 1420.0], X0=X_GOAL, progress=False)
    E = model.m * (X_GOAL[1] ** 2 / 2 + model.g * X_GOAL[0])
    via = analysis.viability(model, np.linspace(1.2, 1.8, 3), np.linspace(-0.4, -0.1, 3), [1400.0, 0.0], E,
                             compiled=False, progress=False)
    table = build_table(model, (1.45, 1.55, 2), (1.9, 2.1, 2), (1.5, 1.5, 1), (2.0, 2.0, 1),
                        p=(1400.0, 9.0), map="approx", progress=False)
    return {"fixed point": (fp, 1), "floquet": (fl, 1), "continuation": (cont, 3), "viability": (via, 1),
            "table": (table, 3)}


NAMES = ["fixed point", "floquet", "continuation", "viability", "table"]


@pytest.mark.parametrize("name", NAMES)
def test_path_target_is_written_and_returned(results, name, tmp_path):
    res, _ = results[name]
    out = res.plot(tmp_path / "f.png")
    assert out == str(tmp_path / "f.png") and (tmp_path / "f.png").stat().st_size > 1000
    assert plt.get_fignums() == []  # no pyplot figure left open


@pytest.mark.parametrize("name", NAMES)
def test_axes_target_is_drawn_into(results, name):
    res, panels = results[name]
    fig, ax = plt.subplots()
    got = res.plot(ax)
    axes = [got] if panels == 1 else got
    assert len(axes) == panels and all(a.figure is fig for a in axes)
    assert all(a.has_data() or a.images or a.collections for a in axes)
    plt.close(fig)


@pytest.mark.parametrize("name", NAMES)
def test_no_target_gives_a_new_figure(results, name):
    res, _ = results[name]
    fig = res.plot()
    assert isinstance(fig, matplotlib.figure.Figure)
    plt.close(fig)


@pytest.mark.parametrize("bad", ["f.txt", 3, object()])
def test_bad_targets_are_refused_before_drawing(results, bad, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    for name in NAMES:
        with pytest.raises(ValueError, match="target|path"):
            results[name][0].plot(bad)
    assert list(tmp_path.iterdir()) == []


def test_simulation_result_takes_the_same_targets(tmp_path):
    model = slipcas.Slip()
    from slipcas.control import AdaptiveController, simulate

    ctl = AdaptiveController(model, [1300.0, 8.0], predictor="approx", deadbeat="approx")
    res = simulate(ctl, lambda X, u: model.step(X, u, [1400.0, 9.0]), [1.5, 2.0], [1.5, 2.0], 3)
    assert res.plot(tmp_path / "s.png") == str(tmp_path / "s.png")
    fig, ax = plt.subplots()
    axes = res.plot(ax)
    assert len(axes) == 4 and all(a.figure is fig for a in axes)
    plt.close("all")
    assert len(repr(res)) < 400


def test_table_model_is_an_attribute_and_reprs_are_short(results):
    table = results["table"][0]
    assert isinstance(table.model, slipcas.Slip)
    assert table.model is table.model
    for name in NAMES:
        text = repr(results[name][0])
        assert len(text) < 400 and "\n" not in text, text
        assert type(results[name][0]).__name__ in text


def test_viability_axis_in_rad_with_a_viable_states_bar(results):
    """Issue 28, item 10 (part): the touchdown angle in rad like every input, and the
    viable states drawn as a visible bar beside the grid."""
    via = results["viability"][0]
    fig, ax = plt.subplots()
    via.plot(ax)
    assert "rad" in ax.get_xlabel() and "deg" not in ax.get_xlabel()
    lo, hi = ax.get_xlim()
    assert lo <= via.action_grid[0] and via.action_grid[-1] <= hi  # the grid in rad, not degrees
    bars = [p for p in ax.patches if type(p).__name__ == "Rectangle"]
    assert len(bars) == int(np.sum(via.kernel))
    plt.close(fig)

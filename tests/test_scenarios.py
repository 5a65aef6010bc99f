"""Every scenario headless through the CLI: the CSV exists, the printed final errors
equal those recomputed from the CSV's raw columns, the breakage scenarios recover within
the stated number of strides, and the thesis' qualitative claims hold.

Drawing a figure costs about 2 s of CPU per scenario, more than the simulation: the default
set draws two (one breakage layout, the four-configuration comparison); the slow set
(``-m slow``) draws every scenario's figure and the demo's."""
from __future__ import annotations

import csv
import math
import re

import numpy as np
import pytest

import slipcas.control.studies.scenarios as scenarios
from slipcas.cli import main
from slipcas.control.studies.scenarios import SCENARIOS

#: breakage scenarios: the adaptive run recovers within this many strides of the breakage
#: (error below RECOVERY_TOL = 0.1 %: SSE_a for AAS, SSE_k and SSE_d for ESM)
MAX_RECOVERY = 8
#: scenarios whose figure the default set draws (the others' figures: ``-m slow``)
DRAWN_BY_DEFAULT = ("fig3.6", "exact-adaptive")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
#: scenarios run as a user runs them, the CLI building its model; the others reuse the
#: session's Slip() / TdSlip() (building a model's Functions costs ~2.5 s of CPU, running a
#: scenario ~0.4 s)
OWN_MODEL = ("fig3.3",)


@pytest.fixture
def shared_models(monkeypatch, slip, tdslip):
    """``run_scenario`` without ``model=`` gets the session's instance of the scenario's
    class (the same default-constructed model the CLI would build)."""
    real = scenarios.run_scenario
    models = {type(slip): slip, type(tdslip): tdslip}

    def run_scenario(name, plant="exact", strides=None, model=None):
        if model is None:
            model = models[SCENARIOS[name].setup["cls"]]
        return real(name, plant=plant, strides=strides, model=model)

    monkeypatch.setattr(scenarios, "run_scenario", run_scenario)
ROW = re.compile(r"^(nonadaptive|aas|esm|exact)\s+(\S+)\s+(\S+)\s+(\S+)(?:\s+(\S+))?")


def read_csv(path):
    with open(path, newline="") as fh:  # the header carries units: "z [m]" is column z
        rows = [{k.split(" [")[0]: v for k, v in r.items()} for r in csv.DictReader(fh)]
    runs = {}
    for r in rows:
        runs.setdefault(r["label"], []).append(r)
    return runs


def errors_from_rows(rows):
    """SSE_a, SSE_k, SSE_d (%) from the last row's raw columns (not the code's own columns)."""
    r = {k: float(v) for k, v in rows[-1].items() if k in (
        "z_next", "ydot_next", "z_goal", "ydot_goal", "k_hat_next", "d_hat_next", "k_true", "d_true")}
    a = 100 * math.hypot(r["z_next"] - r["z_goal"], r["ydot_next"] - r["ydot_goal"]) / math.hypot(
        r["z_goal"], r["ydot_goal"])
    return a, 100 * abs(r["k_hat_next"] - r["k_true"]) / r["k_true"], \
        100 * abs(r["d_hat_next"] - r["d_true"]) / r["d_true"]


def assert_png(path):
    assert path.stat().st_size > 20_000 and path.read_bytes()[:8] == PNG_MAGIC


def run_cli(name, tmp_path, capsys, figure=True):
    png, csvp = tmp_path / f"{name}.png", tmp_path / f"{name}.csv"
    code = main(["scenario", name, "--csv", str(csvp)]
                + (["--out", str(png)] if figure else ["--no-figure"]))
    out = capsys.readouterr().out
    assert code == 0, out
    if figure:
        assert_png(png)
    else:
        assert not png.exists()
    printed = {m.group(1): m.groups()[1:] for m in map(ROW.match, out.splitlines()) if m}
    return read_csv(csvp), printed, out


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_scenario_cli_outputs_match(name, tmp_path, capsys, request):
    if name not in OWN_MODEL:
        request.getfixturevalue("shared_models")
    runs, printed, out = run_cli(name, tmp_path, capsys, figure=name in DRAWN_BY_DEFAULT)
    sc = SCENARIOS[name]
    assert set(runs) == set(sc.configs) == set(printed)
    for config, rows in runs.items():
        assert len(rows) == sc.strides and rows[-1]["run_status"] == "ok"
        recomputed = errors_from_rows(rows)
        shown = [float(v) for v in printed[config][:3]]
        np.testing.assert_allclose(shown, recomputed, rtol=2e-3)  # printed with 4 digits
    if sc.kind == "breakage":
        check_breakage(sc, runs, printed)
    if sc.kind in ("adapt", "compare"):
        check_adapt(sc, runs)


def check_breakage(sc, runs, printed):
    at = sc.break_at()
    for config, rows in runs.items():
        k_true = np.array([float(r["k_true"]) for r in rows])
        assert np.all(k_true[:at] == k_true[0]) and np.all(k_true[at:] < k_true[0])  # the breakage
        # error of the initial estimate: 5 % before, 20 % after
        assert float(rows[0]["k_hat"]) / k_true[0] == pytest.approx(1.05)
        assert float(rows[0]["k_hat"]) / k_true[-1] == pytest.approx(1.2)
        per_stride = np.array([errors_from_rows([r]) for r in rows])
        if config == "nonadaptive":
            assert per_stride[-1, 0] > 1.0  # large tracking error after the breakage
            assert printed[config][3] == "never"
            continue
        target = per_stride[:, 0] if config == "aas" else per_stride[:, 1:].max(axis=1)
        above = np.nonzero(target[at:] >= 0.1)[0]
        recovery = 0 if len(above) == 0 else int(above[-1]) + 1
        assert recovery <= MAX_RECOVERY, (config, recovery)
        assert printed[config][3] == str(recovery)


def check_adapt(sc, runs):
    """The thesis' trade-off after the goal step: AAS tracks, ESM identifies."""
    for config, rows in runs.items():
        a, k, d = errors_from_rows(rows)
        adapted = [int(r["adapted"]) for r in rows]
        assert adapted.index(1) == sc.adapt_from(config)
        if config == "aas":
            assert a < 0.01
        if config == "esm":
            assert max(k, d) < 0.01
        if config == "exact":
            assert max(a, k, d) < 0.01
        if config == "nonadaptive":
            assert a > 1.0


def test_list_and_bad_input(capsys, tmp_path):
    assert main(["scenario", "--list"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in SCENARIOS)
    assert main(["scenario", "nope"]) == 2
    assert "unknown scenario" in capsys.readouterr().err
    assert main(["scenario", "fig3.3", "--out", str(tmp_path / "missing" / "x.png")]) == 2
    assert main(["scenario"]) == 2


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n in SCENARIOS if n not in DRAWN_BY_DEFAULT])
def test_scenario_figure(name, tmp_path, capsys, shared_models):
    """The figures the default set does not draw: each scenario's PNG is written."""
    run_cli(name, tmp_path, capsys, figure=True)


def _stub_draw(res, path):
    """Stands in for scenario_plots.draw in the default demo test: records the call."""
    _stub_draw.drawn.append(res.scenario.name)
    with open(path, "wb") as fh:
        fh.write(PNG_MAGIC)


@pytest.mark.parametrize("draw", [pytest.param(False, id="stub-figures"),
                                  pytest.param(True, id="figures", marks=pytest.mark.slow)])
def test_demo(tmp_path, capsys, monkeypatch, draw, request):
    """The demo's three scenarios and its table; the default run replaces the figure drawing
    (which the scenario tests cover) by a stub and reuses the session's Slip() instead of
    building one; ``-m slow`` runs the demo untouched and checks its PNGs."""
    if not draw:
        import slipcas
        import slipcas.control.studies.scenario_plots as plots

        _stub_draw.drawn = []
        monkeypatch.setattr(plots, "draw", _stub_draw)
        slip = request.getfixturevalue("slip")
        monkeypatch.setattr(slipcas, "Slip", lambda: slip)
    out_dir = tmp_path / "demo"
    assert main(["demo", "--out", str(out_dir)]) == 0
    out = capsys.readouterr().out
    for name in ("fig3.3", "fig3.7", "exact-adaptive"):
        assert (out_dir / f"{name}.png").exists() and (out_dir / f"{name}.csv").exists()
        header = (out_dir / f"{name}.csv").read_text().splitlines()[0].split(",")
        assert {"t [s]", "z [m]", "ydot [m/s]", "theta_td [rad]", "k_hat [N/m]", "d_hat [N s/m]"} <= set(header)
        if draw:
            assert_png(out_dir / f"{name}.png")
    if not draw:
        assert _stub_draw.drawn == ["fig3.3", "fig3.7", "exact-adaptive"]
    exact_line = [ln for ln in out.splitlines() if ln.startswith("exact-adaptive") and " exact " in ln]
    assert len(exact_line) == 1
    assert max(float(v) for v in exact_line[0].split()[2:5]) < 0.01

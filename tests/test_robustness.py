"""The robustness study on the robot plant: rows, table, files that reload, figure, errors."""
from __future__ import annotations

import json
import math

import pytest

from slipcas.cli import main
from slipcas.control.studies import robustness as rb


@pytest.fixture(scope="module")
def tiny(tdslip):
    return rb.run_robustness(tdslip, size="tiny", axes=["angle_bias"], strides=4, progress=False)


@pytest.mark.slow  # builds the exact deadbeat and predictors: ~5 s
def test_rows_and_table(tiny):
    assert len(tiny.rows) == 2 * 2 * 2  # levels x configs x estimators, one seed
    assert {r["status"] for r in tiny.rows} == {"ok"}
    tab = tiny.table()
    assert len(tab) == 8 and all(r["runs"] == 1 and r["failed"] == 0 for r in tab)
    # the exact configuration identifies where the AAS cannot (no noise, no mismatch at level 0)
    nominal = {(r["config"], r["estimator"]): r for r in tab if r["level"] == 0}
    assert nominal[("exact", "ekf")]["sse_k"] < nominal[("aas", "newton")]["sse_k"]
    assert "angle_bias" in rb.summary(tiny)


@pytest.mark.slow
def test_files_reload(tiny, tmp_path):
    rb.save(tiny, tmp_path / "r.csv", tmp_path / "r.json")
    back = rb.load(tmp_path / "r.csv", model="tdslip")
    assert len(back.rows) == len(tiny.rows)
    for a, b in zip(back.table(), tiny.table()):
        assert a["sse_a"] == pytest.approx(b["sse_a"], rel=1e-12)
    meta = json.loads((tmp_path / "r.json").read_text())["meta"]
    assert meta["model"] == "tdslip" and meta["strides"] == 4
    rb.plot(tiny, tmp_path / "r.png")
    assert (tmp_path / "r.png").stat().st_size > 10000
    (tmp_path / "bad.csv").write_text("axis,level\nnoise,0\n")
    with pytest.raises(ValueError, match="missing column"):
        rb.load(tmp_path / "bad.csv")


@pytest.mark.parametrize("kw, msg", [
    (dict(size="huge"), "size must be one of"), (dict(axes=["wind"]), "unknown axis 'wind'"),
    (dict(model="slip", axes=["tau_max"]), "axis 'tau_max' needs a torque control"),
    (dict(strides=2), "strides >= 4"), (dict(model="bogus"), "model must be"),
])
def test_bad_arguments(kw, msg):
    args = dict(model="tdslip")
    args.update(kw)
    with pytest.raises(ValueError, match=msg):
        rb.run_robustness(progress=False, **args)


def test_levels_cover_the_issue():
    assert rb.AXES["noise"][0][-1] == 1.0  # x (5 mm, 0.05 m/s)
    assert rb.AXES["m_leg"][0][-1] == 0.15 and math.isinf(rb.AXES["tau_max"][0][0])


def test_help_states_units(capsys):
    with pytest.raises(SystemExit):
        main(["robustness", "--help"])
    out = capsys.readouterr().out
    for unit in ("5 mm", "0.05 m/s", "N m", "rad", "N/m", "N s/m", "%"):
        assert unit in out

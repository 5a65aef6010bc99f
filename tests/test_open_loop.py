"""The thesis' open-loop running (section 4.3) on the robot plant."""
from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from slipcas.cli import main
from slipcas.control.studies import open_loop
from slipcas.maps.reference import reference_stride


@pytest.fixture(scope="module")
def robot():
    return open_loop.run_open_loop("robot", strides=6)


def test_falls_and_reports_its_gait(robot):
    assert robot.strides == 2 and robot.status.startswith("fall")
    n, T = robot.strides, robot.t_stride.sum()
    assert robot.gait["hop_frequency"] == pytest.approx(n / T)
    assert robot.gait["speed"] == pytest.approx(robot.distance / T)
    assert robot.gait["duty_cycle"] == pytest.approx(np.mean(robot.t_stance / robot.t_stride))
    assert 0 < robot.gait["duty_cycle"] < 1 and robot.distance > 0
    assert "thesis 3.5" in robot.summary()


def test_first_stride_is_the_reference_stride(robot):
    """Constant 7 N m through stance and the stopper collision, integrated by scipy."""
    import slipcas

    consts, p, m_leg = open_loop.OPEN_LOOP_SETUPS["robot"]
    model = slipcas.TdSlip(torque_profile="constant", m_leg=m_leg, **consts)
    u = [open_loop.THETA_TD, open_loop.TORQUE, 10.0]
    ref = reference_stride(model, open_loop.X0, u, p)
    assert np.allclose(robot.X_true[1], ref.X_next, atol=1e-8)
    assert robot.t_stride[0] == pytest.approx(ref.t_stride, abs=1e-8)


def test_bad_arguments():
    with pytest.raises(ValueError, match="setup must be one of"):
        open_loop.run_open_loop("rhex")
    with pytest.raises(ValueError, match="strides must be at least 1"):
        open_loop.run_open_loop("robot", strides=0)


@pytest.mark.slow  # builds the maps of the three setups
def test_scenario_cli(tmp_path, capsys):
    path = tmp_path / "ol.csv"
    assert main(["scenario", "open-loop-4.3", "--no-figure", "--csv", str(path)]) == 0
    out = capsys.readouterr().out
    assert "open-loop-4.3 (robot)" in out and "hop_frequency" in out
    rows = list(csv.DictReader(path.open()))
    assert {r["setup"] for r in rows} == set(open_loop.OPEN_LOOP_SETUPS)
    assert all(math.isfinite(float(r["z [m]"])) for r in rows)

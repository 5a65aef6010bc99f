import subprocess
import sys

import numpy as np

import slipcas
from slipcas.cli import main
from slipcas.reference import reference_stride


def test_version_and_help(capsys):
    out = subprocess.run([sys.executable, "-m", "slipcas", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and slipcas.__version__ in out.stdout
    out = subprocess.run([sys.executable, "-m", "slipcas", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "step" in out.stdout and "SI" in out.stdout


def test_step_prints_the_reference_next_apex(capsys):
    X, u, p = [1.5, 2.0], [-0.2, 0.97, 1.0], [1400.0, 9.0]
    assert main(["step", "--X", *map(str, X), "--u", *map(str, u), "--p", *map(str, p)]) == 0
    line = [ln for ln in capsys.readouterr().out.splitlines() if "next apex" in ln][0]
    z = float(line.split("z = ")[1].split()[0])
    ydot = float(line.split("ydot = ")[1].split()[0])
    np.testing.assert_allclose([z, ydot], reference_stride(slipcas.Slip(), X, u, p).X_next, rtol=1e-8)


def test_step_failure_exits_2_with_reason(capsys):
    assert main(["step", "--X", "0.5", "2"]) == 2
    assert "ApexBelowTouchdown" in capsys.readouterr().err


def test_step_help_states_units(capsys):
    try:
        main(["step", "--help"])
    except SystemExit:
        pass
    text = capsys.readouterr().out
    assert "[m/s]" in text and "[N/m]" in text and "[rad]" in text

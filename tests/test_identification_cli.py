"""``slipcas identify``: exit code 2, a message naming file/row/reason, nothing written."""
import json
import subprocess
import sys

import numpy as np
import pytest

from slipcas.cli import main
from slipcas.identification import synthesize_hop_log


@pytest.fixture(scope="module")
def good_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("good")
    return synthesize_hop_log(d / "good.csv", m_leg=0.3, seed=11)


def csv(path, t, z, header="time [s],z [m]"):
    path.write_text(header + "\n" + "\n".join(f"{a:.6f},{b}" for a, b in zip(t, z)) + "\n")
    return str(path)


def run_bad(tmp_path, capsys, log, *extra, rho0="0.225"):
    png, js = tmp_path / "out.png", tmp_path / "out.json"
    before = set(p.name for p in tmp_path.iterdir())
    code = main(["identify", str(log), "--rho0", rho0, "--m-leg", "0.3",
                 "--plot", str(png), "--json", str(js), *extra])
    err = capsys.readouterr().err
    assert code == 2
    assert not png.exists() and not js.exists()
    assert set(p.name for p in tmp_path.iterdir()) == before  # no temporary left behind
    assert str(log) in err
    return err


def bad_variant(tmp_path, good_log, kind):
    t, z = good_log.t.copy(), good_log.z.copy()
    p = tmp_path / f"{kind}.csv"
    if kind == "missing_column":
        return csv(p, t, z, header="time [s],x [m]")
    if kind == "nan":
        z = z.astype(object)
        z[100] = "nan"
        return csv(p, t, z)
    if kind == "inf":
        z = z.astype(object)
        z[200] = "inf"
        return csv(p, t, z)
    if kind == "time_not_increasing":
        t[300] = t[299]
        return csv(p, t, z)
    if kind == "millimetres":
        return csv(p, t, z * 1e3)
    raise AssertionError(kind)


@pytest.mark.parametrize("kind,row,words", [
    ("missing_column", 1, "missing height column"),
    ("nan", 102, "NaN/Inf"),
    ("inf", 202, "NaN/Inf"),
    ("time_not_increasing", 302, "time not increasing"),
    ("millimetres", 2, "millimetres"),
])
def test_bad_file_content(tmp_path, capsys, good_log, kind, row, words):
    log = bad_variant(tmp_path, good_log, kind)
    err = run_bad(tmp_path, capsys, log)
    assert f"row {row}" in err and words in err


def test_sample_rate_too_low(tmp_path, capsys):
    s = synthesize_hop_log(tmp_path / "slow.csv", sample_rate=60.0, seed=1)
    err = run_bad(tmp_path, capsys, s.path)
    assert "too low to resolve stance" in err and "row " in err


def test_no_complete_stride(tmp_path, capsys, good_log):
    n = np.flatnonzero(good_log.z_true < 0.225)[0] + 60
    log = csv(tmp_path / "short.csv", good_log.t[:n], good_log.z[:n])
    err = run_bad(tmp_path, capsys, log)
    assert "no complete stride" in err and "rows 2-" in err


def test_apex_below_rho0(tmp_path, capsys, good_log):
    err = run_bad(tmp_path, capsys, good_log.path, rho0="0.6")
    assert "apex below rho0" in err and "row " in err


def test_second_log_bad_nothing_written(tmp_path, capsys, good_log):
    bad = bad_variant(tmp_path, good_log, "nan")
    png = tmp_path / "o.png"
    code = main(["identify", good_log.path, bad, "--rho0", "0.225", "--m-leg", "0.3",
                 "--plot", str(png)])
    assert code == 2 and not png.exists()
    assert "row 102" in capsys.readouterr().err


def test_missing_required_options(capsys, good_log):
    assert main(["identify", good_log.path, "--m-leg", "0.3"]) == 2
    assert "--rho0" in capsys.readouterr().err
    assert main(["identify", good_log.path, "--rho0", "0.225"]) == 2
    assert "--m-leg" in capsys.readouterr().err
    assert main(["identify"]) == 2
    assert main(["identify", good_log.path, "--rho0", "-1", "--m-leg", "0.3"]) == 2


@pytest.mark.slow  # kept out of the fast suite's 3 minutes; python -m pytest -m slow runs it
def test_example_writes_outputs(tmp_path, capsys):
    png, js = tmp_path / "fit.png", tmp_path / "fit.json"
    code = main(["identify", "--example", "--plot", str(png), "--json", str(js)])
    out = capsys.readouterr().out
    assert code == 0
    assert "k " in out and "N/m" in out and "verdict" in out
    data = json.loads(js.read_text())
    assert data["k"] == pytest.approx(2350, rel=0.02)
    assert data["m"] == pytest.approx(2.58, rel=0.02)
    assert png.read_bytes()[:4] == b"\x89PNG"


def test_help_states_units():
    out = subprocess.run([sys.executable, "-m", "slipcas", "identify", "--help"],
                         capture_output=True, text=True, check=True).stdout
    for unit in ("[N/m]", "[N s/m]", "[kg]", "[m]", "[s]", "[ms]", "[mm]", "[Hz]"):
        assert unit in out, unit

"""``slipcas identify`` options of issue 11: columns, units, scale, masses with sd; every
bad argument is exit 2 with one line naming it and nothing written; unit errors exit 2
naming the unit; "not identified" exits 1."""
import json
import subprocess
import sys

import pytest

from slipcas.cli import main
from slipcas.identification import synthesize_hop_log

RHO0 = "0.225"


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """A seconds/metres log, and the same data as a raw logger CSV (us, encoder counts,
    unusual column names, an offset) that needs every read option."""
    d = tmp_path_factory.mktemp("cli")
    s = synthesize_hop_log(d / "plain.csv", m_leg=0.3, seed=21, apex0=0.40)
    counts_per_m, offset = 5000.0, 0.2
    raw = d / "rig.csv"
    lines = ["# rig logger", "stamp,motor,enc"]
    lines += [f"{t * 1e6:.0f},0.1,{int(round((z - offset) * counts_per_m))}"
              for t, z in zip(s.t, s.z)]
    raw.write_text("\n".join(lines) + "\n")
    return {"plain": s.path, "raw": str(raw), "dir": d, "synthetic": s}


RAW_OPTS = ["--time-col", "stamp", "--time-unit", "us", "--height-col", "enc",
            "--height-unit", "counts", "--counts-per-m", "5000", "--height-offset", "0.2"]


def test_raw_logger_csv_with_every_read_option(logs, tmp_path, capsys):
    js, png = tmp_path / "r.json", tmp_path / "fit.png"
    code = main(["identify", logs["raw"], "--rho0", RHO0, "--m-leg", "0.30", "--m-leg-sd",
                 "0.02", *RAW_OPTS, "--json", str(js), "--plot", str(png)])
    out = capsys.readouterr().out
    assert code == 0, out
    for f in (png, tmp_path / "fit_overview.png"):  # the stride and, beside it, the whole log
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 20000
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fit.png", "fit_overview.png", "r.json"]
    d = json.loads(js.read_text())
    assert d["identified"] is True
    assert d["k"] == pytest.approx(2350, rel=0.03)
    assert d["m_leg_given"] == [0.3, 0.02]
    lo, hi = d["ci95"][0]
    assert (hi - lo) / 2 / d["k"] > 0.1  # +-0.02 kg of 0.30 = 6.7 % sd widens k's interval
    assert "k/m" in out and "1/s^2" in out and " r " in out


def test_mass_instead_of_leg_mass(logs, capsys):
    assert main(["identify", logs["plain"], "--rho0", RHO0, "--mass", "2.58",
                 "--mass-sd", "0.05"]) == 0
    out = capsys.readouterr().out
    assert "m = 2.58 +- 0.05 kg (given)" in out


def test_not_identified_exits_1_and_marks_the_outputs(tmp_path, capsys):
    s = synthesize_hop_log(tmp_path / "noleg.csv", m_leg=0.0, seed=3)  # no stopper loss
    js = tmp_path / "o.json"
    code = main(["identify", s.path, "--rho0", RHO0, "--m-leg", "0.3", "--json", str(js)])
    cap = capsys.readouterr()
    assert code == 1
    assert "not identified" in cap.err and "m/m_leg" in cap.err
    assert "NOT IDENTIFIED" in cap.out
    assert json.loads(js.read_text())["identified"] is False


@pytest.mark.parametrize("t_scale,z_scale,words", [
    (1e3, 1.0, ["ms", "time"]),   # a ms time column read as seconds
    (1.0, 1e3, ["mm"]),           # a mm height column read as metres
], ids=["ms-read-as-s", "mm-read-as-m"])
def test_unit_error_exits_2_naming_the_unit(tmp_path, capsys, t_scale, z_scale, words):
    s = synthesize_hop_log(m_leg=0.3, seed=5 if t_scale != 1.0 else 6)
    p = tmp_path / "units.csv"
    p.write_text("time,z\n" + "\n".join(f"{a * t_scale:.6f},{b * z_scale:.7f}" for a, b in zip(s.t, s.z)) + "\n")
    code = main(["identify", str(p), "--rho0", RHO0, "--m-leg", "0.3"])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    for w in words:
        assert w in err


BAD = [
    (["--rho0", "nan"], "--rho0"), (["--rho0", "-0.2"], "--rho0"), (["--rho0", "abc"], "--rho0"),
    (["--m-leg", "-0.1"], "--m-leg"), (["--m-leg", "inf"], "--m-leg"),
    (["--m-leg-sd", "-1"], "--m-leg-sd"), (["--mass", "0"], "--mass"),
    (["--mass-sd", "0.1"], "--mass-sd"),  # without --mass
    (["--mass", "2.5", "--mass-sd", "nan"], "--mass-sd"),
    (["--g", "0"], "--g"), (["--cutoff", "-30"], "--cutoff"), (["--min-hop", "inf"], "--min-hop"),
    (["--time-unit", "h"], "--time-unit"), (["--height-unit", "cm"], "--height-unit"),
    (["--height-unit", "counts"], "--counts-per-m"),
    (["--counts-per-m", "5000"], "--counts-per-m"),
    (["--height-unit", "counts", "--counts-per-m", "0"], "--counts-per-m"),
    (["--height-offset", "nan"], "--height-offset"),
    (["--stride", "-1"], "--stride"), (["--fit", "apex"], "--fit"),
    (["--plot", "OUT.jpg"], "--plot"), (["--json", "OUT.txt"], "--json"),
    (["--plot", "missing_dir/o.png"], "--plot"), (["--json", "missing_dir/o.json"], "--json"),
    (["--m-leg", "0", "--m-leg-sd", "0.01"], "--m-leg-sd"),
]


@pytest.mark.parametrize("extra,name", BAD, ids=[" ".join(b[0]) for b in BAD])
def test_bad_argument_exit_2_one_line_nothing_written(logs, tmp_path, capsys, monkeypatch,
                                                      extra, name):
    monkeypatch.chdir(tmp_path)
    args = ["identify", logs["plain"], "--rho0", RHO0, "--m-leg", "0.3"]
    if "--rho0" in extra:
        args = ["identify", logs["plain"], "--m-leg", "0.3"]
    if "--m-leg" in extra and "--m-leg-sd" not in extra:
        args = ["identify", logs["plain"], "--rho0", RHO0]
    before = sorted(p.name for p in tmp_path.iterdir())
    code = main(args + extra + ["--plot", "fit.png"] * ("--plot" not in extra))
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert name in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_plot_into_a_file_as_folder(logs, tmp_path, capsys):
    f = tmp_path / "afile"
    f.write_text("x")
    code = main(["identify", logs["plain"], "--rho0", RHO0, "--m-leg", "0.3",
                 "--plot", str(f / "o.png")])
    err = capsys.readouterr().err
    assert code == 2 and "--plot" in err and len(err.strip().splitlines()) == 1


def test_missing_log_file(tmp_path, capsys):
    code = main(["identify", str(tmp_path / "nope.csv"), "--rho0", RHO0, "--m-leg", "0.3"])
    err = capsys.readouterr().err
    assert code == 2 and "nope.csv" in err and "does not exist" in err


def test_help_states_the_new_units():
    out = subprocess.run([sys.executable, "-m", "slipcas", "identify", "--help"],
                         capture_output=True, text=True, check=True).stdout
    for word in ("--time-col", "--height-unit", "[us]", "counts", "--counts-per-m",
                 "--m-leg-sd", "--mass-sd", "[1/s^2]", "[1/s]", "exit codes", "not identified"):
        assert word in out, word

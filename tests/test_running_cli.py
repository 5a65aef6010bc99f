"""``slipcas gait`` and ``slipcas identify --running``: outputs, and bad logs -> exit 2 with
file, row and reason on one line and nothing written."""
import json

import numpy as np
import pytest
import runlog_reference as ref
from _running import reference_run

from slipcas.cli import main
from slipcas.identification import example_run_logs


@pytest.mark.slow  # kept out of the fast suite's 3 minutes; python -m pytest -m slow runs it
def test_gait_example_outputs(tmp_path, capsys):
    figs, js = tmp_path / "figs", tmp_path / "g.json"
    assert main(["gait", "--example", "--plot", str(figs), "--json", str(js), "--mass", "2.58"]) == 0
    out = capsys.readouterr().out
    assert "hop frequency" in out and "Hz" in out and "duty cycle" in out
    d = json.loads(js.read_text())
    assert 2.5 < d["hop_frequency"] < 4.0 and d["units"]["speed"] == "m/s" and d["n_strides"] == 18
    names = sorted(p.name for p in figs.iterdir())
    assert names == sorted(f"run_tdslip_feedback_0_{k}.png" for k in
                           ("height_vs_position", "height_vs_time", "position_vs_time", "leg_length",
                            "duty_cycle"))
    assert all(p.stat().st_size > 10_000 for p in figs.iterdir())


def _variant(tmp_path, kind):
    run = reference_run(3, 6)
    p = tmp_path / f"{kind}.csv"
    if kind == "missing_column":
        ref.write_csv(run, p, columns=("time", "y", "z", "tau"))
        return p, "missing theta column", 2
    ref.write_csv(run, p)
    lines = p.read_text().splitlines()
    if kind == "non_monotonic":
        cells = lines[500].split(",")
        cells[0] = "0.1"
        lines[500] = ",".join(cells)
        words, row = "time not increasing", 501
    elif kind == "no_strides":
        t = np.arange(0, 1, 1e-3)
        lines = ["time [s],y [m],z [m],theta [rad]"] + [f"{x:.3f},0,0.2,-0.1" for x in t]
        words, row = "no strides found", 2
    elif kind == "time_in_ms":  # times written in ms under a [s] header
        lines = [lines[0], lines[1]] + [",".join([f"{1e3 * float(ln.split(',')[0]):.3f}"] + ln.split(",")[1:])
                                         for ln in lines[2:]]
        words, row = "is the time column in ms", 3
    elif kind == "z_in_mm":  # heights in mm under a [m] header
        out = lines[:2]
        for ln in lines[2:]:
            c = ln.split(",")
            c[2] = f"{1e3 * float(c[2]):.1f}"
            out.append(",".join(c))
        lines = out
        words, row = "looks like millimetres", 3
    p.write_text("\n".join(lines) + "\n")
    return p, words, row


KINDS = ["missing_column", "non_monotonic", "no_strides", "time_in_ms", "z_in_mm"]


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("command", ["gait", "identify"])
def test_bad_logs_exit_2_nothing_written(tmp_path, capsys, kind, command):
    log, words, row = _variant(tmp_path, kind)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    js = out_dir / "o.json"
    if command == "gait":
        argv = ["gait", str(log), "--plot", str(out_dir / "figs"), "--json", str(js)]
    else:
        argv = ["identify", "--running", str(log), "--plot", str(out_dir / "fit.png"), "--json", str(js)]
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2
    assert list(out_dir.iterdir()) == []  # nothing written, no temporaries, no figure folder
    assert len(err.strip().splitlines()) == 1
    assert str(log) in err and f"row {row}" in err and words in err, err


def test_argument_errors(capsys):
    assert main(["gait"]) == 2
    assert "no log given" in capsys.readouterr().err
    assert main(["identify", "--running", "--m-leg", "0.3", str(example_run_logs()[0])]) == 2
    assert "applies to hop logs" in capsys.readouterr().err
    assert main(["identify", "--running", "--model", "slip", "--torque-profile", "constant",
                 str(example_run_logs()[0])]) == 2
    assert "the slip model has no torque profile" in capsys.readouterr().err


@pytest.mark.slow
def test_identify_running_example(tmp_path, capsys):
    js, png = tmp_path / "r.json", tmp_path / "r.png"
    assert main(["identify", "--running", "--example", "--json", str(js), "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "AAS map fit" in out and "verdict: identified" in out
    d = json.loads(js.read_text())
    assert abs(d["k"] / 2350 - 1) < 0.01 and abs(d["d"] / 6.09 - 1) < 0.01
    assert png.stat().st_size > 10_000

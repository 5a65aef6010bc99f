"""read_run_log / RunLog.from_arrays: units from the header, overrides, and every bad input
raising an error that names the file, the row and the reason."""
import math

import numpy as np
import pytest
import runlog_reference as ref
from _running import reference_run

from slipcas.identification import RunLog, RunLogError, UnitError, example_run_logs, read_run_log


def small_csv(path, header="time [s],y [m],z [m],theta [rad]", rows=None, n=20):
    if rows is None:
        rows = [f"{i * 1e-3:.3f},{0.001 * i:.4f},0.2700,-0.30" for i in range(n)]
    path.write_text(header + "\n" + "\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("units", [("s", "m", "rad"), ("ms", "mm", "deg"), ("us", "m", "deg")])
def test_units_from_header_match_si(tmp_path, units):
    run = reference_run(0, 3)
    path = ref.write_csv(run, tmp_path / "r.csv", *units)
    log = read_run_log(path)
    np.testing.assert_allclose(log.t, run.t, atol=1e-9)
    np.testing.assert_allclose(log.z, run.z, atol=1e-9)
    np.testing.assert_allclose(log.theta, run.theta, atol=1e-8)
    np.testing.assert_allclose(log.tau, run.tau, atol=1e-8)
    assert log.meta["time_unit"] == units[0] and log.contact is not None


def test_overrides_aliases_and_from_arrays(tmp_path):
    rows = [f"{i},{i},{270 + 0 * i},{-17.0}" for i in range(20)]
    p = small_csv(tmp_path / "a.csv", "stamp;x;height;angle".replace(";", ","), rows)
    log = read_run_log(p, time_column="stamp", time_unit="ms", length_unit="mm", angle_unit="deg")
    assert log.t[1] == pytest.approx(1e-3) and log.z[0] == pytest.approx(0.27)
    assert log.theta[0] == pytest.approx(-17 * math.pi / 180) and log.tau is None
    a = RunLog.from_arrays(np.arange(20) * 1e3, np.zeros(20), np.full(20, 270.0), np.full(20, -0.3),
                           tau=np.ones(20), time_unit="us", length_unit="mm", name="arr")
    assert a.t[1] == pytest.approx(1e-3) and a.z[0] == pytest.approx(0.27) and a.row_label == "sample"


BAD = [  # (header, row transform, error class, words, row)
    ("time [s],y [m],z [m]", None, RunLogError, "missing theta column", 1),
    ("time [s],y [m],z [m],theta [rad]", lambda r: r.__setitem__(7, "0.005,0.0,0.27,-0.3"),
     RunLogError, "time not increasing", 9),
    ("time [s],y [m],z [m],theta [rad]", lambda r: r.__setitem__(4, "0.004,0.0,nan,-0.3"),
     RunLogError, "z [m] value is nan", 6),
    ("time [s],y [m],z [m],theta [rad]", lambda r: r.__setitem__(4, "0.004,0.0,abc,-0.3"),
     RunLogError, "'abc' is not a number", 6),
    ("time [s],y [m],z [m],theta [rad]", lambda r: r.__setitem__(19, "0.019,0.0"),
     RunLogError, "truncated last line", 21),
    ("time [min],y [m],z [m],theta [rad]", None, RunLogError, "unknown unit [min] of the time [min]", 1),
    ("time [s],y [m],z [m],theta [rad]", lambda r: r.__setitem__(3, "0.003,0.0,270,-0.3"),
     UnitError, "looks like millimetres", 5),
    ("time [s],y [m],z [m],theta [rad]", lambda r: r.__setitem__(2, "0.002,0.0,0.27,-17"),
     UnitError, "looks like degrees", 4),
    ("time [s],y [m],z [m],theta [rad],contact", lambda r: r.__setitem__(2, "0.002,0.0,0.27,-0.3,2"),
     RunLogError, "contact value 2 is not 0 or 1", 4),
]


@pytest.mark.parametrize("header, edit, cls, words, row", BAD)
def test_bad_logs_name_file_row_reason(tmp_path, header, edit, cls, words, row):
    ncol = header.count(",") + 1
    rows = [",".join([f"{i * 1e-3:.3f}", "0.0", "0.27", "-0.3", "0"][:ncol]) for i in range(20)]
    if edit:
        edit(rows)
    p = small_csv(tmp_path / "bad.csv", header, rows)
    with pytest.raises(cls) as exc:
        read_run_log(p)
    assert str(p) in str(exc.value) and f"row {row}:" in str(exc.value)
    assert words in str(exc.value)
    assert isinstance(exc.value, ValueError)


def test_whole_file_problems(tmp_path):
    with pytest.raises(RunLogError, match="cannot read file"):
        read_run_log(tmp_path / "none.csv")
    (tmp_path / "e.csv").write_text("# only a comment\n")
    with pytest.raises(RunLogError, match="no header line"):
        read_run_log(tmp_path / "e.csv")
    with pytest.raises(RunLogError, match="only 3 sample"):
        read_run_log(small_csv(tmp_path / "s.csv", n=3))
    with pytest.raises(RunLogError, match="missing tau column 'torque_x'"):
        read_run_log(small_csv(tmp_path / "t.csv"), tau_column="torque_x")
    with pytest.raises(RunLogError, match="sample 3.*time not increasing"):
        RunLog.from_arrays([0, 1, 1, 2] * 3, np.zeros(12), np.zeros(12), np.zeros(12))
    with pytest.raises(RunLogError, match="theta has 11 samples but time has 12"):
        RunLog.from_arrays(np.arange(12), np.zeros(12), np.zeros(12), np.zeros(11))


def test_shipped_examples_small_and_readable():
    paths = example_run_logs("all")
    assert [p.name for p in paths] == ["run_tdslip_feedback_0.csv", "run_tdslip_feedback_1.csv",
                                       "run_thesis_open_loop.csv"]
    for p in paths:
        assert p.stat().st_size < 300_000
        log = read_run_log(p)
        assert log.tau is not None and log.rho is not None and log.contact is not None
        assert abs(log.sample_rate - 1000) < 1e-6
    assert example_run_logs("open-loop")[0].name == "run_thesis_open_loop.csv"
    with pytest.raises(ValueError, match="kind must be one of"):
        example_run_logs("sprint")

"""read_hop_log: units, aliases, comments, and an error naming file, row and reason for each bad input."""
import numpy as np
import pytest

from slipcas.identification import HopLogError, read_hop_log

T = np.array([0.0, 0.001, 0.002, 0.003])
Z = np.array([0.30, 0.301, 0.3015, 0.3012])


def write(tmp_path, text, name="log.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def table(header, t, z, sep=","):
    return header + "\n" + "\n".join(f"{float(a)!r}{sep}{float(b)!r}" for a, b in zip(t, z)) + "\n"


@pytest.mark.parametrize("header,tscale,zscale,sep", [
    ("time [s],z [m]", 1, 1, ","),
    ("time,z", 1, 1, ","),
    ("t [ms],height [mm]", 1e3, 1e3, ","),
    ("timestamp [us],z [m]", 1e6, 1, ","),
    ("Time (ms);Z (mm)", 1e3, 1e3, ";"),
    ("t\theight", 1, 1, "\t"),
])
def test_units_and_aliases(tmp_path, header, tscale, zscale, sep):
    p = write(tmp_path, "# recorded: today\n# rig: planarizer\n"
              + table(header, T * tscale, Z * zscale, sep))
    log = read_hop_log(p)
    np.testing.assert_allclose(log.t, T, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(log.z, Z, rtol=1e-12)
    assert log.meta["rig"] == "planarizer"
    assert list(log.rows) == [4, 5, 6, 7]
    assert log.sample_rate == pytest.approx(1000.0)


def test_column_override_and_extra_columns(tmp_path):
    lines = ["clock [ms],angle,hip_z [mm]"] + [f"{a * 1e3},{i},{b * 1e3}" for i, (a, b) in enumerate(zip(T, Z))]
    p = write(tmp_path, "\n".join(lines) + "\n")
    log = read_hop_log(p, time_column="clock", height_column="hip_z [mm]")
    np.testing.assert_allclose(log.t, T, atol=1e-15)
    np.testing.assert_allclose(log.z, Z)


def check(exc, path, row, *words):
    assert exc.path == str(path)
    assert exc.row == row
    for w in words:
        assert w.lower() in str(exc).lower()
    assert str(path) in str(exc)
    if row is not None:
        assert f"row {row}" in str(exc)


def test_missing_time_column(tmp_path):
    p = write(tmp_path, "# c\nclock,z\n0,0.3\n")
    with pytest.raises(HopLogError) as e:
        read_hop_log(p)
    check(e.value, p, 2, "missing time column")


def test_missing_height_column(tmp_path):
    p = write(tmp_path, "time [s],x [m]\n0,0.3\n")
    with pytest.raises(HopLogError) as e:
        read_hop_log(p)
    check(e.value, p, 1, "missing height column")


def test_missing_override_column(tmp_path):
    p = write(tmp_path, "time [s],z [m]\n0,0.3\n0.1,0.3\n")
    with pytest.raises(HopLogError) as e:
        read_hop_log(p, height_column="hip")
    check(e.value, p, 1, "missing height column 'hip'")


@pytest.mark.parametrize("bad", ["nan", "NaN", "inf", "-Inf"])
def test_nan_inf(tmp_path, bad):
    p = write(tmp_path, f"time [s],z [m]\n0,0.3\n0.001,{bad}\n0.002,0.3\n")
    with pytest.raises(HopLogError) as e:
        read_hop_log(p)
    check(e.value, p, 3, "height", "NaN/Inf")


def test_nan_time(tmp_path):
    p = write(tmp_path, "time [s],z [m]\n0,0.3\n0.001,0.3\nnan,0.3\n")
    with pytest.raises(HopLogError) as e:
        read_hop_log(p)
    check(e.value, p, 4, "time", "NaN/Inf")


def test_not_a_number(tmp_path):
    p = write(tmp_path, "time [s],z [m]\n0,0.3\n0.001,abc\n")
    with pytest.raises(HopLogError) as e:
        read_hop_log(p)
    check(e.value, p, 3, "not a number")


@pytest.mark.parametrize("t3", ["0.001", "0.0005"])
def test_time_not_increasing(tmp_path, t3):
    p = write(tmp_path, f"time [s],z [m]\n0,0.3\n0.001,0.3\n{t3},0.3\n0.003,0.3\n")
    with pytest.raises(HopLogError) as e:
        read_hop_log(p)
    check(e.value, p, 4, "time not increasing")


def test_millimetres_in_metre_column(tmp_path):
    p = write(tmp_path, table("time [s],z [m]", T, Z * 1e3))
    with pytest.raises(HopLogError) as e:
        read_hop_log(p)
    check(e.value, p, 2, "millimetres", "z [mm]")


def test_unknown_unit(tmp_path):
    p = write(tmp_path, table("time [min],z [m]", T, Z))
    with pytest.raises(HopLogError) as e:
        read_hop_log(p)
    check(e.value, p, 1, "unknown time unit")


def test_missing_file_and_empty(tmp_path):
    with pytest.raises(HopLogError, match="cannot read"):
        read_hop_log(tmp_path / "nope.csv")
    p = write(tmp_path, "# only a comment\n")
    with pytest.raises(HopLogError, match="no header"):
        read_hop_log(p)
    p = write(tmp_path, "time,z\n", "h.csv")
    with pytest.raises(HopLogError, match="no data rows"):
        read_hop_log(p)


def test_is_value_error():
    assert issubclass(HopLogError, ValueError)

"""Header units as loggers write them (issue 28, item 1): ``time_ms;height_mm``, ``t [ms]``,
``z_mm``, ``height (mm)``, ``time_us``, quoted fields; a unit option that contradicts the
header's unit is an error naming both (the option and the header), on the command line too."""
import numpy as np
import pytest

from slipcas.cli import main
from slipcas.identification import HopLogError, read_hop_log

T = np.array([0.0, 0.001, 0.002, 0.003, 0.004])
Z = np.array([0.30, 0.301, 0.3015, 0.3012, 0.3001])


def write(tmp_path, header, t, z, delim=",", name="log.csv"):
    p = tmp_path / name
    p.write_text(header + "\n" + "\n".join(f"{float(a)!r}{delim}{float(b)!r}" for a, b in zip(t, z)) + "\n")
    return p


@pytest.mark.parametrize("header,ts,zs,delim", [
    ("time_ms;height_mm", 1e3, 1e3, ";"),
    ("t [ms],z [m]", 1e3, 1.0, ","),
    ("time,z_mm", 1.0, 1e3, ","),
    ("time [s],height (mm)", 1.0, 1e3, ","),
    ("time_us,z", 1e6, 1.0, ","),
    ('"time [s]","z [m]"', 1.0, 1.0, ","),
    ('"time_ms","z (mm)"', 1e3, 1e3, ","),
    ("Time_MS\tZ_MM", 1e3, 1e3, "\t"),
    ("timestamp_us,height_m", 1e6, 1.0, ","),
])
def test_units_read_from_the_header(tmp_path, header, ts, zs, delim):
    p = write(tmp_path, header, T * ts, Z * zs, delim)
    log = read_hop_log(p)
    np.testing.assert_allclose(log.t, T, atol=1e-12)
    np.testing.assert_allclose(log.z, Z, rtol=1e-12)


def test_an_option_agreeing_with_the_header_is_fine(tmp_path):
    p = write(tmp_path, "time_ms,z [mm]", T * 1e3, Z * 1e3)
    log = read_hop_log(p, time_unit="ms", height_unit="mm")
    np.testing.assert_allclose(log.z, Z, rtol=1e-12)


@pytest.mark.parametrize("header,opt,words", [
    ("time [ms],z [m]", {"time_unit": "s"}, ("time_unit='s'", "[ms]", "time [ms]")),
    ("time_ms,z", {"time_unit": "us"}, ("time_unit='us'", "ms", "time_ms")),
    ("time,z_mm", {"height_unit": "m"}, ("height_unit='m'", "mm", "z_mm")),
    ('"time","height (mm)"', {"height_unit": "counts", "counts_per_m": 100},
     ("height_unit='counts'", "mm")),
])
def test_a_contradicting_option_is_an_error_naming_both(tmp_path, header, opt, words):
    p = write(tmp_path, header, T, Z)
    with pytest.raises(HopLogError) as e:
        read_hop_log(p, **opt)
    for w in words:
        assert w in str(e.value), (w, str(e.value))
    assert e.value.row == 1


def test_cli_names_the_flag_and_the_header(tmp_path, capsys):
    p = write(tmp_path, "time [ms],z [m]", T * 1e3, Z)
    code = main(["identify", str(p), "--rho0", "0.225", "--m-leg", "0.3", "--time-unit", "s"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err
    assert "--time-unit s" in err and "time [ms]" in err and "time_unit" not in err


def test_a_plain_column_named_like_an_alias_is_not_split(tmp_path):
    # "t_s" is the time column in seconds; a column literally called "ms" is not a unit
    p = write(tmp_path, "t_s,z", T, Z)
    np.testing.assert_allclose(read_hop_log(p).t, T, atol=1e-15)

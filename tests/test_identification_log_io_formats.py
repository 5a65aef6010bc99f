"""Real logger formats: unit options, encoder counts, arrays, data frames, and every error path."""
import math

import numpy as np
import pytest

from slipcas.identification import HopLog, HopLogError, read_hop_log, synthesize_hop_log
from slipcas.identification.log_io import UnitError, as_hop_log, as_hop_logs

T = np.array([0.0, 0.001, 0.002, 0.003, 0.004])
Z = np.array([0.30, 0.301, 0.3015, 0.3012, 0.3001])


def write(tmp_path, text, name="log.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def rows(header, t, z, fmt="{!r}"):
    return header + "\n" + "\n".join(f"{fmt.format(float(a))},{fmt.format(float(b))}"
                                     for a, b in zip(t, z)) + "\n"


def check(exc, path, row, *words, label="row"):
    assert exc.path == str(path)
    assert exc.row == row
    msg = str(exc)
    assert str(path) in msg
    if row is not None:
        assert f"{label} {row}" in msg
    for w in words:
        assert w.lower() in msg.lower(), (w, msg)


# ---------------------------------------------------------------- units
def test_explicit_units_for_a_header_without_units(tmp_path):
    # a header without units, the numbers are ms and mm: the options say so
    p = write(tmp_path, rows("time,z", T * 1e3, Z * 1e3))
    log = read_hop_log(p, time_unit="ms", height_unit="mm")
    np.testing.assert_allclose(log.t, T, atol=1e-15)
    np.testing.assert_allclose(log.z, Z, rtol=1e-12)
    assert log.meta["time_unit"] == "ms" and log.meta["height_unit"] == "mm"


def test_units_without_brackets_by_option(tmp_path):
    p = write(tmp_path, rows("stamp,hip", T * 1e6, Z * 1e3))
    log = read_hop_log(p, time_column="stamp", height_column="hip", time_unit="us", height_unit="mm")
    np.testing.assert_allclose(log.t, T, atol=1e-12)
    np.testing.assert_allclose(log.z, Z, rtol=1e-12)


def test_encoder_counts_with_offset(tmp_path):
    counts = np.round((Z - 0.2) * 5000).astype(int)
    p = write(tmp_path, "t [us],enc [counts]\n" + "\n".join(
        f"{int(a * 1e6)},{c}" for a, c in zip(T, counts)) + "\n")
    log = read_hop_log(p, height_column="enc", counts_per_m=5000, height_offset=0.2)
    np.testing.assert_allclose(log.z, counts / 5000 + 0.2, rtol=1e-14)
    assert np.max(np.abs(log.z - Z)) <= 0.5 / 5000 + 1e-12
    # the unit given as an option, header without unit
    p2 = write(tmp_path, "t,enc\n" + "\n".join(f"{a},{c}" for a, c in zip(T, counts)) + "\n", "b.csv")
    log2 = read_hop_log(p2, height_column="enc", height_unit="counts", counts_per_m=5000,
                        height_offset=0.2)
    np.testing.assert_allclose(log2.z, log.z)


def test_counts_without_counts_per_m(tmp_path):
    p = write(tmp_path, "time [s],z [counts]\n0,1\n0.001,2\n")
    with pytest.raises(HopLogError) as e:
        read_hop_log(p)
    check(e.value, p, 1, "counts_per_m")
    with pytest.raises(HopLogError, match="counts_per_m"):
        read_hop_log(write(tmp_path, "time,z\n0,1\n0.001,2\n", "c.csv"), height_unit="counts")


@pytest.mark.parametrize("bad", [0, -5, math.nan, math.inf, "abc"])
def test_counts_per_m_invalid(tmp_path, bad):
    p = write(tmp_path, "time [s],z [counts]\n0,1\n0.001,2\n")
    with pytest.raises(HopLogError) as e:
        read_hop_log(p, counts_per_m=bad)
    check(e.value, p, None, "counts_per_m must be a positive finite number")


def test_counts_per_m_for_a_metre_column(tmp_path):
    p = write(tmp_path, rows("time [s],z [m]", T, Z))
    with pytest.raises(HopLogError, match="not counts"):
        read_hop_log(p, counts_per_m=5000)


@pytest.mark.parametrize("kw,word", [({"time_unit": "min"}, "unknown time unit time_unit='min'"),
                                     ({"height_unit": "in"}, "unknown height unit height_unit='in'")])
def test_unknown_unit_option(tmp_path, kw, word):
    p = write(tmp_path, rows("time [s],z [m]", T, Z))
    with pytest.raises(HopLogError, match=word.replace("[", r"\[")):
        read_hop_log(p, **kw)


def test_bad_height_offset(tmp_path):
    p = write(tmp_path, rows("time [s],z [m]", T, Z))
    with pytest.raises(HopLogError, match="height_offset"):
        read_hop_log(p, height_offset=math.nan)


def test_millimetres_read_as_metres_is_a_unit_error(tmp_path):
    p = write(tmp_path, rows("time [s],z [m]", T, Z * 1e3))
    with pytest.raises(UnitError) as e:
        read_hop_log(p)
    check(e.value, p, 2, "is the height column in mm?")


# ---------------------------------------------------------------- file errors
def _body():
    return rows("time [s],z [m]", T, Z)


def test_complete_last_line_without_newline_is_fine(tmp_path):
    p = write(tmp_path, _body() + "0.005,0.3")
    assert read_hop_log(p).t.size == 6


#: (file text, row the error names, words the message must hold)
BAD_FILES = {
    "truncated after the comma": (lambda: _body() + "0.005,", 7, ["truncated last line"]),
    "truncated after the time": (lambda: _body() + "0.005", 7, ["truncated last line"]),
    "truncated inside a number": (lambda: _body() + "0.005,0.3-", 7, ["truncated last line"]),
    "short row in the middle": (lambda: "time [s],z [m]\n0,0.3\n0.001\n0.002,0.3\n", 3,
                                ["expected at least 2 columns"]),
    "duplicate time": (lambda: "time [s],z [m]\n0,0.3\n0.001,0.3\n0.001,0.3\n", 4, ["duplicate time"]),
    "too few samples": (lambda: "time [s],z [m]\n0,0.3\n", 2, ["only 1 sample"]),
    "non-numeric time": (lambda: "time [s],z [m]\n0,0.3\n12:00:01,0.3\n0.002,0.3\n", 3,
                         ["time value '12:00:01' is not a number"]),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_file_names_file_row_and_reason(tmp_path, case):
    text, row, words = BAD_FILES[case]
    p = write(tmp_path, text())
    with pytest.raises(HopLogError) as e:
        read_hop_log(p)
    check(e.value, p, row, *words)


def test_not_utf8(tmp_path):
    p = tmp_path / "bin.csv"
    p.write_bytes(b"\xff\xfe\x00\x81garbage")
    with pytest.raises(HopLogError, match="not a text CSV"):
        read_hop_log(p)


# ---------------------------------------------------------------- arrays
def test_from_arrays_units():
    log = HopLog.from_arrays(T * 1e3, Z * 1e3, name="rig A", time_unit="ms", height_unit="mm")
    np.testing.assert_allclose(log.t, T, atol=1e-15)
    np.testing.assert_allclose(log.z, Z)
    assert log.path == "rig A" and log.name == "rig A"
    c = HopLog.from_arrays(T, np.round(Z * 1e4), height_unit="counts", counts_per_m=1e4,
                           height_offset=0.01)
    np.testing.assert_allclose(c.z, np.round(Z * 1e4) / 1e4 + 0.01)


@pytest.mark.parametrize("t,z,words", [
    (T, Z[:-1], "differ in length"),
    (np.c_[T, T], np.c_[Z, Z], "must be 1-d"),
    ([0.0], [0.3], "only 1 sample"),
    (T, np.r_[Z[:2], np.nan, Z[3:]], "sample 3: height value is nan"),
    (np.r_[T[:3], T[1], T[4]], Z, "sample 4: time not increasing"),
    (T, ["a"] * 5, "z must be a 1-d array of numbers"),
])
def test_from_arrays_errors(t, z, words):
    with pytest.raises(HopLogError) as e:
        HopLog.from_arrays(t, z, name="arr")
    assert words.lower() in str(e.value).lower()
    assert str(e.value).startswith("arr")


def test_from_arrays_counts_need_scale():
    with pytest.raises(HopLogError, match="counts_per_m"):
        HopLog.from_arrays(T, Z, height_unit="counts")


# ---------------------------------------------------------------- coercion
class FakeColumn:
    def __init__(self, v):
        self.v = v

    def to_numpy(self):
        return np.asarray(self.v)


class FakeFrame:
    """Duck-typed data frame (pandas itself is optional)."""

    def __init__(self, data):
        self.data = data
        self.columns = list(data)

    def __getitem__(self, k):
        return FakeColumn(self.data[k])


def test_as_hop_log_accepts_every_kind(tmp_path):
    p = write(tmp_path, rows("time [s],z [m]", T, Z))
    ref = read_hop_log(p)
    logs = [as_hop_log(p), as_hop_log(str(p)), as_hop_log(ref), as_hop_log((T, Z)),
            as_hop_log([list(T), list(Z)]), as_hop_log(np.c_[T, Z]),
            as_hop_log(FakeFrame({"time [ms]": T * 1e3, "other": T, "z [mm]": Z * 1e3})),
            as_hop_log(FakeFrame({"clock": T, "hip": Z}), time_column="clock", height_column="hip")]
    for lg in logs:
        assert isinstance(lg, HopLog)
        np.testing.assert_allclose(lg.t, T, atol=1e-15)
        np.testing.assert_allclose(lg.z, Z, rtol=1e-12)
    assert as_hop_log(ref) is ref
    s = synthesize_hop_log(seed=1)
    sl = as_hop_log(s)
    np.testing.assert_array_equal(sl.t, s.t)
    np.testing.assert_array_equal(sl.z, s.z)
    assert as_hop_log((T * 1e3, Z), time_unit="ms").t[1] == pytest.approx(1e-3)


def test_as_hop_log_with_pandas_if_installed():
    pd = pytest.importorskip("pandas")
    df = pd.DataFrame({"t [ms]": T * 1e3, "height [mm]": Z * 1e3})
    lg = as_hop_log(df, name="frame")
    np.testing.assert_allclose(lg.z, Z)
    assert lg.path == "frame"


def test_as_hop_log_rejects_with_the_type_named(tmp_path):
    with pytest.raises(TypeError, match="cannot use a int"):
        as_hop_log(3)
    with pytest.raises(TypeError, match="list of two str"):
        as_hop_log(["a.csv", "b.csv"])
    with pytest.raises(TypeError, match="already in SI units"):
        as_hop_log(HopLog.from_arrays(T, Z), time_unit="ms")
    with pytest.raises(TypeError, match="unknown read option"):
        as_hop_log((T, Z), heigth_unit="mm")
    with pytest.raises(TypeError, match="time_column applies to files"):
        as_hop_log((T, Z), time_column="t")
    with pytest.raises(HopLogError, match="missing height column"):
        as_hop_log(FakeFrame({"time": T, "x": Z}))


def test_as_hop_logs_single_and_many(tmp_path):
    p = write(tmp_path, rows("time [s],z [m]", T, Z))
    assert len(as_hop_logs(p)) == 1
    assert len(as_hop_logs((T, Z))) == 1
    assert len(as_hop_logs([p, (T, Z), str(p)])) == 3
    assert len(as_hop_logs((p, p))) == 2
    with pytest.raises(ValueError, match="no logs"):
        as_hop_logs([])
    with pytest.raises(TypeError, match="cannot use a float"):
        as_hop_logs(1.5)


def test_synthetic_counts_with_default_columns_are_on_the_count_grid(tmp_path):
    """height_unit="counts" quantises the height linearly (counts_per_m), whatever the
    column names; the CSV reads back to the same heights."""
    log = synthesize_hop_log(tmp_path / "c.csv", seed=5, height_unit="counts", counts_per_m=5000.0)
    counts = (log.z - log.params["pivot_height"]) * 5000.0
    assert np.max(np.abs(counts - np.round(counts))) < 1e-6
    assert log.params["counts_per_m"] == 5000.0
    back = read_hop_log(log.path, **log.read_options)
    assert np.allclose(back.z, log.z, atol=1e-9)


def test_synthetic_metres_with_own_column_names(tmp_path):
    """Metres under other column names: the boom encoder's heights, the names in read_options."""
    log = synthesize_hop_log(tmp_path / "m.csv", seed=5, columns=("time_s", "hip"))
    ref = synthesize_hop_log(seed=5)
    assert np.array_equal(log.z, ref.z)
    assert log.read_options == {"time_column": "time_s", "height_column": "hip"}
    back = read_hop_log(log.path, **log.read_options)
    assert np.allclose(back.z, log.z, atol=1e-6)

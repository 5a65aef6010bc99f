"""Segmentation by physics on logs from the independent reference generator (issue 11).

Every case of ``tests/hoplog_reference.py`` (held then released, several drops with hand
lifts, a glitch, ms/mm and encoder-count columns, 500 Hz with jitter and a gap, resting
at the end): the excluded spans are found to 20 ms of the truth, apexes within noise, no
stride spans an excluded part, each drop is its own stride sequence.  Unit errors are
named.  The 40-seed versions are marked slow.
"""
import dataclasses

import hoplog_reference as ref
import numpy as np
import pytest
from segmentation_checks import SPAN_TOL, problems

from slipcas.identification import HopLog, HopLogError, hop_model, read_hop_log
from slipcas.identification.log_io import UnitError
from slipcas.identification.segmentation import Exclusion, segment

RHO0 = ref.ROBOT["rho0"]


def seg_of(name, seed, tmp_path, drops=None):
    path, truth = ref.make_case(name, seed, directory=tmp_path, drops=drops)
    return segment(read_hop_log(path, **truth.read_options), RHO0), truth


def test_reference_generator_agrees_with_the_closed_form_model():
    # two independent implementations of the thesis' stride: solve_ivp vs (4.2) + (4.3)
    (_, _), truth = ref.make_case("held_release", 5, write=False)
    P = ref.ROBOT
    ap, bt = truth.apexes, truth.bottoms
    for i in range(len(ap) - 1):
        r = hop_model.stride(ap[i, 1], P["k"], P["d"], P["m"], P["rho0"], P["m_leg"], P["g"])
        assert r["h_next"] == pytest.approx(ap[i + 1, 1], abs=1e-9)
        assert r["z_bottom"] == pytest.approx(bt[i, 1], abs=1e-9)
        assert r["t_stride"] == pytest.approx(ap[i + 1, 0] - ap[i, 0], abs=1e-8)


@pytest.mark.parametrize("name", ref.CASES)
def test_case_segmented_like_the_truth(name, tmp_path):
    seg, truth = seg_of(name, 0, tmp_path)
    assert problems(seg, truth) == []
    assert len(seg.strides) >= 4 * len(truth.drops)


def test_held_then_released_first_apex_is_the_release(tmp_path):
    seg, truth = seg_of("held_release", 1, tmp_path)
    held = [e for e in seg.excluded if e.kind == "held"]
    assert len(held) == 1 and held[0].reason.startswith(
        "held still (no ballistic motion): filtered speed below 0.03 m/s for ")
    t_rel = truth.drops[0]["t_release"]
    assert abs(held[0].t_end - t_rel) < SPAN_TOL
    first = seg.strides[0]
    assert abs(first.t_apex - t_rel) < 0.005
    assert abs(first.h - truth.drops[0]["h_release"]) < 2 * truth.noise


def test_several_drops_are_separate_sequences(tmp_path):
    seg, truth = seg_of("multi_drop", 2, tmp_path)
    seqs = [s.sequence for s in seg.strides]
    assert sorted(set(seqs)) == [0, 1, 2] and seqs == sorted(seqs)
    lifts = [e for e in seg.excluded if e.kind == "lift"]
    assert len(lifts) == 2
    assert all(e.reason.startswith("hand lift (+") and "not a flight: residuals" in e.reason
               and "limit 2 sd" in e.reason and "free-fit curvature" in e.reason for e in lifts)
    for s0, s1 in zip(seg.strides, seg.strides[1:]):
        if s1.sequence == s0.sequence:
            assert s1.t_apex == s0.t_next  # chained apex to apex within a drop


def test_glitch_is_removed_and_its_stride_dropped(tmp_path):
    seg, truth = seg_of("glitch", 3, tmp_path)
    tg = truth.spans_of("glitch")[0].t_start
    gl = [e for e in seg.excluded if e.kind == "glitch"]
    assert len(gl) == 1 and gl[0].reason.startswith("glitch: 0.11 m jump")
    dropped = [e for e in seg.excluded if e.kind == "stride"]
    assert len(dropped) == 1 and dropped[0].t_start <= tg <= dropped[0].t_end
    assert "contains outlier at t=" in dropped[0].reason
    assert not any(s.t_apex <= tg <= s.t_next for s in seg.strides)
    assert seg.outliers.size == 1


def test_gap_in_stance_drops_that_stride(tmp_path):
    seg, truth = seg_of("gap_in_stance", 1, tmp_path)
    (tg, dur), = truth.gaps
    dropped = [e for e in seg.excluded if e.kind == "stride"]
    assert len(dropped) == 1 and "sample gap in stance" in dropped[0].reason
    assert dropped[0].t_start <= tg <= dropped[0].t_end


def test_resting_at_the_end(tmp_path):
    seg, truth = seg_of("rest_end", 4, tmp_path)
    rest = [e for e in seg.excluded if e.kind == "rest"]
    assert rest[-1].reason.startswith("resting on the leg")
    assert abs(rest[-1].t_end - truth.t[-1]) < SPAN_TOL
    assert seg.strides[-1].t_next < rest[-1].t_start


def test_push_in_flight_is_excluded():
    # a 4 mm push during the second flight: that flight is not ballistic
    (t, z), truth = ref.make_case("held_release", 2, write=False)
    lo, td = truth.liftoffs[1], truth.touchdowns[2]
    tp = lo + 0.3 * (td - lo)
    z = z + 0.004 * np.exp(-0.5 * ((t - tp) / 0.015) ** 2)
    seg = segment(HopLog.from_arrays(t, z, name="push"), RHO0)
    assert not any(s.t_apex - 0.01 <= tp <= s.t_next for s in seg.strides)
    pushed = [e for e in seg.excluded if e.reason.startswith("pushed or not ballistic")]
    assert len(pushed) == 1 and pushed[0].t_start <= tp <= pushed[0].t_end + 0.03
    # the other strides survive; the push breaks the chain: a new sequence after it
    assert [s.sequence for s in seg.strides] == [0, 1, 1, 1]


def test_exclusion_is_a_small_frozen_dataclass():
    e = Exclusion(1.0, 2.0, "held still (no ballistic motion)", "held")
    assert [f.name for f in dataclasses.fields(e)][:3] == ["t_start", "t_end", "reason"]
    with pytest.raises(dataclasses.FrozenInstanceError):
        e.t_start = 0.0


def test_old_signature_still_works(tmp_path):
    path, truth = ref.make_case("held_release", 0, directory=tmp_path)
    seg = segment(read_hop_log(path), RHO0, 30.0, 0.005)
    assert seg.cutoff == 30.0 and len(seg.strides) >= 4
    s = seg.strides[0]
    assert s.i_apex < s.i_next and s.t_touchdown < s.t_bottom < s.t_liftoff


def test_only_held_and_resting_no_stride(tmp_path):
    t = np.arange(0, 2, 1e-3)
    z = np.where(t < 1, 0.35, 0.214) + 2e-4 * np.random.default_rng(0).standard_normal(t.size)
    with pytest.raises(HopLogError) as e:
        segment(HopLog.from_arrays(t, z, name="still"), RHO0)
    assert "no complete stride" in str(e.value) and "held still" in str(e.value)


# ---------------------------------------------------------------- units
@pytest.fixture(scope="module")
def arrays():
    (t, z), _ = ref.make_case("held_release", 1, write=False)
    return t, z


@pytest.mark.parametrize("tf,tu,zf,zu,words", [
    (1e3, "s", 1, "m", "is the time column in ms (read as s)?"),
    (1e6, "s", 1, "m", "is the time column in us (read as s)?"),
    (1, "ms", 1, "m", "is the time column in s (read as ms)?"),
    (1, "s", 1, "mm", "is the height column in m (read as mm)?"),
    (1e3, "s", 1e3, "mm", "is the time column in ms (read as s)?"),
])
def test_unit_error_names_the_unit(arrays, tf, tu, zf, zu, words):
    t, z = arrays
    log = HopLog.from_arrays(t * tf, z * zf, name="rig", time_unit=tu, height_unit=zu)
    with pytest.raises(UnitError) as e:
        segment(log, RHO0)
    msg = str(e.value)
    assert words in msg and "flights curve at" in msg and msg.startswith("rig")


def test_millimetres_read_as_metres(arrays):
    t, z = arrays
    with pytest.raises(UnitError, match=r"is the height column in mm\?"):
        HopLog.from_arrays(t, z * 1e3, height_unit="m")


def test_ms_column_without_unit_in_a_csv(tmp_path, arrays):
    t, z = arrays
    p = tmp_path / "ms.csv"
    p.write_text("time,z\n" + "\n".join(f"{a * 1e3:.4f},{b:.7f}" for a, b in zip(t, z)) + "\n")
    log = read_hop_log(p)  # read as seconds: a "1 Hz" log
    with pytest.raises(UnitError) as e:
        segment(log, RHO0)
    assert str(p) in str(e.value) and "e-06 m/s²" in str(e.value)
    assert "is the time column in ms (read as s)?" in str(e.value)
    seg = segment(read_hop_log(p, time_unit="ms"), RHO0)  # the fix the message names
    assert len(seg.strides) >= 4


def test_curvature_off_without_a_unit_factor(arrays):
    t, z = arrays
    log = HopLog.from_arrays(t, np.round(z * 3500), height_unit="counts", counts_per_m=5000)
    with pytest.raises(UnitError, match="no factor of 1000"):
        segment(log, RHO0 * 0.7)


def test_unit_check_can_be_disabled(arrays):
    t, z = arrays
    log = HopLog.from_arrays(t * 1e3, z)
    with pytest.raises(HopLogError) as e:
        segment(log, RHO0, check=False)
    assert not isinstance(e.value, UnitError)


# ---------------------------------------------------------------- 40 seeds
@pytest.mark.slow
@pytest.mark.parametrize("drops", [None, 4])
@pytest.mark.parametrize("name", ref.CASES)
def test_case_40_seeds(name, drops, tmp_path):
    bad = {}
    for seed in range(40):
        seg, truth = seg_of(name, seed, tmp_path, drops)
        p = problems(seg, truth)
        if p:
            bad[seed] = p
    assert len(bad) <= 1, bad

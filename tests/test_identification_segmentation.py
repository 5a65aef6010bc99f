"""Filtering and segmentation against the synthetic truth (apex and bottom heights)."""
import numpy as np
import pytest

from slipcas.identification import HopLogError, read_hop_log, synthesize_hop_log
from slipcas.identification.segmentation import lowpass, segment
from slipcas.identification.synthetic import height_resolution


def test_filtfilt_is_zero_phase():
    t = np.arange(0, 2, 1e-3)
    x = np.sin(2 * np.pi * 3 * t)
    y = lowpass(t, x, cutoff=30.0)
    mid = slice(200, -200)
    np.testing.assert_allclose(y[mid], x[mid], atol=2e-3)  # no lag, no attenuation at 3 Hz


def test_encoder_resolution():
    # 2048 cpr, x4 decoding, 1:6 pulley, 1.67 m boom
    assert height_resolution() == pytest.approx(2 * np.pi * 1.67 / (2048 * 4 * 6))
    s = synthesize_hop_log(noise=0.0, seed=1)
    steps = np.unique(np.round(np.abs(np.diff(s.z)) / height_resolution(), 6))
    assert np.allclose(steps, np.round(steps), atol=0.02)  # heights move by whole counts


@pytest.mark.parametrize("seed", [3, 4])
def test_apexes_and_bottoms_match_truth(tmp_path, seed):
    s = synthesize_hop_log(tmp_path / "a.csv", seed=seed, m_leg=0.3)
    seg = segment(read_hop_log(s.path), rho0=0.225)
    assert len(seg.strides) >= 5
    for st in seg.strides:
        i = int(np.argmin(np.abs(s.apexes[:, 0] - st.t_apex)))
        j = int(np.argmin(np.abs(s.bottoms[:, 0] - st.t_bottom)))
        assert abs(st.h - s.apexes[i, 1]) < 1e-4
        assert abs(st.h_next - s.apexes[i + 1, 1]) < 1e-4
        assert abs(st.t_apex - s.apexes[i, 0]) < 3e-3
        assert abs(st.z_bottom - s.bottoms[j, 1]) < 3e-4
        assert abs(st.t_bottom - s.bottoms[j, 0]) < 3e-3


def test_sample_rate_too_low(tmp_path):
    s = synthesize_hop_log(tmp_path / "slow.csv", sample_rate=60.0, seed=1)
    log = read_hop_log(s.path)
    with pytest.raises(HopLogError) as e:
        segment(log, rho0=0.225)
    assert "sample rate" in e.value.reason and "too low to resolve stance" in e.value.reason
    assert e.value.row is not None and e.value.path == str(s.path)


def test_no_complete_stride(tmp_path):
    s = synthesize_hop_log(seed=2)
    first_td = np.flatnonzero(s.z_true < 0.225)[0]
    keep = slice(0, first_td + 60)  # throw and first stance only: no second apex
    p = tmp_path / "short.csv"
    p.write_text("time [s],z [m]\n" + "\n".join(f"{a},{b}" for a, b in zip(s.t[keep], s.z[keep])))
    with pytest.raises(HopLogError) as e:
        segment(read_hop_log(p), rho0=0.225)
    assert "no complete stride" in str(e.value)


def test_apex_below_rho0(tmp_path):
    s = synthesize_hop_log(tmp_path / "a.csv", seed=5)
    with pytest.raises(HopLogError) as e:
        segment(read_hop_log(s.path), rho0=0.60)
    assert "apex below rho0" in e.value.reason and e.value.row is not None

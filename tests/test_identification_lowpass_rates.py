"""The segmentation's low-pass filter is stable at any sample rate (issue 28, item 5, the
filter part): second-order sections. In transfer-function form (b, a) a 4th-order
Butterworth at 30 Hz sampled at 1 MHz or 3.6 MHz has poles within 1e-4 of the unit circle
and its coefficients cancel to rounding noise: the output was garbage or NaN.

Checked against the closed form: a zero-phase (forward-backward) Butterworth of order n
passes a sine of frequency f with gain 1 / (1 + (f/fc)**(2n)) and no phase shift."""
import numpy as np
import pytest

from slipcas.identification.segmentation import lowpass


@pytest.mark.parametrize("rate", [1e3, 1e5, 1e6, 3.6e6])
def test_a_slow_sine_passes_with_the_closed_form_gain_at_any_rate(rate):
    f, fc, n = 4.0, 30.0, 4
    t = np.arange(0.0, 0.75, 1.0 / rate)
    x = 0.05 * np.sin(2 * np.pi * f * t) + 0.3
    y = lowpass(t, x, cutoff=fc, order=n)
    assert np.all(np.isfinite(y))
    gain = 1.0 / (1.0 + (f / fc) ** (2 * n))
    mid = slice(len(t) // 4, 3 * len(t) // 4)  # away from the edges' transients
    expected = 0.3 + gain * 0.05 * np.sin(2 * np.pi * f * t[mid])
    assert np.max(np.abs(y[mid] - expected)) < 2e-4


@pytest.mark.parametrize("rate", [1e3, 3.6e6])
def test_noise_above_the_cutoff_is_removed_at_any_rate(rate):
    rng = np.random.default_rng(0)
    t = np.arange(0.0, 0.5, 1.0 / rate)
    x = 1e-3 * rng.standard_normal(t.size)
    y = lowpass(t, x, cutoff=30.0)
    # white noise of std s through a 30 Hz low-pass keeps about s * sqrt(2 * 30 / rate)
    # (away from the edges, where the filter starts from the first samples)
    mid = y[len(y) // 4: 3 * len(y) // 4]
    assert np.all(np.isfinite(y)) and np.std(mid) < 1e-3 * np.sqrt(2 * 30.0 / rate) * 3

"""The adaptive example runs headless and writes a PNG; its printed strides show the
estimate following the leg's softening (true k 4800 -> 0.875 * 4800 = 4200 N/m at stride
10, d 9 -> 7.875 N s/m) and the apex returning to the 0.30 m, 1.5 m/s goal."""
import re

import numpy as np
import pytest
from _examples import PNG_MAGIC, run_example

STRIDE = re.compile(r"^stride +(\d+) t= *\S+ s  z=(\S+) m  ydot=(\S+) m/s  k_hat= *(\S+) N/m  d_hat= *(\S+) "
                    r"N s/m  \(true (\S+), (\S+)\)", re.MULTILINE)


@pytest.mark.slow  # kept out of the fast suite's 3 minutes; python -m pytest -m slow runs it
def test_adaptive_example_tracks_the_softened_leg(tmp_path, capsys, monkeypatch, tdslip):
    import slipcas

    # the example's slipcas.TdSlip() is the session's default TdSlip (its Functions built once)
    monkeypatch.setattr(slipcas, "TdSlip", lambda: tdslip)
    out = tmp_path / "adaptive.png"
    code, printed = run_example("adaptive_custom_plant", str(out), capsys=capsys)
    assert code == 0 and printed.splitlines()[-1] == "OK", printed[-3000:]
    assert out.read_bytes()[:8] == PNG_MAGIC
    rows = np.array([[float(v) for v in m] for m in STRIDE.findall(printed)])
    assert rows.shape == (26, 7)
    n, z, ydot, k_hat, d_hat, k_true, d_true = rows.T
    np.testing.assert_array_equal(n, np.arange(26))
    np.testing.assert_array_equal(k_true, np.where(n < 10, 4800.0, 4200.0))
    np.testing.assert_allclose(d_true, np.where(n < 10, 9.0, 7.875), atol=5e-4)
    # the estimate starts 20 % high and ends on the softened leg (printed with 2 / 3 decimals)
    assert 4800.0 < k_hat[0] < 1.2 * 4800.0 and abs(k_hat[-1] - 4200.0) < 0.05 and abs(d_hat[-1] - 7.875) < 1e-3
    # right before the change the estimate had found the stiff leg; right after it is off
    assert abs(k_hat[9] - 4800.0) / 4800.0 < 1e-3 and abs(k_hat[10] - 4200.0) / 4200.0 > 1e-3
    assert abs(z[-1] - 0.30) < 1e-5 and abs(ydot[-1] - 1.5) < 2e-5  # the goal, printed with 5 decimals
    final = re.search(r"final errors: SSE_a=(\S+) %  SSE_k=(\S+) %  SSE_d=(\S+) %", printed)
    assert final and max(float(v) for v in final.groups()) <= 0.01

"""The identification example runs headless, writes its two PNGs, and the parameters it
prints are those of the thesis robot (Table 4.2, typed here, not taken from the package):
the shipped drop-test logs were generated with them."""
import re

import numpy as np
import pytest
from _examples import PNG_MAGIC, run_example

#: thesis Table 4.2: k (N/m), d (N s/m), m (kg)
THESIS = {"k": 2350.0, "d": 6.09, "m": 2.58}
#: the fits land within 0.25 % (apex + bottom: 0.12 / 0.16 / 0.09 %, raw log 0.16 / 0.25 /
#: 0.13 %); the example itself demands 2 %; 1 % leaves room for solver changes and still fails
#: on a wrong model, unit or log reader
REL_TOL = 0.01
ROW = re.compile(r"^  (k|d|m) +(\S+) +(\S+) +\[(\S+), (\S+)\]", re.MULTILINE)


@pytest.mark.slow  # kept out of the fast suite's 3 minutes; python -m pytest -m slow runs it
def test_example_identifies_the_thesis_robot(tmp_path, capsys):
    out = tmp_path / "hops.png"
    code, printed = run_example("identify_hops", str(out), capsys=capsys)
    assert code == 0 and printed.splitlines()[-1] == "OK", printed[-3000:]
    for png in (out, tmp_path / "hops_overview.png"):
        assert png.read_bytes()[:8] == PNG_MAGIC
    rows = ROW.findall(printed)
    assert len(rows) == 6, rows  # apex-only fit, then apex + bottom
    apex = {name: [float(v) for v in vals] for name, *vals in rows[:3]}
    full = {name: [float(v) for v in vals] for name, *vals in rows[3:]}
    for name, truth in THESIS.items():
        est, _, lo, hi = full[name]
        assert abs(est - truth) / truth < REL_TOL, (name, est)
        assert lo <= truth <= hi, (name, lo, hi)
    # apex heights alone determine the mass far less precisely (thesis Table 4.1 vs 4.2)
    assert apex["m"][1] > 4 * full["m"][1]
    raw = re.search(r"raw log: k = (\S+) N/m, d = (\S+) N s/m, m = (\S+) kg", printed)
    assert raw, printed[-2000:]
    np.testing.assert_allclose([float(v) for v in raw.groups()], list(THESIS.values()), rtol=REL_TOL)
    assert re.search(r"^\d+ strides in 3 drops", printed, re.MULTILINE)

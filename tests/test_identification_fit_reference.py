"""identify() on raw logs of the independent reference generator (tests/hoplog_reference.py:
solve_ivp hop with the stopper collision, sampled, noised and quantised like a logger),
one set per case of issue 11.

A *set* is ``N_LOGS`` logs of one case (different seeds), fitted together with the true
leg mass given, as an engineer fits the drops of one session.  Must show: k, d, m within
2 % of the truth and 95 % intervals covering the truth in >= 90 % of 40 seeded sets
(``-m slow``, prints the coverage counts); the default run checks one set per case.
"""
import sys
from pathlib import Path

import numpy as np
import pytest

from slipcas.identification import identify

sys.path.insert(0, str(Path(__file__).parent))
from hoplog_reference import CASES, ROBOT, make_case  # noqa: E402

TRUTH = np.array([ROBOT["k"], ROBOT["d"], ROBOT["m"]])
N_LOGS = 4
REPS = 40
#: cases whose point is the file format: read from CSV with the case's read options
FILE_CASES = ("ms_mm", "counts")


def fit_set(name: str, rep: int, n_logs: int = N_LOGS, directory=None):
    logs, opts = [], {}
    for j in range(n_logs):
        seed = 1000 * rep + j
        if name in FILE_CASES:
            path, truth = make_case(name, seed, directory=directory)
            logs.append(path)
            opts = truth.read_options
        else:
            (t, z), _ = make_case(name, seed, write=False)
            logs.append((t, z))
    return identify(logs, rho0=ROBOT["rho0"], m_leg=ROBOT["m_leg"], g=ROBOT["g"], **opts)


def check(res):
    err = res.theta / TRUTH - 1
    covered = (res.ci95[:, 0] <= TRUTH) & (TRUTH <= res.ci95[:, 1])
    return err, covered


@pytest.mark.parametrize("name", CASES)
def test_one_set_per_case(name, tmp_path):
    res = fit_set(name, rep=0, n_logs=2, directory=tmp_path)
    err, covered = check(res)
    assert res.identified, res.summary()
    assert np.all(np.abs(err) < 0.02), (name, err, res.summary())
    assert covered.all(), (name, res.ci95, res.summary())
    # what the heights determine, with intervals that cover the truth as well
    kappa = ROBOT["k"] / ROBOT["m"]
    _, _, lo, hi = res.ratios["k/m"]
    assert lo <= kappa <= hi


@pytest.mark.slow
@pytest.mark.parametrize("name", CASES)
def test_coverage_over_40_sets(name, tmp_path):
    errs, cover, ident = [], [], 0
    for rep in range(REPS):
        res = fit_set(name, rep, directory=tmp_path)
        e, c = check(res)
        errs.append(e)
        cover.append(c)
        ident += res.identified
    errs, cover = np.array(errs), np.array(cover)
    counts = cover.sum(0)
    print(f"\n{name}: {REPS} sets of {N_LOGS} logs; identified {ident}/{REPS}; "
          f"95 % intervals cover k {counts[0]}/{REPS}, d {counts[1]}/{REPS}, "
          f"m {counts[2]}/{REPS}; max |error| k, d, m "
          f"{np.round(100 * np.abs(errs).max(0), 2)} %; mean error "
          f"{np.round(100 * errs.mean(0), 2)} %, sd {np.round(100 * errs.std(0), 2)} %")
    assert ident == REPS
    assert np.all(np.abs(errs) < 0.02)
    assert np.all(counts >= 0.9 * REPS), counts

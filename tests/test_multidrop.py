"""Several drops in one log, each ended by a hand catch and followed by a hand lift.

The logs come from ``tests/_multidrop_log.py`` (hops by ``solve_ivp`` with events, hand
motion in closed form), not from the package.  Every complete stride (apex -> stance ->
apex) beside a catch or a release is kept with its true apex; only the hand spans are
excluded, each with its reason; one drop and two drops of the same rig identify alike.
"""
import math

import numpy as np
import pytest
from _multidrop_log import CATCHES, apex_tolerance, build_multidrop
from segmentation_checks import SPAN_TOL

from slipcas.identification import HopLog, identify
from slipcas.identification.segmentation import segment

RHO0 = 0.225
M_LEG = 0.3
HAND = ("held", "lift", "motion")


def _segment(truth):
    return segment(HopLog.from_arrays(truth.t, truth.z, name="multidrop.csv"), RHO0)


def _stride_problems(seg, truth):
    tol = apex_tolerance(truth)
    bad = []
    for t0, h0, t1, h1 in truth.strides:
        hit = [s for s in seg.strides if abs(s.t_apex - t0) < 0.005 and abs(s.t_next - t1) < 0.005]
        if len(hit) != 1:
            bad.append(f"true stride {t0:.3f}-{t1:.3f} s found {len(hit)} times")
        elif abs(hit[0].h - h0) > tol or abs(hit[0].h_next - h1) > tol:
            bad.append(f"stride {t0:.3f}-{t1:.3f} s: apexes {1e3 * (hit[0].h - h0):+.3f}, "
                       f"{1e3 * (hit[0].h_next - h1):+.3f} mm from the truth (tol {1e3 * tol:.2f})")
    if len(seg.strides) != len(truth.strides):
        bad.append(f"{len(seg.strides)} strides kept, {len(truth.strides)} true")
    return bad


@pytest.fixture(scope="module")
def five_drops():
    truth = build_multidrop(catches=("hold", "move", "midflight", "hold", "move"), strides=4, seed=3)
    return truth, _segment(truth)


def test_generator_hand_spans_are_hand_motion_above_the_leg(five_drops):
    # the test data are what they claim: 5 x 4 strides, each hand span stays above rho0
    # (no hand motion looks like a stance) and is not free fall (it rises to a release)
    truth, _ = five_drops
    assert truth.strides.shape == (20, 4)
    assert len(truth.lifts) == 5 and [k for *_, k in truth.lifts] == ["hold", "move", "midflight",
                                                                     "hold", "move"]
    for t_c, t_r, _ in truth.lifts:
        z = truth.z[(truth.t > t_c) & (truth.t < t_r)]
        assert z.min() > RHO0 + 0.005
        assert z[-1] - z.min() > 0.2  # lifted by hand to the next release height
    with pytest.raises(ValueError, match="catch 'throw'"):
        build_multidrop(catches=("throw",))


def test_five_drops_of_four_strides_keep_all_twenty(five_drops):
    truth, seg = five_drops
    assert _stride_problems(seg, truth) == []
    assert seg.n_sequences == 5


def test_each_hand_span_is_excluded_with_its_reason(five_drops):
    truth, seg = five_drops
    for t_c, t_r, kind in truth.lifts:
        parts = [e for e in seg.excluded if e.t_start < t_r and e.t_end > t_c]
        assert parts and all(e.kind in HAND for e in parts), (kind, parts)
        # the parts cover the hand span from the catch to the release (or the log's end)
        assert parts[0].t_start <= t_c + SPAN_TOL and parts[-1].t_end >= t_r - SPAN_TOL, (kind, parts)
        for a, b in zip(parts[:-1], parts[1:]):
            assert b.t_start - a.t_end < SPAN_TOL
        lifts = [e for e in parts if e.kind == "lift"]
        assert lifts, (kind, parts)
        assert all("hand lift" in e.reason and "curvature" in e.reason and "mm)" in e.reason
                   for e in lifts)
        # no stride reaches into the hand span
        for s in seg.strides:
            assert s.t_next <= t_c + 1e-9 or s.t_apex >= t_r - SPAN_TOL, (kind, s)


def test_pickup_from_the_leg_keeps_the_stride_before():
    # picked up at the bottom of the stance after the last counted apex
    truth = build_multidrop(catches=("ground", "ground"), strides=3, seed=5)
    assert _stride_problems(_segment(truth), truth) == []


@pytest.mark.slow
@pytest.mark.parametrize("kind", CATCHES)
def test_the_stride_before_each_kind_of_catch_is_kept(kind):
    truth = build_multidrop(catches=(kind, kind), strides=3, seed=5)
    assert _stride_problems(_segment(truth), truth) == []


def test_one_and_two_drops_of_one_rig_agree_within_their_intervals():
    one = build_multidrop(catches=("hold",), seed=11)
    two = build_multidrop(catches=("hold", "move"), seed=12)
    r1, r2 = (identify([HopLog.from_arrays(tr.t, tr.z, name=f"drops{i}.csv")], rho0=RHO0,
                       m_leg=M_LEG) for i, tr in ((1, one), (2, two)))
    assert (len(r1.strides), len(r2.strides)) == (4, 8)
    for i, name in enumerate(("k", "d", "m")):
        a, b = r1.theta[i], r2.theta[i]
        se = math.hypot(r1.stderr[i], r2.stderr[i])
        assert abs(a - b) < 1.96 * se, f"{name}: {a:.4g} vs {b:.4g}, 95 % of the difference {1.96 * se:.3g}"
        # and each estimate lies within the other's 95 % interval
        assert r1.ci95[i][0] <= b <= r1.ci95[i][1] or r2.ci95[i][0] <= a <= r2.ci95[i][1], name


@pytest.mark.parametrize("seed, rate", [
    (1, 500.0),
    *[pytest.param(s, 500.0, marks=pytest.mark.slow) for s in (0, 2, 3, 4)]])
@pytest.mark.parametrize("stamp", ["millis", "rounded"])
def test_integer_millisecond_stamps_keep_all_strides(seed, rate, stamp):
    """A logger writing millis() (truncated) or rounded milliseconds: the fast release
    flights must still pass the flight tests (their timing scatter is modelled), so every
    stride beside a hand lift is kept (without the model 13-19 of the 20 were). The loop's
    jitter (0.1 ms) never puts two samples into one millisecond: duplicate stamps are an
    error of the log reader."""
    truth = build_multidrop(seed=seed, rate=rate, jitter=1e-4)
    truth.t = (np.floor if stamp == "millis" else np.round)(truth.t * 1e3) / 1e3
    assert _stride_problems(_segment(truth), truth) == []


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("rate, jitter", [(1000.0, 0.0), (500.0, 5e-5)])
def test_five_drops_many_seeds(seed, rate, jitter):
    truth = build_multidrop(seed=100 + seed, rate=rate, jitter=jitter)
    seg = _segment(truth)
    assert _stride_problems(seg, truth) == []
    assert seg.n_sequences == 5

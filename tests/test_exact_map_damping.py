"""The exact map finds the *first* root of its event functions under heavy (still
underdamped) damping: a damping sweep against the independent scipy reference, and the
reproducers of issue 12, point 2."""
import math
from collections import Counter

import numpy as np
import pytest

import slipcas
from slipcas.errors import Status
from slipcas.maps.reference import reference_stride

#: a stride that fails in both must fail for the same reason class
_REASON_CLASS = {
    Status.INVALID_ARGUMENT: "argument",
    Status.APEX_BELOW_TOUCHDOWN: "touchdown",
    Status.NO_COMPRESSION: "touchdown",
    Status.NO_BOTTOM: "bottom",
    Status.NO_LIFTOFF: "liftoff",
    Status.HIP_HITS_GROUND: "fall",
    Status.LEG_ANGLE_OUT_OF_RANGE: "fall",
    Status.NO_NEXT_APEX: "next apex",
    Status.SOLVER_FAILED: "solver",
}
if hasattr(Status, "OVERDAMPED"):
    _REASON_CLASS[Status.OVERDAMPED] = "liftoff"

#: apex states (z, ydot) and fixed settings per model (Table 3.1 / 3.3)
SETTINGS = {
    "slip": dict(k=1400.0, apex=[(1.25, 1.25), (1.5, 2.0), (1.75, 2.75)], theta=(-0.45, 0.0),
                 u=lambda th: [th, 0.97, 1.0]),
    "tdslip": dict(k=4800.0, apex=[(0.25, 1.2), (0.3, 1.5), (0.35, 1.8)], theta=(-0.5, -0.05),
                   u=lambda th: [th, 5.0, 0.06]),
}


def sweep_cases(model, zetas, n_theta, apex_index):
    s = SETTINGS[model.name]
    for zeta in zetas:
        d = 2 * zeta * math.sqrt(s["k"] * model.m)
        for th in np.linspace(*s["theta"], n_theta):
            for i in apex_index:
                yield list(s["apex"][i]), s["u"](float(th)), [s["k"], d]


def reference_status(model, X, u, p):
    try:
        return 0, reference_stride(model, X, u, p)
    except slipcas.StepError as e:
        return int(e.status), None


def run_sweep(model, zetas, n_theta, apex_index):
    f = model.exact_map()
    counts = Counter()
    problems = []
    worst = 0.0
    for X, u, p in sweep_cases(model, zetas, n_theta, apex_index):
        rs, ref = reference_status(model, X, u, p)
        r = f(X=X, u=u, p=p)
        ms = int(r["status"])
        if rs == 0 and ms == 0:
            err = float(np.max(np.abs(np.ravel(r["X_next"]) - ref.X_next) / np.abs(ref.X_next)))
            worst = max(worst, err)
            if err > 1e-8:
                counts["mismatch"] += 1
                problems.append((X, u, p, "error", err))
            else:
                counts["valid in both"] += 1
        elif rs != 0 and ms != 0:
            if _REASON_CLASS[Status(rs)] == _REASON_CLASS[Status(ms)]:
                counts["fail in both"] += 1
            else:
                counts["mismatch"] += 1
                problems.append((X, u, p, "reason", Status(rs).name, Status(ms).name))
        else:
            counts["mismatch"] += 1
            problems.append((X, u, p, "validity", rs, ms))
    print(f"\n{model.name}: {dict(counts)}, worst relative error {worst:.2e}")
    for pr in problems[:10]:
        print("  ", pr)
    return counts, problems


@pytest.mark.parametrize("name", ["slip", "tdslip"])
def test_damping_sweep_subset_agrees_with_reference(request, name):
    model = request.getfixturevalue(name)  # the session's models: their maps are built once
    counts, problems = run_sweep(model, [0.0, 0.3, 0.6, 0.67, 0.75, 0.85, 0.95], 5, [1])
    assert not problems
    assert counts["valid in both"] >= 10


@pytest.mark.slow
@pytest.mark.parametrize("name", ["slip", "tdslip"])
def test_damping_sweep_full_agrees_with_reference(request, name):
    """Damping ratio 0 .. 0.95 (20 values) x 20 touchdown angles x 3 apex states."""
    model = request.getfixturevalue(name)
    counts, problems = run_sweep(model, np.linspace(0.0, 0.95, 20), 20, [0, 1, 2])
    assert sum(counts.values()) == 1200
    assert not problems


@pytest.mark.parametrize("d", [45.0, 50.0, 54.0, 57.0, 60.0])
def test_issue_stride_under_heavy_damping_completes(slip, d):
    """Issue 12: d = 50 (damping ratio 0.67) raised NoLiftoff, d = 57 too while 54 worked."""
    X, u, p = [1.5, 2.0], [-0.2, 0.97, 1.0], [1400.0, d]
    ref = reference_stride(slip, X, u, p)
    np.testing.assert_allclose(slip.step(X, u, p), ref.X_next, rtol=1e-8)
    r = slip.exact_map()(X=X, u=u, p=p)
    assert abs(float(r["t_lo"]) - ref.t_lo) < 1e-8


def test_leg_that_stops_extending_without_liftoff_is_overdamped(tdslip):
    """Damping ratio 0.85: the leg force never vanishes while the leg extends; the leg
    stops extending (rho_d dips to -1e-4 m/s between nodes) before the body vaults over
    the toe. Its own status, and the reference says the same."""
    X, u, p = [0.25, 1.2], [-0.45263157894736844, 5.0, 0.06], [4800.0, 235.55890982936734]
    r = tdslip.exact_map()(X=X, u=u, p=p)
    assert int(r["status"]) == Status.OVERDAMPED == 11
    with pytest.raises(slipcas.Overdamped) as info:
        tdslip.step(X, u, p)
    assert isinstance(info.value, slipcas.StepError)
    assert reference_status(tdslip, X, u, p)[0] == Status.OVERDAMPED


@pytest.mark.parametrize("zeta", [1.0, 1.5])
def test_overdamped_damping_ratio_agrees_with_reference(slip, zeta):
    """Damping ratio >= 1: the leg creeps, the body vaults over the toe and lifts off
    falling (no next apex) -- or, with a pre-loaded leg, completes: as the reference."""
    X = [1.5, 2.0]
    for u in ([-0.2, 1.0, 1.0], [-0.2, 0.97, 1.0]):
        p = [1400.0, 2 * zeta * math.sqrt(1400.0)]
        rs, ref = reference_status(slip, X, u, p)
        r = slip.exact_map()(X=X, u=u, p=p)
        assert int(r["status"]) == rs
        if rs == 0:
            np.testing.assert_allclose(np.ravel(r["X_next"]), ref.X_next, rtol=1e-8)


def test_fall_just_before_liftoff_is_a_fall(tdslip):
    """The leg angle passes -pi/2 between the last node and the event: it used to be
    reported as NoNextApex (the refined event state was never checked)."""
    X = [0.3863401654325814, 1.4716648944510404]
    u = [-0.9984529708325751, 3.005971077057625, 0.12360808096215206]
    p = [4229.25574211211, 66.85663675985776]
    rs, _ = reference_status(tdslip, X, u, p)
    assert _REASON_CLASS[Status(rs)] == "fall"
    r = tdslip.exact_map()(X=X, u=u, p=p)
    assert _REASON_CLASS[Status(int(r["status"]))] == "fall"
    with pytest.raises((slipcas.HipHitsGround, slipcas.LegAngleOutOfRange)):
        tdslip.step(X, u, p)


@pytest.mark.parametrize(
    "X,u,p",
    [
        ([0.22269779285180505, 0.2329737884857721], [-0.1431749183700327, 0.838825577168476, 0.11069436844564387],
         [4640.599144737917, 5.974170710609838]),
        ([0.21111421318608178, 0.1301791112210664], [-0.3532135866493683, 6.194001706737061, 0.13308392830581553],
         [4593.409108143552, 9.929495596399008]),
    ],
    ids=["t_lo-negative", "t_lo-nan"],
)
def test_just_above_touchdown_height_status_matches_reference(tdslip, X, u, p):
    """Apex 1e-12 .. 1e-6 m above the touchdown height (little energy): the map
    reported NoLiftoff with a negative or NaN liftoff time where the leg rebounds
    without lifting off; both now report the stopped extension."""
    rs, _ = reference_status(tdslip, X, u, p)
    r = tdslip.exact_map()(X=X, u=u, p=p)
    assert int(r["status"]) == rs == Status.OVERDAMPED
    assert float(r["t_b"]) > 0


@pytest.mark.parametrize("name", ["slip", "tdslip"])
def test_looped_map_reports_the_same_statuses(request, name):
    """The looped construction (exported to C by default) lays out the torque parts
    differently (an empty part repeats the start node): same statuses and numbers."""
    model = request.getfixturevalue(name)
    fu, fl = model.exact_map(), model.exact_map(looped=True)
    X, u, p = [0.27355165, 1.39187079], [-0.27276525, 2.36194128, 0.04159899], [5159.85543127, 9.08481767]
    cases = list(sweep_cases(model, [0.0, 0.6, 0.95], 4, [0, 2])) + ([(X, u, p)] if name == "tdslip" else [])
    for X, u, p in cases:
        ru, rl = fu(X=X, u=u, p=p), fl(X=X, u=u, p=p)
        assert int(ru["status"]) == int(rl["status"]), (X, u, p)
        if int(ru["status"]) == 0:
            np.testing.assert_allclose(np.ravel(rl["X_next"]), np.ravel(ru["X_next"]), rtol=1e-12)

"""The exact map against the independent scipy reference (Cartesian DOP853, 1e-12)."""
import numpy as np
import pytest

import slipcas
from slipcas.maps.reference import reference_stride
from slipcas.models.sampling import random_stride


def _draws(model, n, seed):
    """n strides over the Table 3.1 / 3.3 ranges that the *reference* completes."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        X, u, p = random_stride(model, rng)
        try:
            out.append((X, u, p, reference_stride(model, X, u, p)))
        except slipcas.StepError:
            continue
    return out


@pytest.mark.parametrize("model", [slipcas.Slip(), slipcas.TdSlip()], ids=["slip", "tdslip"])
def test_exact_map_matches_scipy_reference(model):
    f = model.exact_map()
    worst_X, worst_t = 0.0, 0.0
    for X, u, p, ref in _draws(model, 200, seed=11):
        r = f(X=X, u=u, p=p)
        assert int(r["status"]) == 0, (X, u, p)
        Xn = np.asarray(r["X_next"]).ravel()
        worst_X = max(worst_X, np.max(np.abs(Xn - ref.X_next) / np.abs(ref.X_next)))
        worst_t = max(worst_t, abs(float(r["t_lo"]) - ref.t_lo), abs(float(r["t_b"]) - ref.t_b),
                      abs(float(r["t_stride"]) - ref.t_stride))
        np.testing.assert_allclose(np.asarray(r["x_lo"]).ravel()[:4], ref.x_lo, rtol=1e-8, atol=1e-9)
        np.testing.assert_allclose(float(r["x_lo"][4]), ref.E_damp, rtol=1e-7, atol=1e-9)
        np.testing.assert_allclose(float(r["x_lo"][5]), ref.W_hip, rtol=1e-7, atol=1e-9)
    assert worst_X <= 1e-9
    assert worst_t <= 1e-9


def test_torque_ramp_ending_before_and_after_liftoff(tdslip):
    """The ramp's kink is a node in either order (t_f inside compression,
    inside decompression, after liftoff)."""
    X, p = [0.3, 1.5], [5000.0, 8.0]
    f = tdslip.exact_map()
    t_lo_seen = []
    for t_f in (0.02, 0.06, 0.2):
        u = [-0.3, 4.0, t_f]
        ref = reference_stride(tdslip, X, u, p)
        r = f(X=X, u=u, p=p)
        np.testing.assert_allclose(np.asarray(r["X_next"]).ravel(), ref.X_next, rtol=1e-10)
        t_lo_seen.append((t_f, ref.t_b, ref.t_lo))
    assert t_lo_seen[0][0] < t_lo_seen[0][1]  # ends in compression
    assert t_lo_seen[1][1] < t_lo_seen[1][0] < t_lo_seen[1][2]  # ends in decompression
    assert t_lo_seen[2][0] > t_lo_seen[2][2]  # after liftoff


def test_step_returns_next_apex(slip):
    X, u, p = [1.5, 2.0], [-0.2, 0.98, 1.0], [1500.0, 8.0]
    Xn = slip.step(X, u, p)
    assert isinstance(Xn, np.ndarray) and Xn.shape == (2,)
    np.testing.assert_allclose(Xn, reference_stride(slip, X, u, p).X_next, rtol=1e-10)


def test_map_is_built_once_and_has_named_io(slip):
    f = slip.exact_map()
    assert f is slip.exact_map()
    assert f.name_in() == ["X", "u", "p"]
    assert f.name_out()[0] == "X_next"
    assert {"t_td", "t_b", "t_lo", "x_b", "x_lo", "valid", "status"} <= set(f.name_out())


def test_trajectory_matches_reference_and_is_continuous(tdslip):
    X, u, p = [0.3, 1.5], [-0.3, 3.0, 0.05], [5000.0, 8.0]
    tr = tdslip.trajectory(X, u, p)
    ref = reference_stride(tdslip, X, u, p, dense=True)
    assert np.all(np.diff(tr["t"]) > 0)
    st = tr["phase"] == "stance"
    # stance samples against the reference's dense output at the same stance times
    t_rel = tr["t"][st] - tr["t_td"]
    z_ref = np.interp(t_rel, ref.stance["t"], ref.stance["z"])
    assert np.max(np.abs(tr["z"][st] - z_ref)) < 1e-5  # interpolation of the reference limits this
    # continuity of position across the phase boundaries, ends at the next apex
    assert np.max(np.abs(np.diff(tr["z"]))) < 0.01
    np.testing.assert_allclose(tr["z"][-1], ref.X_next[0], rtol=1e-9)
    np.testing.assert_allclose(tr["zdot"][-1], 0.0, atol=1e-9)


@pytest.mark.parametrize("model", [slipcas.Slip(), slipcas.TdSlip()], ids=["slip", "tdslip"])
def test_looped_construction_gives_the_same_map_and_jacobian(model):
    import casadi as ca

    from slipcas.models.sampling import valid_strides

    fu, fl = model.exact_map(), model.exact_map(looped=True)
    X, u, p = ca.MX.sym("X", 2), ca.MX.sym("u", 3), ca.MX.sym("p", 2)
    Ju = ca.Function("Ju", [X, u, p], [ca.jacobian(fu(X, u, p)[0], p)])
    Jl = ca.Function("Jl", [X, u, p], [ca.jacobian(fl(X, u, p)[0], p)])
    for case in valid_strides(model, 10, seed=3):
        np.testing.assert_allclose(np.asarray(fl(*case)[0]), np.asarray(fu(*case)[0]), rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(np.asarray(Jl(*case)), np.asarray(Ju(*case)), rtol=1e-11, atol=1e-13)


@pytest.mark.parametrize("model", [slipcas.Slip(), slipcas.TdSlip()], ids=["slip", "tdslip"])
@pytest.mark.parametrize("looped", [pytest.param(False, marks=pytest.mark.slow), True], ids=["unrolled", "looped"])
def test_map_without_energy_is_the_map_to_the_last_bit(model, looped):
    """``energy=False`` (what the Jacobians, the deadbeat and the study's plant are built
    on) drops the two energy integrals and nothing else: every other output equal bit for
    bit to the full map's, rows 4 and 5 of the stance states 0, on valid and failing
    strides; and the Jacobian of ``ReturnMap`` (built on it) equals AD of the full map."""
    import casadi as ca

    from slipcas.models.sampling import valid_strides

    full, lean = model.exact_map(looped=looped), model.exact_map(looped=looped, energy=False)
    assert lean is model.exact_map(looped=looped, energy=False) and lean is not full
    cases = valid_strides(model, 8, seed=4)
    X0, u0, p0 = cases[0]
    cases += [(np.array([0.01, X0[1]]), u0, p0), (X0, u0, np.array([p0[0], 1e5]))]  # fall, overdamped
    for case in cases:
        a, b = full(*case), lean(*case)
        for name, va, vb in zip(full.name_out(), a, b):
            va, vb = np.asarray(va.full()), np.asarray(vb.full())
            if name in ("x_td", "x_b", "x_lo"):
                np.testing.assert_array_equal(vb[4:], 0.0)
                va, vb = va[:4], vb[:4]
            np.testing.assert_array_equal(va, vb, err_msg=name)
    X, u, p = ca.MX.sym("X", 2), ca.MX.sym("u", 3), ca.MX.sym("p", 2)
    J_full = ca.Function("J_full", [X, u, p], [ca.jacobian(full(X, u, p)[0], ca.vertcat(X, u, p))])
    jac = model.map("exact", looped=looped).jacobian()
    for case in cases[:4]:
        out = jac(*case)
        np.testing.assert_allclose(np.hstack([np.asarray(o.full()) for o in out[1:4]]), np.asarray(J_full(*case)),
                                   rtol=1e-11, atol=1e-13)


@pytest.mark.parametrize("bad", [0, 1, None, "no"])
def test_energy_option_must_be_a_bool(slip, bad):
    with pytest.raises(slipcas.ArgumentError, match="energy must be True or False"):
        slip.exact_map(energy=bad)


@pytest.mark.parametrize("steps", [1, 2, 5, 8, 16])
def test_split_schedule_shares_the_steps_and_puts_a_node_on_the_kink(tdslip, steps):
    """A segment split at the torque's end (TD-SLIP) takes ``steps`` steps in all (two for a
    single step), each part's steps equal, one node exactly on the switch, the first part
    ``round(steps * share)`` steps (1 .. steps-1), the torque on before and off after; for
    either sign of the duration (closing segments step backwards)."""
    import casadi as ca

    from slipcas.maps.exact import split_schedule, split_steps

    t0, T, u = ca.SX.sym("t0"), ca.SX.sym("T"), ca.SX.sym("u", 3)
    t_rows, h_rows, on_rows, times = split_schedule(tdslip, t0, T, u, steps)
    f = ca.Function("plan", [t0, T, u], [ca.vertcat(*t_rows), ca.vertcat(*h_rows), ca.vertcat(*on_rows),
                                         ca.vertcat(*times)])
    rng = np.random.default_rng(steps)
    for _ in range(50):
        start, dur = rng.uniform(0, 0.1), rng.choice([-1, 1]) * rng.uniform(1e-4, 0.2)
        share = rng.uniform(0.001, 0.999)
        t_sw = start + share * dur
        t_i, h_i, on_i, nodes = (np.asarray(v).ravel() for v in f(start, dur, [0.0, 1.0, t_sw]))
        n = 2 if steps == 1 else steps
        assert split_steps(steps) == n and len(h_i) == n and len(nodes) == n + 1
        np.testing.assert_allclose(nodes[[0, -1]], [start, start + dur], rtol=0, atol=1e-15)
        np.testing.assert_allclose(np.sum(h_i), dur, rtol=1e-13)
        np.testing.assert_allclose(nodes[1:], t_i + h_i, rtol=0, atol=1e-15)
        n1 = 1 if steps == 1 else int(min(max(np.floor(steps * share + 0.5), 1), steps - 1))
        assert np.min(np.abs(nodes - t_sw)) <= 1e-15 and abs(nodes[n1] - t_sw) <= 1e-15
        np.testing.assert_allclose(h_i[:n1], (t_sw - start) / n1, rtol=1e-12)
        np.testing.assert_allclose(h_i[n1:], (start + dur - t_sw) / (n - n1), rtol=1e-12)
        assert np.all(on_i[:n1] == (dur > 0)) and np.all(on_i[n1:] == (dur < 0))


def test_torque_ending_at_liftoff_matches_scipy(tdslip):
    """What the exact TD-SLIP deadbeat asks for (``t_f = t_lo``) and what the study's plant
    then sees (t_f within a few per cent of liftoff): the liftoff segment is split at the
    kink, near its end; both map resolutions within 1e-10 of the independent reference."""
    from slipcas.models.sampling import valid_strides

    for X, u, p in valid_strides(tdslip, 6, seed=8):
        t_lo = float(tdslip.exact_map()(X, u, p)[3])
        for factor in (0.97, 1.0 - 1e-9, 1.03):
            uu = np.array([u[0], u[1], t_lo * factor])
            ref = reference_stride(tdslip, X, uu, p, rtol=1e-13, atol=1e-13)
            for steps in (8, 16):
                Xn = np.asarray(tdslip.exact_map(steps=steps)(X, uu, p)[0]).ravel()
                np.testing.assert_allclose(Xn, ref.X_next, rtol=1e-10)

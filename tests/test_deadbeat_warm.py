"""The deadbeat's warm start (issue 17): the solve from the previous stride's unknowns (Newton
on the AAS map; Broyden steps from the previous stride's Broyden matrix or the AAS Jacobian on
the exact map, Newton when they do not converge) gives the cold solution (energy-seeded; on the
exact map started from the AAS deadbeat's solution) to the deadbeat's tolerance, checked
against the map itself; a bad previous control (another stride's, NaN, out of the limits)
falls back to the seed; the controller carries the previous stride's unknowns."""
from __future__ import annotations

import numpy as np
import pytest

import slipcas
from slipcas.control.deadbeat.solver import TOLERANCE, Deadbeat
from slipcas.models.sampling import random_goal_cases

MODELS = [slipcas.Slip(), slipcas.TdSlip()]


def _db(model, kind):
    opts = dict(model.default_approx_options) if kind == "approx" else {}
    return Deadbeat(model, map=kind, map_options=opts)


def _apex(model, kind, db, X, u, p):
    """The next apex of ``u`` by the map the deadbeat inverts (evaluated apart from it)."""
    out = db.map_fn(X=X, u=u, p=p)
    assert int(out["status"]) == 0
    return np.asarray(out["X_next"]).ravel()


@pytest.mark.parametrize("model, kind", [
    (MODELS[0], "approx"), (MODELS[1], "approx"), (MODELS[0], "exact"),
    pytest.param(MODELS[1], "exact", marks=pytest.mark.slow),  # about 1 s idle
], ids=["slip-approx", "tdslip-approx", "slip-exact", "tdslip-exact"])
def test_warm_equals_cold_on_random_strides(model, kind):
    db = _db(model, kind)
    n = 2 if kind == "exact" else 5
    for X, G, p in random_goal_cases(model, n, seed=17, rel=0.03):
        cold = db.solve(X, G, p)
        # the next stride of a settling run: apex and estimate moved a little
        X2, p2 = X * (1 + 2e-3), p * (1 + 1e-3)
        ref = db.solve(X2, G, p2)
        warm = db.solve(X2, G, p2, previous=cold.command)
        assert warm.warm and not ref.warm and not cold.warm
        for r in (ref, warm):  # both reach the goal through the map itself
            reached = _apex(model, kind, db, X2, r.u, p2)
            assert np.linalg.norm(reached - G) / np.linalg.norm(G) <= TOLERANCE[kind]
        np.testing.assert_allclose(warm.u, ref.u, rtol=0, atol=1e-9)
        if kind == "exact":  # Broyden steps (from the AAS solution when cold): no exact-map Jacobian at all
            assert warm.jacobians == 0 and ref.jacobians == 0
        else:
            assert warm.jacobians < ref.jacobians  # the point of it


@pytest.mark.parametrize("model", MODELS, ids=lambda m: m.name)
def test_bad_previous_falls_back_to_the_seed(model):
    db = _db(model, "approx")
    (X, G, p), (X2, G2, p2) = random_goal_cases(model, 2, seed=3, rel=0.03)
    ref = db.solve(X, G, p)
    far = np.array(db.limits.theta_max if model.name == "slip" else 1.4, dtype=float)  # leg angle near the edge
    bad_previous = [
        np.full(db.n, np.nan),  # "no previous control"
        np.r_[far, ref.command[1:] * 50],  # nonsense: a stride far outside the limits
        np.r_[np.nan, ref.command[1:]],  # one entry not finite
    ]
    for prev in bad_previous:
        r = db.solve(X, G, p, previous=prev)
        assert not r.warm
        np.testing.assert_array_equal(r.u, ref.u)  # exactly the seeded solve
    # another stride's control: either kept (the goal is reached) or the seed's solve
    other = db.solve(X2, G2, p2).command
    r = db.solve(X, G, p, previous=other)
    np.testing.assert_allclose(r.u, ref.u, atol=1e-9)
    # the code-generatable Function says the same
    f = db.warm_function()
    for prev in bad_previous:
        u, v, status, warm = f(X, G, p, prev)
        assert int(status) == 0 and int(warm) == 0
        np.testing.assert_allclose(np.asarray(u).ravel(), ref.u, atol=1e-12)
    u, v, status, warm = f(X, G, p, ref.command)
    assert int(status) == 0 and int(warm) == 1
    np.testing.assert_allclose(np.asarray(v).ravel(), ref.command, atol=1e-12)


@pytest.mark.parametrize("prev, words", [
    ([0.1], "previous must be 2 numbers"),
    ([0.1, 0.2, 0.3], "previous must be 2 numbers"),
    ("abc", "previous must be 2 numbers"),
])
def test_previous_of_the_wrong_size_is_named(prev, words):
    db = _db(slipcas.Slip(), "approx")
    with pytest.raises(ValueError, match=words):
        db.solve([1.5, 2.0], [1.5, 2.0], [1400.0, 9.0], previous=prev)


def test_controller_warm_starts_from_its_previous_stride():
    from slipcas.control.adaptive.controller import AdaptiveController
    from slipcas.control.simulation.plants import plant_from_model

    model = slipcas.Slip()
    p_true = np.array([1400.0, 9.0])
    goal = np.array([1.5, 2.0])
    runs = {}
    for warm_start in (True, False):
        ctl = AdaptiveController(model, p_true * 1.1, predictor="approx", deadbeat="approx", warm_start=warm_start,
                                 compiled=False)
        plant = plant_from_model(model, p_true, steps=16)
        X, us, its, warm = goal.copy(), [], [], []
        for _ in range(6):
            u = ctl.control(X, goal)
            us.append(u)
            its.append(ctl.last_control["newton_iterations"])
            warm.append(ctl.last_control["warm"])
            X_next = plant(X, u)
            ctl.observe(X, u, X_next)
            X = X_next
        runs[warm_start] = (np.array(us), its, warm)
    np.testing.assert_allclose(runs[True][0], runs[False][0], atol=1e-9)
    assert runs[True][2] == [False] + [True] * 5  # the first stride has no previous control
    assert not any(runs[False][2])
    assert sum(runs[True][1][1:]) < sum(runs[False][1][1:])


@pytest.mark.parametrize("rel", [0.0, 1e-9, 1e-6, 1e-3, 2e-2])
def test_exact_warm_start_needs_no_exact_jacobian(rel):
    """From a start ``rel`` off the solution, the Broyden steps reach the root Newton finds
    from the seed, with no Jacobian of the exact map, to POLISH_ABSTOL of the map itself."""
    from slipcas.control.deadbeat.solver import BROYDEN_STEPS, POLISH_ABSTOL

    model = MODELS[0]
    db = _db(model, "exact")
    (X, G, p), = random_goal_cases(model, 1, seed=5, rel=0.03)
    ref = db.solve(X, G, p)
    warm = db.solve(X, G, p, previous=ref.command * (1 + rel))
    assert warm.warm and warm.jacobians == 0
    assert 0 < warm.broyden_iterations <= BROYDEN_STEPS or rel == 0.0
    assert warm.newton_iterations == 0 and warm.iterations == warm.broyden_iterations
    reached = _apex(model, "exact", db, X, warm.u, p)
    assert np.max(np.abs(reached - G)) / np.linalg.norm(G) <= POLISH_ABSTOL
    np.testing.assert_allclose(warm.u, ref.u, rtol=0, atol=1e-9)


def test_broyden_steps_that_do_not_converge_hand_over_to_newton(monkeypatch):
    """With one Broyden step allowed, a start 2 % off does not converge: Newton from the better
    of the start and the step takes over (Jacobians evaluated) and the warm result is still
    kept, the same in the VM and in the code-generatable Function."""
    import slipcas.control.deadbeat.graph as graph
    from slipcas.control.deadbeat.fallback import newton_from

    monkeypatch.setattr(graph, "BROYDEN_STEPS", 1)
    model = slipcas.Slip()  # a fresh model: its cached Functions are built with one step
    db = _db(model, "exact")
    (X, G, p), = random_goal_cases(model, 1, seed=5, rel=0.03)
    ref = db.solve(X, G, p)
    start = ref.command * 1.02
    polish = db.graph.polish
    pol = graph.named(polish, polish(X, G, p, start, np.full((db.n, db.n), np.nan)))
    done, steps, v_best = pol["done"], pol["steps"], pol["v_best"]
    assert int(done) == 0 and int(steps) == 1
    # Newton starts at the Broyden step with the smaller residual: no more Jacobians than from the start
    stride = db.graph.stride
    r_start, r_best = (np.max(np.abs(np.asarray(graph.named(stride, stride(v, X, G, p))["r"]))) for v in (start, v_best))
    assert r_best <= r_start
    warm = db.solve(X, G, p, previous=start)
    # one Broyden step, then Newton: each counted once, and together the linear solves
    assert warm.warm and warm.jacobians > 0 and warm.broyden_iterations == 1 and warm.newton_iterations >= 1
    assert warm.iterations == warm.newton_iterations + warm.broyden_iterations
    assert warm.jacobians == warm.newton_iterations + 1  # one Newton solve: one Jacobian per step and one more
    assert warm.jacobians <= newton_from(db.graph, X, G, p, start)["jacobians"]
    np.testing.assert_allclose(warm.u, ref.u, rtol=0, atol=1e-9)
    u, v, status, kept = db.warm_function()(X, G, p, start)
    assert int(status) == 0 and int(kept) == 1
    np.testing.assert_allclose(np.asarray(u).ravel(), warm.u, rtol=0, atol=1e-12)


def test_exact_warm_start_carries_its_broyden_matrix_to_the_next_stride():
    """The Broyden matrix a kept warm start ends with (``broyden_matrix``) started the next
    stride's steps: the same control as from the AAS Jacobian (the map itself decides), in
    no more steps, and in the VM as in the code-generatable Function."""
    model = MODELS[0]
    db = _db(model, "exact")
    (X, G, p), = random_goal_cases(model, 1, seed=5, rel=0.03)
    first = db.solve(X, G, p)
    # the cold solve's Broyden steps from the AAS deadbeat's solution end with one too
    assert not first.warm and first.jacobians == 0 and first.broyden_matrix is not None
    # two settling strides: the apex and the estimate move a little each time
    X1, p1 = X * (1 + 2e-3), p * (1 + 1e-3)
    second = db.solve(X1, G, p1, previous=first.command)
    assert second.warm and second.broyden_matrix is not None and second.broyden_matrix.shape == (db.n, db.n)
    X2, p2 = X1 * (1 + 1e-3), p1 * (1 + 5e-4)
    plain = db.solve(X2, G, p2, previous=second.command)
    carried = db.solve(X2, G, p2, previous=second.command, jacobian=second.broyden_matrix)
    assert carried.warm and carried.jacobians == 0
    assert carried.iterations <= plain.iterations
    reached = _apex(model, "exact", db, X2, carried.u, p2)
    assert np.linalg.norm(reached - G) / np.linalg.norm(G) <= TOLERANCE["exact"]
    np.testing.assert_allclose(carried.u, plain.u, rtol=0, atol=1e-9)
    u, v, status, kept, B = db.warm_function(carry_jacobian=True)(X2, G, p2, second.command, second.broyden_matrix)
    assert int(status) == 0 and int(kept) == 1 and np.all(np.isfinite(np.asarray(B)))
    np.testing.assert_allclose(np.asarray(u).ravel(), carried.u, rtol=0, atol=1e-12)
    # a NaN matrix is no matrix: the AAS Jacobian, as without one
    nan = db.solve(X2, G, p2, previous=second.command, jacobian=np.full((db.n, db.n), np.nan))
    np.testing.assert_array_equal(nan.u, plain.u)


def test_broyden_matrix_is_none_for_the_aas_map_and_its_function_returns_nan():
    model = MODELS[1]
    db = _db(model, "approx")
    (X, G, p), = random_goal_cases(model, 1, seed=2, rel=0.03)
    ref = db.solve(X, G, p)
    warm = db.solve(X, G, p, previous=ref.command, jacobian=np.eye(db.n))  # ignored by the AAS map
    assert warm.warm and warm.broyden_matrix is None
    *_, B = db.warm_function(carry_jacobian=True)(X, G, p, ref.command, np.eye(db.n))
    assert np.all(np.isnan(np.asarray(B)))


@pytest.mark.parametrize("jac, words", [
    (np.eye(3), "jacobian must be a 2 x 2 matrix"),
    ([1.0, 2.0], "jacobian must be a 2 x 2 matrix"),
    ("abc", "jacobian must be a 2 x 2 matrix"),
])
def test_jacobian_of_the_wrong_shape_is_named(jac, words):
    db = _db(slipcas.Slip(), "approx")
    with pytest.raises(ValueError, match=words):
        db.solve([1.5, 2.0], [1.5, 2.0], [1400.0, 9.0], previous=[-0.2, 0.0], jacobian=jac)


@pytest.mark.parametrize("bad", [1, "yes", None])
def test_carry_jacobian_must_be_a_bool(bad):
    db = _db(slipcas.Slip(), "approx")
    with pytest.raises(ValueError, match="carry_jacobian must be True or False"):
        db.warm_function(carry_jacobian=bad)


@pytest.mark.parametrize("model", MODELS, ids=lambda m: m.name)
def test_counts_mean_newton_steps_broyden_steps_and_their_sum(model):
    """AAS map: Newton only (``broyden_iterations`` 0, ``iterations == newton_iterations``),
    one Jacobian per Newton step and one more per Newton solve; the seeded solve's count is
    the rootfinder's own from the seed."""
    from slipcas.control.deadbeat.fallback import newton_from

    db = _db(model, "approx")
    (X, G, p), = random_goal_cases(model, 1, seed=7, rel=0.03)
    cold = db.solve(X, G, p)
    seed = np.asarray(db.graph.seed(X, G, p)).ravel()
    ref = newton_from(db.graph, X, G, p, seed)
    assert cold.newton_iterations == ref["newton_iterations"] > 0
    assert cold.broyden_iterations == 0 and cold.iterations == cold.newton_iterations
    assert cold.jacobians == cold.newton_iterations + 1
    np.testing.assert_array_equal(cold.u, ref["u"])
    # a warm start that fails (another goal's unknowns far off) then the seed: both counted
    warm = db.solve(X, G, p, previous=cold.command * np.r_[1.0, 40.0, 1.0][:db.n])
    assert not warm.warm and warm.newton_iterations > cold.newton_iterations
    assert warm.jacobians == warm.newton_iterations + 2  # two Newton solves
    np.testing.assert_array_equal(warm.u, cold.u)


@pytest.mark.parametrize("model", MODELS, ids=lambda m: m.name)
def test_python_reads_the_graph_it_exports(model):
    """The VM front end's result is the code-generatable graph's (``graph.warm_carry``, what
    the compiled path and the C export run), warm and cold; the graph is a frozen record whose
    outputs are named."""
    import dataclasses

    from slipcas.control.deadbeat.graph import SOLVE_OUTPUTS, DeadbeatGraph, named

    db = _db(model, "approx")
    g = db.graph
    assert isinstance(g, DeadbeatGraph) and tuple(g.solve.name_out()) == SOLVE_OUTPUTS
    with pytest.raises(dataclasses.FrozenInstanceError):
        g.solve = None
    n = db.n
    for X, G, p in random_goal_cases(model, 3, seed=9, rel=0.03):
        cold = db.solve(X, G, p)
        for prev, res in ((np.full(n, np.nan), cold), (cold.command, db.solve(X, G, p, previous=cold.command))):
            out = named(g.warm_carry, g.warm_carry(X, G, p, prev, np.full((n, n), np.nan)))
            assert int(out["status"]) == 0 and bool(int(out["warm"])) == res.warm
            np.testing.assert_array_equal(np.asarray(out["u"]).ravel(), res.u)
            np.testing.assert_array_equal(np.asarray(out["v"]).ravel(), res.command)


def test_fallback_solve_checks_its_arguments():
    model = MODELS[0]
    db = _db(model, "approx")
    (X, G, p), = random_goal_cases(model, 1, seed=3, rel=0.03)
    with pytest.raises(ValueError, match="start must be 2 numbers"):
        db.fallback_solve(X, G, p, [0.1, 0.0, 0.0])
    with pytest.raises(ValueError, match="X_goal"):
        db.fallback_solve(X, [np.nan, 2.0], p, [0.1, 0.0])
    res = db.fallback_solve(X, G, p, db.solve(X, G, p).command, "forced")
    assert res.method == "nlp" and res.residual <= TOLERANCE["approx"]
    assert res.iterations == res.newton_iterations and res.broyden_iterations == 0


def test_deadbeat_pickles_as_its_arguments():
    import pickle

    model = MODELS[1]
    db = _db(model, "approx")
    copy = pickle.loads(pickle.dumps(db))
    (X, G, p), = random_goal_cases(model, 1, seed=4, rel=0.03)
    assert copy.limits == db.limits and copy.map_options == db.map_options and copy.fallback == db.fallback
    np.testing.assert_array_equal(copy.solve(X, G, p).u, db.solve(X, G, p).u)

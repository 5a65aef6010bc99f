"""slipcas.backends.evaluator: compiled C and the CasADi VM give the numbers of closed forms
and of CasADi's own evaluation, in the declared shapes; the choice, its reason and its
failures."""
import gc
import weakref

import casadi as ca
import numpy as np
import pytest

import slipcas
from slipcas.backends import Evaluator, evaluator
from slipcas.backends import compiled as compiled_mod
from slipcas.errors import ArgumentError, CompileError, SlipcasError

X = np.array([1.3, -0.4])
M = np.array([[2.0, -1.0], [0.5, 3.0]])
S = 0.7


def _closed_form() -> ca.Function:
    """Outputs of every shape kind: column, matrix, scalar, row, sparse (diagonal)."""
    x, m, s = ca.SX.sym("x", 2), ca.SX.sym("M", 2, 2), ca.SX.sym("s")
    outs = [ca.sin(x) * s, ca.mtimes(m, x), ca.exp(s) + ca.sumsqr(x), ca.horzcat(x[0], s, x[1] ** 2),
            ca.diag(ca.vertcat(x[0] * s, ca.cos(x[1])))]
    return ca.Function("evaluator_test_closed_form", [x, m, s], outs, ["x", "M", "s"],
                       ["a", "Mx", "c", "row", "D"])


def _expected(x=X, m=M, s=S) -> list:
    """The closed forms in numpy: the independent reference."""
    return [np.sin(x) * s, m @ x, np.exp(s) + x @ x, np.array([[x[0], s, x[1] ** 2]]),
            np.diag([x[0] * s, np.cos(x[1])])]


@pytest.fixture(scope="module")
def closed_form():
    return _closed_form()


@pytest.mark.parametrize("compiled", [False, True])
def test_closed_form_numbers_and_shapes(closed_form, compiled):
    ev = evaluator(closed_form, compiled)
    assert ev.compiled is compiled
    out = ev(X, M, S)
    casadi_own = [np.asarray(r.full()) for r in closed_form(X, M, S)]
    shapes = [(2,), (2,), (), (1, 3), (2, 2)]
    for got, want, dm, shape in zip(out, _expected(), casadi_own, shapes):
        assert np.shape(got) == shape
        np.testing.assert_allclose(got, want, rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(got, dm.reshape(shape), rtol=1e-14, atol=1e-15)
    assert isinstance(out.c, float) and out["c"] == out[2] == out.c
    assert out.as_dict().keys() == {"a", "Mx", "c", "row", "D"}
    # inputs by name, in any order; the full (rows, cols) form
    np.testing.assert_array_equal(ev(s=S, M=M, x=X).Mx, out.Mx)
    assert [f.shape for f in ev.full(X, M, S)] == [(2, 1), (2, 1), (1, 1), (1, 3), (2, 2)]


@pytest.mark.parametrize("compiled", [False, True])
def test_bad_inputs_raise_the_same_error_on_both_paths(closed_form, compiled):
    ev = evaluator(closed_form, compiled)
    with pytest.raises(ArgumentError, match="input x must have shape \\(2,\\)"):
        ev([1.0, 2.0, 3.0], M, S)
    with pytest.raises(ArgumentError, match="input M must have shape \\(2, 2\\)"):
        ev(X, np.ones((4, 1)), S)
    with pytest.raises(ArgumentError, match="must be numbers"):
        ev(X, M, "fast")
    with pytest.raises(ArgumentError, match="takes 3 inputs"):
        ev(X, M)
    with pytest.raises(ArgumentError, match="missing input 's'"):
        ev(x=X, M=M)
    with pytest.raises(ArgumentError, match="no input 'y'"):
        ev(X, M, S, y=1.0)
    with pytest.raises(KeyError, match="the outputs are"):
        ev(X, M, S)["nope"]
    out = ev([np.nan, 1.0], M, np.inf)  # not finite numbers are numbers: passed through
    assert np.isnan(out.a[0]) and np.isinf(out.row[0, 1]) and np.isnan(out.c)


def test_cached_on_the_function_and_gone_with_it(closed_form):
    assert evaluator(closed_form, False) is evaluator(closed_form, False)
    assert evaluator(closed_form, True) is evaluator(closed_form, True)
    assert evaluator(closed_form, True) is not evaluator(closed_form, False)
    f = _closed_form()  # another Function object: its own evaluators
    ev = evaluator(f, False)
    assert ev is not evaluator(closed_form, False)
    ref = weakref.ref(ev)
    del f, ev
    gc.collect()
    assert ref() is None
    with pytest.raises(ArgumentError, match="casadi.Function"):
        evaluator(lambda x: x)
    with pytest.raises(ArgumentError, match="compiled must be True, False or 'auto'"):
        evaluator(closed_form, "c")


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("threads", [1, 2])
def test_batch_of_the_model_map_matches_casadi_column_by_column(slip, compiled, threads):
    """The AAS map over 5 columns (2 threads: chunks of 3, the last one padded) against
    CasADi's own call of the map on each column."""
    f = slip.approx_map()
    rng = np.random.default_rng(3)
    n = 5
    Xs = np.vstack([rng.uniform(1.3, 1.7, n), rng.uniform(1.5, 2.5, n)])
    Us = np.vstack([rng.uniform(-0.25, -0.15, n), np.full(n, 0.95), np.full(n, 1.0)])
    Ps = np.vstack([rng.uniform(1200, 1600, n), rng.uniform(5, 12, n)])
    Us[0, 2] = 1.0  # an impossible touchdown angle: a failed column among good ones
    batch = evaluator(f, compiled, cheap=True).batch(n, threads=threads)
    assert batch.compiled is compiled
    out = batch(Xs, Us, Ps)
    names = list(f.name_out())
    for j in range(n):
        want = f(Xs[:, j], Us[:, j], Ps[:, j])
        for name, w in zip(names, want):
            w = np.asarray(w.full())
            got = out[name]
            col = got[j] if got.ndim == 1 else got[:, j * w.shape[1]:(j + 1) * w.shape[1]]
            np.testing.assert_allclose(col, w.reshape(col.shape), rtol=1e-12, atol=1e-12, equal_nan=True)
    assert out.X_next.shape == (2, n) and out.status.shape == (n,)
    assert out.status[2] != 0 and np.all(out.status[[0, 1, 3, 4]] == 0)
    with pytest.raises(ArgumentError, match="must have shape"):
        batch(Xs[:, :4], Us[:, :4], Ps[:, :4])
    assert evaluator(f, compiled, cheap=True).batch(n, threads) is batch


def test_compiled_true_without_a_compiler_raises(closed_form, monkeypatch, tmp_path):
    monkeypatch.setenv("SLIPCAS_CACHE", str(tmp_path / "cache"))  # not in this cache: it must build
    monkeypatch.setenv("PATH", str(tmp_path))
    monkeypatch.delenv("CC", raising=False)
    f = _closed_form()
    with pytest.raises(CompileError, match="no C compiler found.*compiled=False") as info:
        evaluator(f, True)
    assert isinstance(info.value, SlipcasError) and isinstance(info.value, RuntimeError)
    ev = evaluator(f, "auto", cheap=True)  # "auto" falls back, and says why
    assert not ev.compiled and "no C compiler found" in ev.reason
    np.testing.assert_allclose(ev(X, M, S).Mx, M @ X, rtol=1e-14)


def test_auto_decides_and_records_why(monkeypatch, tmp_path):
    monkeypatch.setenv("SLIPCAS_CACHE", str(tmp_path / "cache"))
    f = _closed_form()
    monkeypatch.setenv("SLIPCAS_NO_COMPILE", "1")
    off = evaluator(f, "auto", cheap=True)
    assert not off.compiled and "SLIPCAS_NO_COMPILE" in off.reason and off.requested == "auto"
    monkeypatch.delenv("SLIPCAS_NO_COMPILE")
    slow = evaluator(f, "auto")  # not cheap, not in the cache: the VM
    assert not slow.compiled and "not in the compiled cache" in slow.reason
    assert isinstance(slow, Evaluator) and evaluator(f, "auto") is slow


def test_auto_serializes_a_function_once_however_often_it_is_asked(monkeypatch, tmp_path):
    """``"auto"`` looks for the library under a hash of the Function's serialization; a loop
    asking for the evaluator on every call (identify's residuals) must not serialize the
    Function again each time (an exact-map chunk serializes in milliseconds). The cached
    hash gives the same library path as hashing anew."""
    monkeypatch.setenv("SLIPCAS_CACHE", str(tmp_path / "cache"))
    f = _closed_form()
    first = compiled_mod.library_path(f)
    calls = []
    original = f.serialize
    monkeypatch.setattr(f, "serialize", lambda *a: calls.append(a) or original(*a), raising=False)
    for cheap in (False, True, False):
        for _ in range(5):
            evaluator(f, "auto", cheap=cheap)
    assert calls == []
    assert compiled_mod.library_path(f) == first == compiled_mod.library_path(_closed_form())
    assert compiled_mod.library_path(f, ("-O1",)) != first  # the flags still count


def test_auto_once_compiled_does_not_look_at_the_cache_again(monkeypatch, tmp_path):
    """Once ``"auto"`` has loaded a Function's library, later calls return that evaluator
    without looking at the disk cache (a loaded library stays valid in the process; the
    cache lookup costs as much as a small evaluation); ``SLIPCAS_NO_COMPILE`` still counts."""
    monkeypatch.setenv("SLIPCAS_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(compiled_mod, "announce_compilation", lambda *a: None)
    f = _closed_form()
    first = evaluator(f, "auto", cheap=True)
    assert first.compiled

    def looked(*a, **k):
        raise AssertionError("the disk cache was consulted again")

    monkeypatch.setattr(compiled_mod, "library_ok", looked)
    monkeypatch.setattr(compiled_mod, "library_path", looked)
    assert evaluator(f, "auto", cheap=True) is first and evaluator(f, "auto") is first
    np.testing.assert_allclose(first(X, M, S)[1], M @ X)
    monkeypatch.setenv("SLIPCAS_NO_COMPILE", "1")
    assert not evaluator(f, "auto").compiled


def test_auto_falls_back_loudly_when_the_build_fails(monkeypatch, tmp_path):
    monkeypatch.setenv("SLIPCAS_CACHE", str(tmp_path / "cache"))
    monkeypatch.setenv("CC", "false")  # a "compiler" that always fails
    monkeypatch.setattr(compiled_mod, "announce_compilation", lambda *a: None)
    f = _closed_form()
    with pytest.warns(RuntimeWarning, match="compiled evaluator_test_closed_form not used: .*compiling"):
        ev = evaluator(f, "auto", cheap=True)
    assert not ev.compiled and "compiling failed" in ev.reason
    assert evaluator(f, "auto", cheap=True) is ev  # not retried for this Function
    with pytest.raises(CompileError, match="compiling evaluator_test_closed_form failed"):
        evaluator(f, True)  # True retries, and raises


def test_return_map_try_step_and_the_deprecated_evaluate(slip):
    X0, u, p = [1.5, 2.0], [-0.2, 0.95, 1.0], [1400.0, 9.0]
    want = slip.evaluate(X0, u, p, kind="approx").X_next
    for backend in ("vm", "c"):
        rmap = slip.map("approx", compiled=backend == "c")
        assert rmap.compiled is (backend == "c") and rmap.backend == backend
        Xn, status = rmap.try_step(X0, u, p)
        assert status == 0 and Xn.shape == (2,)
        np.testing.assert_allclose(Xn, want, rtol=1e-12)
        with pytest.warns(DeprecationWarning, match="use ReturnMap.try_step .*removed in slipcas"):
            old = rmap.evaluate(X0, u, p)
        np.testing.assert_array_equal(old[0], Xn)
    _, status = slip.map("approx").try_step([0.5, 2.0], [-0.15, 0.95, 1.0], p)
    assert status == slipcas.Status.APEX_BELOW_TOUCHDOWN


def test_controller_reports_its_evaluation(slip, monkeypatch):
    from slipcas.control import AdaptiveController

    monkeypatch.setenv("SLIPCAS_NO_COMPILE", "1")
    ctl = AdaptiveController(slip, [1400.0, 9.0], predictor="approx", compiled="auto")
    assert ctl.backend == "vm" and "SLIPCAS_NO_COMPILE" in ctl.predictor_evaluator.reason
    ctl_c = AdaptiveController(slip, [1400.0, 9.0], predictor="approx", compiled=True)
    assert ctl_c.backend == "c"
    X0, u = [1.5, 2.0], [-0.2, 0.95, 1.0]
    for a, b in zip(ctl.predict(X0, u), ctl_c.predict(X0, u)):
        np.testing.assert_allclose(a, b, rtol=1e-12)


def test_batch_compiles_only_the_mapped_function():
    """A batch of a Function nobody evaluates alone compiles its map, not the Function (an
    exact map's batch must not pay for a second library)."""
    from slipcas.backends import batch

    x, s = ca.SX.sym("x", 2), ca.SX.sym("s")
    f = ca.Function("evaluator_test_batch_only", [x, s], [x * s, ca.sumsqr(x)], ["x", "s"], ["y", "q"])
    b = batch(f, 4, True)
    assert b.compiled and batch(f, 4, True) is b
    assert compiled_mod.library_ok(compiled_mod.library_path(f.map(4)))
    assert not compiled_mod.library_ok(compiled_mod.library_path(f))
    xs, ss = np.arange(8.0).reshape(2, 4), np.array([1.0, -2.0, 0.5, 3.0])
    out = b(xs, ss)
    np.testing.assert_allclose(out.y, xs * ss, rtol=1e-15)
    np.testing.assert_allclose(out.q, (xs ** 2).sum(0), rtol=1e-15)
    vm = batch(f, 4, False)
    assert not vm.compiled and vm.reason == "compiled=False"
    np.testing.assert_allclose(vm(xs, ss).q, out.q, rtol=1e-15)

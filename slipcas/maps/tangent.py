"""Forward derivatives of a map assembled from CasADi Functions, piece by piece.

CasADi's forward AD of an MX graph differentiates each call of an SX Function with that
Function's ``forward`` derivative, which takes the nominal outputs but recomputes every
nominal intermediate (the RK8 stages of a segment) before its tangents: the exact map's
``J_p`` cost about five map evaluations. Here each piece is instead called as *one* SX
graph of its outputs and their tangents (:func:`with_tangents`), which shares the
nominal stages with the tangents (about twice a map evaluation for two directions), and
each event rootfinder gets its tangent from the implicit function theorem on its closing
segment (:meth:`TangentEvaluator.root`).

A map is assembled once, by code written over an *evaluator*
(:class:`NominalEvaluator` or :class:`TangentEvaluator`): the nominal one builds the
map's plain MX graph, the tangent one the same graph carrying ``k`` tangent directions
(:class:`Dual`). There is one copy of the map's algorithm.
"""
from __future__ import annotations

from typing import Callable, Sequence

import casadi as ca

from slipcas.maps.cache import BuildCache

__all__ = ["Dual", "NominalEvaluator", "TangentEvaluator", "nominal", "with_tangents"]


class Dual:
    """An MX value ``v`` and its ``k`` tangents ``d`` (a list of MX of ``v``'s shape, or
    None for a constant: every tangent zero). It has the operations the map's assembly
    uses: ``+``, ``*``, ``/``, ``** 2`` and indexing."""

    __slots__ = ("v", "d")

    def __init__(self, v, d=None):
        self.v = v
        self.d = d

    # -- helpers
    @staticmethod
    def _parts(x):
        if isinstance(x, Dual):
            return x.v, x.d
        return x, None

    def __add__(self, other):
        (a, da), (b, db) = self._parts(self), self._parts(other)
        return Dual(a + b, _combine(da, db, lambda x, y: x + y))

    __radd__ = __add__

    def __mul__(self, other):
        (a, da), (b, db) = self._parts(self), self._parts(other)
        ta = None if da is None else [t * b for t in da]
        tb = None if db is None else [a * t for t in db]
        return Dual(a * b, _combine(ta, tb, lambda x, y: x + y))

    __rmul__ = __mul__

    def __truediv__(self, other):
        (a, da), (b, db) = self._parts(self), self._parts(other)
        q = a / b
        ta = None if da is None else [t / b for t in da]
        tb = None if db is None else [-q * t / b for t in db]
        return Dual(q, _combine(ta, tb, lambda x, y: x + y))

    def __pow__(self, n):
        if n != 2:
            raise NotImplementedError("Dual ** n is only defined for n = 2")
        return self * self

    def __getitem__(self, index):
        return Dual(self.v[index], None if self.d is None else [t[index] for t in self.d])


def _combine(da, db, op):
    if da is None and db is None:
        return None
    if da is None:
        return list(db)
    if db is None:
        return list(da)
    return [op(x, y) for x, y in zip(da, db)]


def nominal(x):
    """The nominal value of a :class:`Dual` (anything else unchanged)."""
    return x.v if isinstance(x, Dual) else x


def with_tangents(f: ca.Function, carries: Sequence[bool], want: Sequence[int], k: int) -> ca.Function:
    """``f``'s outputs and the tangents of outputs ``want`` in ``k`` directions, as one
    Function: inputs ``f``'s inputs, then for every input ``i`` with ``carries[i]`` its
    seeds (``numel_i x k``, column ``j`` the vectorised tangent of direction ``j``);
    outputs ``f``'s outputs, then one ``numel x k`` tangent per output in ``want``.

    For an SX Function it is one SX graph: the tangents share the nominal intermediates.
    Otherwise (MX: loops, conditionals) it is CasADi's forward AD of the call."""
    sym = ca.SX if f.is_a("SXFunction") else ca.MX
    ins = [sym.sym(f.name_in(i), f.sparsity_in(i)) for i in range(f.n_in())]
    seeds = [sym.sym(f"d_{f.name_in(i)}", f.numel_in(i), k) for i in range(f.n_in()) if carries[i]]
    outs = f.call(ins, True, False) if sym is ca.MX else f.call(ins)
    arg = ca.vertcat(*[ca.vec(ins[i]) for i in range(f.n_in()) if carries[i]])
    seed = ca.vertcat(*seeds)
    tans = [ca.jtimes(ca.vec(outs[j]), arg, seed) for j in want]
    return ca.Function(f"{f.name()}_tan{k}", ins + seeds, list(outs) + tans)


class NominalEvaluator:
    """Assembles the plain map: calls are plain MX calls."""

    k = 0

    def call(self, f: ca.Function, args: Sequence, want: Sequence[int] = ()) -> list:
        out = f(*[nominal(a) for a in args])
        return list(out) if isinstance(out, (list, tuple)) else [out]

    def root(self, rf: ca.Function, refine: ca.Function, event: Callable, seed, x_a, t_a, u, p):
        """``(delta, x_ev)``: the event's closing length (s) by the rootfinder ``rf`` from
        ``seed`` and the stance state at the event."""
        delta = rf(nominal(seed), ca.vertcat(*[nominal(a) for a in (x_a, t_a, u, p)]))
        return delta, refine(nominal(x_a), nominal(t_a), delta, nominal(u), nominal(p))

    @staticmethod
    def hcat(parts):
        return ca.horzcat(*[nominal(a) for a in parts])

    @staticmethod
    def vcat(parts):
        return ca.vertcat(*[nominal(a) for a in parts])

    @staticmethod
    def if_else(c, a, b):
        return ca.if_else(nominal(c), nominal(a), nominal(b))


class TangentEvaluator(NominalEvaluator):
    """Assembles the map with ``k`` tangent directions (:class:`Dual` values)."""

    def __init__(self, k: int):
        self.k = int(k)
        self._functions = BuildCache()

    def call(self, f: ca.Function, args: Sequence, want: Sequence[int] = ()) -> list:
        carries = [isinstance(a, Dual) and a.d is not None for a in args]
        if not any(carries) or not want:
            return [Dual(o) for o in super().call(f, args)]
        key = ("call", f.name(), id(f), tuple(carries), tuple(want))
        ft = self._functions.get(key, lambda: with_tangents(f, carries, want, self.k))
        seeds = [_seed_matrix(a) for a, c in zip(args, carries) if c]
        out = ft(*[nominal(a) for a in args], *seeds)
        out = list(out) if isinstance(out, (list, tuple)) else [out]
        n = f.n_out()
        res = [Dual(o) for o in out[:n]]
        for j, t in zip(want, out[n:]):
            res[j] = Dual(res[j].v, _unseed(t, f.sparsity_out(j), self.k))
        return res

    def root(self, rf, refine, event, seed, x_a, t_a, u, p):
        """As :meth:`NominalEvaluator.root`, with the tangents of ``delta`` by the
        implicit function theorem on ``event(refine(x_a, t_a, delta, u, p)) = 0`` and of
        the event state, from one graph of the closing segment."""
        delta = rf(nominal(seed), ca.vertcat(*[nominal(a) for a in (x_a, t_a, u, p)]))
        args = [x_a, t_a, u, p]
        carries = [isinstance(a, Dual) and a.d is not None for a in args]
        key = ("root", refine.name(), id(refine), tuple(carries))
        ft = self._functions.get(key, lambda: _closing_tangents(refine, event, carries, self.k))
        seeds = [_seed_matrix(a) for a, c in zip(args, carries) if c]
        x_ev, d_x, d_delta = ft(delta, *[nominal(a) for a in args], *seeds)
        return (Dual(delta, _unseed(d_delta, ca.Sparsity.dense(1, 1), self.k)),
                Dual(x_ev, _unseed(d_x, refine.sparsity_out(0), self.k)))

    @staticmethod
    def hcat(parts):
        return _cat(ca.horzcat, parts)

    @staticmethod
    def vcat(parts):
        return _cat(ca.vertcat, parts)

    @staticmethod
    def if_else(c, a, b):
        (va, da), (vb, db) = Dual._parts(a), Dual._parts(b)
        c = nominal(c)
        if da is None and db is None:
            return Dual(ca.if_else(c, va, vb))
        k = len(da if da is not None else db)
        da = da if da is not None else [ca.MX.zeros(va.sparsity()) for _ in range(k)]
        db = db if db is not None else [ca.MX.zeros(vb.sparsity()) for _ in range(k)]
        return Dual(ca.if_else(c, va, vb), [ca.if_else(c, x, y) for x, y in zip(da, db)])


def _cat(op, parts):
    vals = [nominal(a) for a in parts]
    tans = [a.d if isinstance(a, Dual) else None for a in parts]
    if all(t is None for t in tans):
        return Dual(op(*vals))
    k = len(next(t for t in tans if t is not None))
    cols = []
    for j in range(k):
        cols.append(op(*[ca.MX.zeros(ca.MX(v).sparsity()) if t is None else t[j] for v, t in zip(vals, tans)]))
    return Dual(op(*vals), cols)


def _seed_matrix(a: Dual):
    """The tangents of ``a`` as one ``numel x k`` matrix (column ``j``: direction ``j``)."""
    return ca.horzcat(*[ca.vec(ca.densify(t)) for t in a.d])


def _unseed(t, sparsity: ca.Sparsity, k: int) -> list:
    """Inverse of :func:`_seed_matrix` for an output of ``sparsity`` (dense)."""
    r, c = sparsity.size1(), sparsity.size2()
    return [ca.reshape(t[:, j], r, c) for j in range(k)]


def _closing_tangents(refine: ca.Function, event: Callable, carries, k: int) -> ca.Function:
    """``(delta, x_a, t_a, u, p, seeds...) -> (x_ev, d_x_ev, d_delta)``: the closing
    segment at its solved length ``delta`` and, by the implicit function theorem on
    ``r = event(refine(x_a, t_a, delta, u, p), u, p) = 0``,
    ``d_delta = -(dr/dpar d_par) / (dr/ddelta)`` and the event state's tangent
    ``d_x_ev = dx/dpar d_par + dx/ddelta d_delta``.

    The segment is swept ``k + 1`` times (the seeds, and ``delta``); the event function's
    derivatives are taken at the event state (chain rule), not through the segment."""
    sym = ca.SX if refine.is_a("SXFunction") else ca.MX
    delta = sym.sym("delta")
    x_a, t_a, u, p = (sym.sym(refine.name_in(i), refine.sparsity_in(i)) for i in (0, 1, 3, 4))
    args = [x_a, t_a, u, p]
    seeds = [sym.sym(f"d{i}", a.numel(), k) for i, (a, c) in enumerate(zip(args, carries)) if c]
    call = (lambda *a: refine.call(list(a), True, False)[0]) if sym is ca.MX else (lambda *a: refine.call(list(a))[0])
    x_ev = call(x_a, t_a, delta, u, p)
    arg = ca.vertcat(*[a for a, c in zip(args, carries) if c])
    seed = ca.vertcat(*seeds)
    x_par = ca.jtimes(x_ev, arg, seed)  # 6 x k, delta held
    x_delta = ca.jacobian(x_ev, delta)  # 6 x 1
    # the event function's partial derivatives at the event state
    xs, us, ps = sym.sym("x", x_ev.sparsity()), sym.sym("u", u.sparsity()), sym.sym("p", p.sparsity())
    e = event(xs, us, ps)
    f_e = ca.Function("event_partials", [xs, us, ps], [ca.jacobian(e, xs), ca.jacobian(e, us), ca.jacobian(e, ps)])
    e_x, e_u, e_p = f_e.call([x_ev, u, p], True, False) if sym is ca.MX else f_e.call([x_ev, u, p])
    slots = dict(zip(("x_a", "t_a", "u", "p"), _seed_slots(args, carries, seeds)))
    r_direct = sum((ca.mtimes(J, slots[n]) for J, n in ((e_u, "u"), (e_p, "p")) if slots[n] is not None),
                   sym.zeros(1, k))
    r_par = ca.mtimes(e_x, x_par) + r_direct  # 1 x k
    r_delta = ca.mtimes(e_x, x_delta)
    d_delta = -r_par / r_delta
    d_x = x_par + ca.mtimes(x_delta, d_delta)
    return ca.Function(f"{refine.name()}_closing_tan{k}", [delta, *args, *seeds], [x_ev, d_x, d_delta])


def _seed_slots(args, carries, seeds):
    """``seeds`` (one per carrying argument) spread over all arguments (None elsewhere)."""
    it = iter(seeds)
    return [next(it) if c else None for c in carries]

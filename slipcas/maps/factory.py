"""The map factory of a model: its options checked by the maps that own them, its maps built
once per option set and cached on the model.

:class:`MapFactory` is a base class of :class:`~slipcas.models.base.HopperModel`: every
model has ``exact_map``, ``exact_tangent``, ``approx_map``, ``map``, ``map_options`` and
``cached_function``. The options are frozen dataclasses
(:class:`~slipcas.maps.exact.ExactMapOptions`,
:class:`~slipcas.maps.approx.common.ApproxMapOptions`) that validate on construction and are
the cache keys of the maps; the cache is the model's own :class:`~slipcas.maps.cache.BuildCache`.
"""
from __future__ import annotations

from typing import Any, Callable, Hashable

import casadi as ca

from slipcas.errors import ArgumentError
from slipcas.maps.approx.common import ApproxMapOptions, approx_family, build_approx_map
from slipcas.maps.cache import BuildCache
from slipcas.maps.exact import ExactMapOptions, build_exact_map, build_exact_tangent
from slipcas.maps.return_map import BACKENDS, ReturnMap, as_compiled
from slipcas.vocabulary import warn_deprecated

__all__ = ["MapFactory", "map_options_record", "options_key"]


def map_options_record(model: Any, kind: str, options: dict | None = None) -> ExactMapOptions | ApproxMapOptions:
    """The validated options of ``model``'s map of ``kind`` as their frozen dataclass.

    Raises
    ------
    ArgumentError
        A ``ValueError`` naming a bad ``kind``, an unknown option or a bad value.
    """
    if kind == "approx":
        return ApproxMapOptions.from_options(model, options)
    if kind != "exact":
        raise ArgumentError(f"kind must be 'exact' or 'approx', got {kind!r}")
    return ExactMapOptions.from_options(options)


def options_key(model: Any, kind: str, options: dict | None) -> tuple:
    """A cache key for map ``options``: sorted ``(name, value)`` pairs with every default made
    explicit (:meth:`MapFactory.map_options`), so equal maps get equal keys."""
    normalize = getattr(model, "map_options", None)
    opts = normalize(kind, options) if normalize is not None else dict(options or {})
    return tuple(sorted(opts.items()))


class MapFactory:
    """Maps of a model, built once per option set and cached on the model (thread-safe)."""

    _maps: BuildCache

    def map_options(self, kind: str, options: dict | None = None) -> dict[str, Any]:
        """The complete, validated options of a map, every default made explicit.

        Use ``tuple(sorted(model.map_options(kind, opts).items()))`` in cache keys of
        Functions derived from a map, so that ``{}`` and ``{"steps": 8}`` (the default
        written out) share one Function and one compiled library.

        Parameters
        ----------
        kind : {"exact", "approx"}
            :meth:`exact_map` (options ``steps``, ``looped``, ``precision``:
            :class:`~slipcas.maps.exact.ExactMapOptions`) or :meth:`approx_map`
            (:class:`~slipcas.maps.approx.common.ApproxMapOptions`; a ``variant`` is
            expanded).
        options : dict, optional
            The caller's options.

        Raises
        ------
        ArgumentError
            A ``ValueError`` naming an unknown option or a bad value.
        """
        return map_options_record(self, kind, options).as_dict()

    def _options(self, kind: str, options: dict | None, energy: bool = True) -> ExactMapOptions | ApproxMapOptions:
        """The options dataclass (the cache key) of the map, read through :meth:`map_options`,
        which a model may extend (TD-SLIP refuses the AAS map of its constant torque)."""
        opts = self.map_options(kind, options)
        if kind == "approx":
            return ApproxMapOptions(approx_family(self), **opts)
        return ExactMapOptions.from_options(opts, energy)

    def _exact_options(self, options: dict | None, energy: bool = True) -> ExactMapOptions:
        return ExactMapOptions.from_options(self.map_options("exact", options), energy)

    def _approx_options(self, options: dict | None) -> ApproxMapOptions:
        return ApproxMapOptions(approx_family(self), **self.map_options("approx", options))

    def exact_map(self, steps: int | None = None, looped: bool = False, energy: bool = True,
                  precision: str | None = None) -> ca.Function:
        """The exact apex-to-apex return map (the thesis' ESM) as a ``casadi.Function``.

        Inputs ``X`` (2), ``u`` (3), ``p`` (2); outputs ``X_next`` (2), event times
        ``t_td`` (apex to touchdown, s), ``t_b``, ``t_lo`` (from touchdown, s),
        ``t_stride`` (apex to apex, s), the stance states ``x_td``, ``x_b``, ``x_lo``
        (:data:`~slipcas.models.base.STANCE_STATE`; ``x_lo`` before the stopper collision),
        ``valid`` (1/0) and ``status`` (:class:`~slipcas.Status`).

        Parameters
        ----------
        steps : int, optional
            RK8 steps per stance segment (default :data:`slipcas.maps.exact.DEFAULT_STEPS`).
        looped : bool
            Build the steps as a loop over one step Function instead of one unrolled
            expression: identical numbers, generated C ~10x smaller and compiled in
            seconds, cheaper TD-SLIP Jacobians; the unrolled form evaluates fastest.
        energy : bool
            False: leave the energy integrals ``E_damp``, ``W_hip`` out of the stance
            (rows 4 and 5 of ``x_td``, ``x_b``, ``x_lo`` are then 0). ``X_next``, the event
            times, the other stance states and ``status`` are identical to the last bit,
            and derivatives cost about 9 % less: what the Jacobians, the deadbeat and the
            study's plant use (:class:`slipcas.maps.exact.WithoutEnergy`).
        precision : {"double", "single"}, optional
            The arithmetic the event solves' stopping rules and checks are chosen for
            (:mod:`slipcas.precision`; default double). ``"single"`` is for a float C
            export; evaluated here (in double) it is a map with looser event tolerances.

        Built once per option set (:class:`~slipcas.maps.exact.ExactMapOptions`) and cached.

        Raises
        ------
        ArgumentError
            A ``ValueError`` naming a bad option.
        """
        opts = self._exact_options({"steps": steps, "looped": looped, "precision": precision}, energy)
        return self.cached_function(
            ("exact", opts), lambda: build_exact_map(self, opts.steps, opts.looped, opts.energy,
                                                     precision=opts.precision))

    def exact_tangent(self, directions: int, steps: int | None = None, looped: bool = False,
                      energy: bool = True, precision: str | None = None) -> ca.Function:
        """The exact map with forward tangents along ``directions`` seed columns:
        ``(X, u, p, dX, du, dp) -> (the map's outputs, dX_next, dt_td, ..., dx_lo)``
        (:func:`slipcas.maps.exact.build_exact_tangent`). Equal to CasADi's AD of
        :meth:`exact_map` to rounding, at about half the cost for up to four directions.
        Options as for :meth:`exact_map`; built once per option set and cached."""
        opts = self._exact_options({"steps": steps, "looped": looped, "precision": precision}, energy)
        if isinstance(directions, bool) or not isinstance(directions, int) or directions < 1:
            raise ArgumentError(f"directions must be a positive int, got {directions!r}")
        return self.cached_function(
            ("exact_tangent", directions, opts),
            lambda: build_exact_tangent(self, directions, opts.steps, opts.looped, opts.energy,
                                        precision=opts.precision))

    def approx_map(self, **options) -> ca.Function:
        """The approximate analytic return map (the thesis' AAS), same signature as
        :meth:`exact_map`. Options are model specific
        (:class:`~slipcas.maps.approx.common.ApproxMapOptions`, see
        :mod:`slipcas.maps.approx.common`); built once per option set and cached.

        Raises
        ------
        ArgumentError
            A ``ValueError`` naming an unknown option, variant or a bad value.
        """
        opts = self._approx_options(options)
        return self.cached_function(("approx", opts), lambda: build_approx_map(self, **opts.as_dict()))

    def map(self, kind: str = "exact", compiled: bool | str = False, backend: str | None = None,
            **options: Any) -> ReturnMap:
        """The return map as a :class:`~slipcas.maps.return_map.ReturnMap`: ``.step``,
        ``.function``, ``.jacobian(wrt)`` (inlined, compiled with ``compiled=True``) and
        ``.batch(n)``. One object per (kind, options, compiled), cached and thread-safe.

        Parameters
        ----------
        kind : {"exact", "approx"}
            The exact map (options ``steps``, ``looped``) or the AAS map.
        compiled : {False, True, "auto"}
            CasADi's virtual machine, C compiled by the system compiler (cached), or C when
            a compiler is found (:func:`slipcas.backends.evaluator`).
        backend : {"vm", "c"}, optional
            Deprecated spelling of ``compiled`` (``"c"`` is ``True``, ``"vm"`` ``False``).
        **options
            The map's options (see :meth:`map_options`).

        Raises
        ------
        ArgumentError
            A ``ValueError`` naming a bad ``kind``, ``compiled`` or option.
        """
        if backend is not None:
            if backend not in BACKENDS:
                raise ArgumentError(f"backend must be 'vm' or 'c', got {backend!r}")
            warn_deprecated("model.map(backend=...) is deprecated: use compiled=True "
                            "(backend='c') or compiled=False (backend='vm')")
            compiled = backend == "c"
        compiled = as_compiled(compiled)
        opts = self._options(kind, options)
        return self.cached_function(("return_map", kind, compiled, opts),
                                    lambda: ReturnMap(self, kind, compiled, opts.as_dict()))

    def cached_function(self, key: Hashable, builder: Callable[[], Any]) -> Any:
        """Cache any Function (or other object) derived from this model, built once by
        ``builder()`` (used by controllers). Thread-safe: concurrent callers with the same
        key get the same object."""
        return self._maps.get(key, builder)

"""Return maps over a model (the *methods*): the exact map (:mod:`slipcas.maps.exact`), the
approximate analytic maps (:mod:`slipcas.maps.approx`), the scipy reference used by the
tests (:mod:`slipcas.maps.reference`) and stride trajectories (:mod:`slipcas.maps.trajectory`).

Every map is a ``casadi.Function`` of ``X`` (2), ``u`` (3), ``p`` (2) built once per model
and options (:mod:`slipcas.maps.factory`, keyed by the options dataclasses beside the maps, in
the model's :class:`~slipcas.maps.cache.BuildCache`); :mod:`slipcas.maps.outputs` names their
outputs once and :mod:`slipcas.maps.front_end` evaluates them on checked numbers.
"""

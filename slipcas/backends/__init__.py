"""How a ``casadi.Function`` is evaluated: compiled to C and loaded
(:mod:`slipcas.backends.compiled`, also reachable as ``slipcas.compiled``) or inlined into
one expression graph for fast derivatives (:mod:`slipcas.backends.inline`)."""

"""How a ``casadi.Function`` is evaluated: :func:`evaluator` decides between compiled C and
CasADi's virtual machine (``compiled=True | False | "auto"``) and returns numpy arrays of
the declared shapes (:mod:`slipcas.backends.evaluation`); the libraries are built and cached
by :mod:`slipcas.backends.compiled` (also reachable as ``slipcas.compiled``), and
:mod:`slipcas.backends.inline` inlines a call into one expression graph for fast derivatives.
"""
from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

__getattr__, __dir__, _ALL = lazy_exports(__name__)

if TYPE_CHECKING:  # the public names (``X as X``: re-exported), read by lazy_exports and type checkers
    from slipcas.backends.evaluation import Batch as Batch
    from slipcas.backends.evaluation import Evaluator as Evaluator
    from slipcas.backends.evaluation import Outputs as Outputs
    from slipcas.backends.evaluation import batch as batch
    from slipcas.backends.evaluation import evaluator as evaluator

__all__ = ["Batch", "Evaluator", "Outputs", "batch", "evaluator"]

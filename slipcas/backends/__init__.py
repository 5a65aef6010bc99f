"""How a ``casadi.Function`` is evaluated: :func:`evaluator` decides between compiled C and
CasADi's virtual machine (``compiled=True | False | "auto"``) and returns numpy arrays of
the declared shapes (:mod:`slipcas.backends.evaluation`); the libraries are built and cached
by :mod:`slipcas.backends.compiled` (also reachable as ``slipcas.compiled``), and
:mod:`slipcas.backends.inline` inlines a call into one expression graph for fast derivatives.
"""
from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

#: public name -> the module that defines it (imported on first use)
_EXPORTS = {
    "Batch": "slipcas.backends.evaluation",
    "Evaluator": "slipcas.backends.evaluation",
    "Outputs": "slipcas.backends.evaluation",
    "batch": "slipcas.backends.evaluation",
    "evaluator": "slipcas.backends.evaluation",
}
__getattr__, __dir__, _ALL = lazy_exports(__name__, _EXPORTS)

if TYPE_CHECKING:  # the same names, for type checkers
    from slipcas.backends.evaluation import Batch, Evaluator, Outputs, batch, evaluator

__all__ = ["Batch", "Evaluator", "Outputs", "batch", "evaluator"]

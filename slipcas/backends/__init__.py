"""How a ``casadi.Function`` is evaluated: :func:`evaluator` decides between compiled C and
CasADi's virtual machine (``compiled=True | False | "auto"``) and returns numpy arrays of
the declared shapes (:mod:`slipcas.backends.evaluator`); the libraries are built and cached
by :mod:`slipcas.backends.compiled` (also reachable as ``slipcas.compiled``), and
:mod:`slipcas.backends.inline` inlines a call into one expression graph for fast derivatives.

The function :func:`evaluator` shadows its module's name as an attribute of this package:
import the module's other names with ``from slipcas.backends.evaluator import Evaluator``.
"""
from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

#: public name -> the module that defines it (imported on first use)
_EXPORTS = {
    "Batch": "slipcas.backends.evaluator",
    "Evaluator": "slipcas.backends.evaluator",
    "Outputs": "slipcas.backends.evaluator",
    "batch": "slipcas.backends.evaluator",
    "evaluator": "slipcas.backends.evaluator",
}
__getattr__, __dir__, _ALL = lazy_exports(__name__, _EXPORTS, eager=("evaluator",))

if TYPE_CHECKING:  # the same names, for type checkers
    from slipcas.backends.evaluator import Batch, Evaluator, Outputs, batch, evaluator

__all__ = ["Batch", "Evaluator", "Outputs", "batch", "evaluator"]

"""Once-per-step adaptive control (thesis section 3.1): the controller
(:mod:`~slipcas.control.adaptive.controller`: deadbeat on the current estimate, then one update per stride) and the
update law (3.4)-(3.8) as one CasADi Function (:mod:`~slipcas.control.adaptive.update_law`)."""
from __future__ import annotations

from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

#: public name -> the module that defines it (imported on first use)
_EXPORTS = {
    "CONFIG_LABELS": "slipcas.control.adaptive.controller",
    "CONFIGURATIONS": "slipcas.control.adaptive.controller",
    "AdaptiveController": "slipcas.control.adaptive.controller",
    "UpdateInfo": "slipcas.control.adaptive.controller",
    "DAMPED": "slipcas.control.adaptive.update_law",
    "DEFAULT_MAP_OPTIONS": "slipcas.control.adaptive.update_law",
    "DISABLED": "slipcas.control.adaptive.update_law",
    "SKIP_JACOBIAN": "slipcas.control.adaptive.update_law",
    "SKIP_MEASUREMENT": "slipcas.control.adaptive.update_law",
    "SKIP_PREDICTION": "slipcas.control.adaptive.update_law",
    "STATUS_TEXT": "slipcas.control.adaptive.update_law",
    "UPDATED": "slipcas.control.adaptive.update_law",
    "UpdateStatus": "slipcas.control.adaptive.update_law",
    "default_bounds": "slipcas.control.adaptive.update_law",
    "law_function": "slipcas.control.adaptive.update_law",
    "packed_law_function": "slipcas.control.adaptive.update_law",
    "predictor_function": "slipcas.control.adaptive.update_law",
    "update_function": "slipcas.control.adaptive.update_law",
}
__getattr__, __dir__, _ALL = lazy_exports(__name__, _EXPORTS)

if TYPE_CHECKING:  # the same names, for type checkers
    from slipcas.control.adaptive.controller import (
        CONFIG_LABELS,
        CONFIGURATIONS,
        AdaptiveController,
        UpdateInfo,
    )
    from slipcas.control.adaptive.update_law import (
        DAMPED,
        DEFAULT_MAP_OPTIONS,
        DISABLED,
        SKIP_JACOBIAN,
        SKIP_MEASUREMENT,
        SKIP_PREDICTION,
        STATUS_TEXT,
        UPDATED,
        UpdateStatus,
        default_bounds,
        law_function,
        packed_law_function,
        predictor_function,
        update_function,
    )

__all__ = ["AdaptiveController", "CONFIGURATIONS", "CONFIG_LABELS", "UpdateInfo", "UpdateStatus",
           "STATUS_TEXT", "UPDATED", "DAMPED", "DISABLED", "SKIP_MEASUREMENT", "SKIP_PREDICTION",
           "SKIP_JACOBIAN", "DEFAULT_MAP_OPTIONS", "default_bounds", "law_function", "packed_law_function",
           "predictor_function", "update_function"]

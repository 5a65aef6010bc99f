"""Once-per-step adaptive control (thesis section 3.1): the controller
(:mod:`~slipcas.control.adaptive.controller`: deadbeat on the current estimate, then one update per stride) and the
update law (3.4)-(3.8) as one CasADi Function (:mod:`~slipcas.control.adaptive.update_law`)."""
from __future__ import annotations

from slipcas.control.adaptive.controller import CONFIG_LABELS, CONFIGURATIONS, AdaptiveController, UpdateInfo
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

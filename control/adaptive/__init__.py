"""Once-per-step adaptive control (thesis section 3.1): the controller
(:mod:`~slipcas.control.adaptive.controller`: deadbeat on the current estimate, then one update per stride) and the
update law (3.4)-(3.8) as one CasADi Function (:mod:`~slipcas.control.adaptive.update_law`)."""
from __future__ import annotations

from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

__getattr__, __dir__, _ALL = lazy_exports(__name__)

if TYPE_CHECKING:  # the public names (``X as X``: re-exported), read by lazy_exports and type checkers
    from slipcas.control.adaptive.controller import CONFIG_LABELS as CONFIG_LABELS
    from slipcas.control.adaptive.controller import CONFIGURATIONS as CONFIGURATIONS
    from slipcas.control.adaptive.controller import AdaptiveController as AdaptiveController
    from slipcas.control.adaptive.controller import UpdateInfo as UpdateInfo
    from slipcas.control.adaptive.update_law import DAMPED as DAMPED
    from slipcas.control.adaptive.update_law import DEFAULT_MAP_OPTIONS as DEFAULT_MAP_OPTIONS
    from slipcas.control.adaptive.update_law import DISABLED as DISABLED
    from slipcas.control.adaptive.update_law import SKIP_JACOBIAN as SKIP_JACOBIAN
    from slipcas.control.adaptive.update_law import SKIP_MEASUREMENT as SKIP_MEASUREMENT
    from slipcas.control.adaptive.update_law import SKIP_PREDICTION as SKIP_PREDICTION
    from slipcas.control.adaptive.update_law import STATUS_TEXT as STATUS_TEXT
    from slipcas.control.adaptive.update_law import UPDATED as UPDATED
    from slipcas.control.adaptive.update_law import UpdateStatus as UpdateStatus
    from slipcas.control.adaptive.update_law import default_bounds as default_bounds
    from slipcas.control.adaptive.update_law import law_function as law_function
    from slipcas.control.adaptive.update_law import packed_law_function as packed_law_function
    from slipcas.control.adaptive.update_law import predictor_function as predictor_function
    from slipcas.control.adaptive.update_law import update_function as update_function

__all__ = ["AdaptiveController", "CONFIGURATIONS", "CONFIG_LABELS", "UpdateInfo", "UpdateStatus",
           "STATUS_TEXT", "UPDATED", "DAMPED", "DISABLED", "SKIP_MEASUREMENT", "SKIP_PREDICTION",
           "SKIP_JACOBIAN", "DEFAULT_MAP_OPTIONS", "default_bounds", "law_function", "packed_law_function",
           "predictor_function", "update_function"]

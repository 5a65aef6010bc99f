"""State estimation from measurements: the apex state of a hopper from its sampled flight.

::

    from slipcas.estimation import apex_from_flight
    est = apex_from_flight(t, y, z)          # s, m, m (one flight's samples)
    est.X, est.cov, est.t_apex               # [z, ydot] (m, m/s), 2x2 covariance, s
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

#: public name -> the module that defines it (imported on first use)
_EXPORTS = {
    "MIN_FLIGHT_SAMPLES": "slipcas.estimation.apex",
    "ApexEstimate": "slipcas.estimation.apex",
    "FlightFitError": "slipcas.estimation.apex",
    "NotBallistic": "slipcas.estimation.apex",
    "apex_from_flight": "slipcas.estimation.apex",
}
__getattr__, __dir__, _ALL = lazy_exports(__name__, _EXPORTS)

if TYPE_CHECKING:  # the same names, for type checkers
    from slipcas.estimation.apex import (
        MIN_FLIGHT_SAMPLES,
        ApexEstimate,
        FlightFitError,
        NotBallistic,
        apex_from_flight,
    )

__all__ = ["apex_from_flight", "ApexEstimate", "FlightFitError", "NotBallistic",
           "MIN_FLIGHT_SAMPLES"]

"""State estimation from measurements: the apex state of a hopper from its sampled flight.

::

    from slipcas.estimation import apex_from_flight
    est = apex_from_flight(t, y, z)          # s, m, m (one flight's samples)
    est.X, est.cov, est.t_apex               # [z, ydot] (m, m/s), 2x2 covariance, s
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

__getattr__, __dir__, _ALL = lazy_exports(__name__)

if TYPE_CHECKING:  # the public names (``X as X``: re-exported), read by lazy_exports and type checkers
    from slipcas.estimation.apex import MIN_FLIGHT_SAMPLES as MIN_FLIGHT_SAMPLES
    from slipcas.estimation.apex import ApexEstimate as ApexEstimate
    from slipcas.estimation.apex import FlightFitError as FlightFitError
    from slipcas.estimation.apex import NotBallistic as NotBallistic
    from slipcas.estimation.apex import apex_from_flight as apex_from_flight

__all__ = ["apex_from_flight", "ApexEstimate", "FlightFitError", "NotBallistic",
           "MIN_FLIGHT_SAMPLES"]

"""``gait()``: the gait metrics of one running log, read, segmented and measured in one call."""
from __future__ import annotations

import os
from typing import Any

from .log_io import RunLog, as_run_logs
from .metrics import GaitMetrics, gait_metrics
from .strides import segment_run

__all__ = ["gait"]


def gait(log: str | os.PathLike[str] | RunLog, rho0: float, m: float | None = None, g: float = 9.81,
         **read_options: Any) -> GaitMetrics:
    """Gait metrics of one running log (a path or a :class:`RunLog`).

    Parameters
    ----------
    log : str, pathlib.Path or RunLog
    rho0 : float
        Leg rest length, m.
    m : float, optional
        Body mass, kg (energy change in J instead of J/kg).
    g : float
        Gravity, m/s^2.
    **read_options
        Passed to :func:`read_run_log` for a path.
    """
    (run,) = as_run_logs(log, **read_options)
    return gait_metrics(segment_run(run, rho0, g=g), m=m)

"""Planar running logs (thesis section 4.3), installed as ``slipcas.identification.running``:
read them, find the strides and their events, compute the gait, identify ``k`` and ``d``
from the apex-to-apex strides with the exact map.

::

    import slipcas
    from slipcas.identification import example_run_logs, gait, identify_running, read_run_log
    log = read_run_log(example_run_logs()[0])
    print(gait(log, rho0=0.225).text())
    res = identify_running(example_run_logs(), model=slipcas.TdSlip(m=2.58, rho0=0.225))

Modules: :mod:`.log_io` (CSV and arrays), :mod:`.strides` (events, exclusions),
:mod:`.gait` (metrics), :mod:`.stride_fit` (the identification), :mod:`.plotting` (figures like the
thesis' 4.13, 4.15-4.19), :mod:`.synthetic` (logs from the package's own simulation).
"""
from __future__ import annotations

import os
from typing import Any

from .gait import METRIC_UNITS, GaitMetrics, gait_metrics
from .log_io import RunLog, RunLogError, as_run_logs, read_run_log
from .strides import NoStrides, RunSegmentation, RunStride, segment_run

__all__ = ["read_run_log", "RunLog", "RunLogError", "as_run_logs", "segment_run", "RunSegmentation",
           "RunStride", "NoStrides", "gait", "gait_metrics", "GaitMetrics", "METRIC_UNITS"]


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

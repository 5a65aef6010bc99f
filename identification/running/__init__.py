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
:mod:`.metrics` (the gait metrics; :func:`gait` in :mod:`.summary`), :mod:`.stride_fit` (the identification), :mod:`.plotting` (figures like the
thesis' 4.13, 4.15-4.19), :mod:`.synthetic` (logs from the package's own simulation).
"""
from __future__ import annotations

from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

__getattr__, __dir__, _ALL = lazy_exports(__name__)

if TYPE_CHECKING:  # the public names (``X as X``: re-exported), read by lazy_exports and type checkers
    from slipcas.identification.running.log_io import RunLog as RunLog
    from slipcas.identification.running.log_io import RunLogError as RunLogError
    from slipcas.identification.running.log_io import as_run_logs as as_run_logs
    from slipcas.identification.running.log_io import read_run_log as read_run_log
    from slipcas.identification.running.metrics import METRIC_UNITS as METRIC_UNITS
    from slipcas.identification.running.metrics import GaitMetrics as GaitMetrics
    from slipcas.identification.running.metrics import gait_metrics as gait_metrics
    from slipcas.identification.running.strides import NoStrides as NoStrides
    from slipcas.identification.running.strides import RunSegmentation as RunSegmentation
    from slipcas.identification.running.strides import RunStride as RunStride
    from slipcas.identification.running.strides import segment_run as segment_run
    from slipcas.identification.running.summary import gait as gait

__all__ = ["read_run_log", "RunLog", "RunLogError", "as_run_logs", "segment_run", "RunSegmentation",
           "RunStride", "NoStrides", "gait", "gait_metrics", "GaitMetrics", "METRIC_UNITS"]


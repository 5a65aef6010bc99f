"""Vertical-hop system identification (thesis chapter 4.2), installed as ``slipcas.identification``.

Drop the robot on its leg, log the height, and get spring ``k`` (N/m), damping ``d``
(N s/m) and body mass ``m`` (kg) with error bars::

    from slipcas.identification import EXAMPLE_M_LEG, EXAMPLE_RHO0, example_logs, identify
    res = identify(example_logs(), rho0=EXAMPLE_RHO0, m_leg=EXAMPLE_M_LEG)
    print(res.summary())

A raw logger file (held still, let go, carried up again; encoder counts) is segmented by
physics first; what is not free flight or stance is excluded and reported::

    from slipcas.identification import EXAMPLE_READ_OPTIONS, read_hop_log, segment
    path = example_logs("raw")[1]   # raw_encoder_counts.csv
    seg = segment(read_hop_log(path, **EXAMPLE_READ_OPTIONS[path.name]), rho0=EXAMPLE_RHO0)
    print(len(seg.strides), [e.reason for e in seg.excluded][:2])

Modules: :mod:`.hop_model` (CasADi stride model), :mod:`.log_io` (CSV logs),
:mod:`.segmentation` (filtering, apexes, bottoms), :mod:`.fit` (the Ipopt NLP),
:mod:`.result`, :mod:`.plotting`, :mod:`.synthetic` (simulated drop experiments).
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports, lazy_import

#: the recipes of the shipped running logs, loaded when first listed
_running_synthetic = lazy_import("slipcas.identification.running.synthetic")

__getattr__, __dir__, _ALL = lazy_exports(__name__)

if TYPE_CHECKING:  # the public names (``X as X``: re-exported), read by lazy_exports and type checkers
    from slipcas.identification.fit import identify as identify
    from slipcas.identification.log_io import HopLog as HopLog
    from slipcas.identification.log_io import HopLogError as HopLogError
    from slipcas.identification.log_io import UnitError as UnitError
    from slipcas.identification.log_io import as_hop_log as as_hop_log
    from slipcas.identification.log_io import as_hop_logs as as_hop_logs
    from slipcas.identification.log_io import read_hop_log as read_hop_log
    from slipcas.identification.result import IdentificationResult as IdentificationResult
    from slipcas.identification.running import GaitMetrics as GaitMetrics
    from slipcas.identification.running import RunLog as RunLog
    from slipcas.identification.running import RunLogError as RunLogError
    from slipcas.identification.running import gait as gait
    from slipcas.identification.running import gait_metrics as gait_metrics
    from slipcas.identification.running import read_run_log as read_run_log
    from slipcas.identification.running import segment_run as segment_run
    from slipcas.identification.running.stride_fit import (
        RunningIdentificationResult as RunningIdentificationResult,
    )
    from slipcas.identification.running.stride_fit import identify_running as identify_running
    from slipcas.identification.running.synthetic import EXAMPLE_RUN_TRUTH as EXAMPLE_RUN_TRUTH
    from slipcas.identification.running.synthetic import synthesize_run_log as synthesize_run_log
    from slipcas.identification.segmentation import Exclusion as Exclusion
    from slipcas.identification.segmentation import Segmentation as Segmentation
    from slipcas.identification.segmentation import segment as segment
    from slipcas.identification.synthetic import synthesize_hop_log as synthesize_hop_log

__all__ = [
    "read_hop_log",
    "identify",
    "synthesize_hop_log",
    "IdentificationResult",
    "HopLogError",
    "HopLog",
    "UnitError",
    "as_hop_log",
    "as_hop_logs",
    "example_logs",
    "segment",
    "Segmentation",
    "Exclusion",
    "EXAMPLE_READ_OPTIONS",
    "EXAMPLE_TRUTH",
    "EXAMPLE_M_LEG",
    "EXAMPLE_RHO0",
    "read_run_log",
    "RunLog",
    "RunLogError",
    "identify_running",
    "RunningIdentificationResult",
    "gait",
    "gait_metrics",
    "GaitMetrics",
    "segment_run",
    "synthesize_run_log",
    "example_run_logs",
    "EXAMPLE_RUN_TRUTH",
]

#: Leg mass used for the shipped example logs, kg (our assumption; the thesis gives none).
EXAMPLE_M_LEG = 0.3
#: Leg rest length of the thesis robot, m.
EXAMPLE_RHO0 = 0.225
#: The thesis' Table 4.2 values the shipped logs were generated with.
EXAMPLE_TRUTH = {"k": 2350.0, "d": 6.09, "m": 2.58}


#: ``read_hop_log`` options each shipped raw-logger example needs (by file name).
EXAMPLE_READ_OPTIONS = {
    "raw_drops_500hz.csv": {},  # units in its header: time [ms], z [mm]
    "raw_encoder_counts.csv": {"height_column": "encoder", "counts_per_m": 5000.0,
                               "height_offset": 0.30},
}

EXAMPLE_KINDS = ("thesis", "raw", "all")


def example_logs(kind: str = "thesis") -> list[Path]:
    """Paths of the shipped synthetic hop logs (Table 4.2 values, ``m_leg = 0.3 kg``).

    Parameters
    ----------
    kind : {"thesis", "raw", "all"}
        ``"thesis"``: five clean throws, ``hop_table42_<i>.csv`` (s, m); ``"raw"``: files
        as a real drop rig logs them (``raw_drops_500hz.csv``: 500 Hz, ms and mm, four
        hand-held drops, jitter, a gap, a glitch; ``raw_encoder_counts.csv``: us and raw
        encoder counts, read with :data:`EXAMPLE_READ_OPTIONS`).
    """
    if kind not in EXAMPLE_KINDS:
        raise ValueError(f"kind must be one of {EXAMPLE_KINDS}, got {kind!r}")
    base = resources.files(__name__) / "data"
    paths = sorted(Path(str(p)) for p in base.iterdir()
                   if p.name.endswith(".csv") and not p.name.startswith("run_"))  # run_: running logs
    if kind == "thesis":
        return [p for p in paths if p.name.startswith("hop_table42_")]
    if kind == "raw":
        return [p for p in paths if p.name.startswith("raw_")]
    return paths


RUN_EXAMPLE_KINDS = ("identify", "open-loop", "all")


def example_run_logs(kind: str = "identify") -> list[Path]:
    """Paths of the shipped running logs (thesis robot: k = 2350 N/m, d = 6.09 N s/m,
    m = 2.58 kg, rho0 = 0.225 m; 1 kHz, 0.2 mm).

    Parameters
    ----------
    kind : {"identify", "open-loop", "all"}
        ``"identify"``: two feedback-controlled TD-SLIP runs of 18 strides
        (``run_tdslip_feedback_<i>.csv``); ``"open-loop"``: the thesis' open-loop run
        (section 4.3: -25 deg, constant 7 N m) until it falls (``run_thesis_open_loop.csv``).
    """
    if kind not in RUN_EXAMPLE_KINDS:
        raise ValueError(f"kind must be one of {RUN_EXAMPLE_KINDS}, got {kind!r}")
    base = resources.files(__name__) / "data"
    return [Path(str(base / n)) for n, (k, _) in _running_synthetic.EXAMPLE_RUNS.items() if kind in (k, "all")]

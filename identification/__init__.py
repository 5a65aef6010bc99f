"""Vertical-hop system identification (thesis chapter 4.2), installed as ``slipcas.identification``.

Drop the robot on its leg, log the height, and get spring ``k`` (N/m), damping ``d``
(N s/m) and body mass ``m`` (kg) with error bars::

    from slipcas.identification import identify, example_logs
    res = identify(example_logs(), rho0=0.225, m_leg=EXAMPLE_M_LEG)
    print(res.summary())

Modules: :mod:`.hop_model` (CasADi stride model), :mod:`.log_io` (CSV logs),
:mod:`.segmentation` (filtering, apexes, bottoms), :mod:`.fit` (the Ipopt NLP),
:mod:`.result`, :mod:`.plotting`, :mod:`.synthetic` (simulated drop experiments).
"""
from __future__ import annotations

from importlib import resources
from pathlib import Path

from .fit import identify
from .log_io import HopLog, HopLogError, UnitError, as_hop_log, as_hop_logs, read_hop_log
from .result import IdentificationResult
from .synthetic import synthesize_hop_log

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
    "EXAMPLE_TRUTH",
    "EXAMPLE_M_LEG",
    "EXAMPLE_RHO0",
]

#: Leg mass used for the shipped example logs, kg (our assumption; the thesis gives none).
EXAMPLE_M_LEG = 0.3
#: Leg rest length of the thesis robot, m.
EXAMPLE_RHO0 = 0.225
#: The thesis' Table 4.2 values the shipped logs were generated with.
EXAMPLE_TRUTH = {"k": 2350.0, "d": 6.09, "m": 2.58}


def example_logs() -> list[Path]:
    """Paths of the shipped synthetic hop logs (Table 4.2 values, ``m_leg = 0.3 kg``)."""
    base = resources.files(__name__) / "data"
    return sorted(Path(str(p)) for p in base.iterdir() if p.name.endswith(".csv"))

"""Studies over many closed-loop runs: the Monte Carlo study of Tables 3.2/3.4
(:mod:`~slipcas.control.studies.montecarlo`, run by the lock-step batched :mod:`~slipcas.control.studies.engine`, summarised by
:mod:`~slipcas.control.studies.report`) and the thesis' named scenarios (:mod:`~slipcas.control.studies.scenarios`, drawn by
:mod:`~slipcas.control.studies.scenario_plots`)."""
from __future__ import annotations

from slipcas.control.studies.engine import ChunkTask, is_steady, run_chunk
from slipcas.control.studies.montecarlo import (
    COLUMNS,
    CONFIG_NAMES,
    SIZES,
    StudyFolderBusy,
    StudyResult,
    StudyWorkerDied,
    run_study,
)
from slipcas.control.studies.scenarios import SCENARIOS, Scenario, ScenarioResult, run_scenario, summary_table

__all__ = ["run_study", "StudyResult", "StudyFolderBusy", "StudyWorkerDied", "SIZES", "CONFIG_NAMES",
           "COLUMNS", "ChunkTask", "run_chunk", "is_steady", "SCENARIOS", "Scenario", "ScenarioResult",
           "run_scenario", "summary_table"]

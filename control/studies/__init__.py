"""Studies over many closed-loop runs: the Monte Carlo study of Tables 3.2/3.4
(:mod:`~slipcas.control.studies.montecarlo`, run by the lock-step batched :mod:`~slipcas.control.studies.engine`, summarised by
:mod:`~slipcas.control.studies.report`) and the thesis' named scenarios (:mod:`~slipcas.control.studies.scenarios`, drawn by
:mod:`~slipcas.control.studies.scenario_plots`)."""
from __future__ import annotations

from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

#: public name -> the module that defines it (imported on first use)
_EXPORTS = {
    "ChunkTask": "slipcas.control.studies.engine",
    "is_steady": "slipcas.control.studies.engine",
    "run_chunk": "slipcas.control.studies.engine",
    "COLUMNS": "slipcas.control.studies.montecarlo",
    "CONFIG_NAMES": "slipcas.control.studies.montecarlo",
    "SIZES": "slipcas.control.studies.montecarlo",
    "StudyFolderBusy": "slipcas.control.studies.montecarlo",
    "StudyResult": "slipcas.control.studies.montecarlo",
    "StudyWorkerDied": "slipcas.control.studies.montecarlo",
    "run_study": "slipcas.control.studies.montecarlo",
    "SCENARIOS": "slipcas.control.studies.scenarios",
    "Scenario": "slipcas.control.studies.scenarios",
    "ScenarioResult": "slipcas.control.studies.scenarios",
    "run_scenario": "slipcas.control.studies.scenarios",
    "summary_table": "slipcas.control.studies.scenarios",
}
__getattr__, __dir__, _ALL = lazy_exports(__name__, _EXPORTS)

if TYPE_CHECKING:  # the same names, for type checkers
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
    from slipcas.control.studies.scenarios import (
        SCENARIOS,
        Scenario,
        ScenarioResult,
        run_scenario,
        summary_table,
    )

__all__ = ["run_study", "StudyResult", "StudyFolderBusy", "StudyWorkerDied", "SIZES", "CONFIG_NAMES",
           "COLUMNS", "ChunkTask", "run_chunk", "is_steady", "SCENARIOS", "Scenario", "ScenarioResult",
           "run_scenario", "summary_table"]

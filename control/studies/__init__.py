"""Studies over many closed-loop runs: the Monte Carlo study of Tables 3.2/3.4
(:mod:`~slipcas.control.studies.montecarlo`, run by the lock-step batched :mod:`~slipcas.control.studies.engine`, summarised by
:mod:`~slipcas.control.studies.report`) and the thesis' named scenarios (:mod:`~slipcas.control.studies.scenarios`, drawn by
:mod:`~slipcas.control.studies.scenario_plots`)."""
from __future__ import annotations

from typing import TYPE_CHECKING

from slipcas._lazy import lazy_exports

__getattr__, __dir__, _ALL = lazy_exports(__name__)

if TYPE_CHECKING:  # the public names (``X as X``: re-exported), read by lazy_exports and type checkers
    from slipcas.control.studies.engine import ChunkTask as ChunkTask
    from slipcas.control.studies.engine import is_steady as is_steady
    from slipcas.control.studies.engine import run_chunk as run_chunk
    from slipcas.control.studies.montecarlo import COLUMNS as COLUMNS
    from slipcas.control.studies.montecarlo import CONFIG_NAMES as CONFIG_NAMES
    from slipcas.control.studies.montecarlo import SIZES as SIZES
    from slipcas.control.studies.montecarlo import StudyFolderBusy as StudyFolderBusy
    from slipcas.control.studies.montecarlo import StudyResult as StudyResult
    from slipcas.control.studies.montecarlo import StudyWorkerDied as StudyWorkerDied
    from slipcas.control.studies.montecarlo import run_study as run_study
    from slipcas.control.studies.scenarios import SCENARIOS as SCENARIOS
    from slipcas.control.studies.scenarios import Scenario as Scenario
    from slipcas.control.studies.scenarios import ScenarioResult as ScenarioResult
    from slipcas.control.studies.scenarios import run_scenario as run_scenario
    from slipcas.control.studies.scenarios import summary_table as summary_table

__all__ = ["run_study", "StudyResult", "StudyFolderBusy", "StudyWorkerDied", "SIZES", "CONFIG_NAMES",
           "COLUMNS", "ChunkTask", "run_chunk", "is_steady", "SCENARIOS", "Scenario", "ScenarioResult",
           "run_scenario", "summary_table"]

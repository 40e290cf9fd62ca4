"""Results store of parallel sweeps: append-only SQLite, one row per (scenario hash, step); summary and CSV.

See :mod:`graspsim.store.database` for the file layout and its crash safety,
and docs/sweeps.md for why SQLite.
"""

from graspsim.store.database import FILENAME, ResultStore
from graspsim.store.export import ScenarioSummary, export_csv, format_runs, format_summary, summarize
from graspsim.store.records import ScenarioInfo, StepOutcome

__all__ = [
    "FILENAME",
    "ResultStore",
    "ScenarioInfo",
    "ScenarioSummary",
    "StepOutcome",
    "export_csv",
    "format_runs",
    "format_summary",
    "summarize",
]

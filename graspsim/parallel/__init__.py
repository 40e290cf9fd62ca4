"""Parallel, resumable sweeps: work splitting, executors (in-process, process pool, Ray) and the driver.

Pipeline: scenarios -> :func:`make_jobs` (one per scenario hash) ->
:func:`pending_tasks` (warm-start chains with steps not yet in the store) -> an
executor -> outcomes appended to the :class:`graspsim.store.ResultStore`, under
the folder's lock; workers die with the main process. See docs/sweeps.md.
"""

from graspsim.parallel.sweeps import SweepSummary, make_executor, run_sweeps
from graspsim.parallel.work import Job, Task, make_jobs, pending_tasks, scenario_hash

__all__ = [
    "Job",
    "SweepSummary",
    "Task",
    "make_executor",
    "make_jobs",
    "pending_tasks",
    "run_sweeps",
    "scenario_hash",
]

"""What runs inside a worker: BLAS threads pinned to 1, one step per job built once, steps turned into outcomes.

A step that raises becomes a :class:`~graspsim.store.StepOutcome` carrying
``"ErrorType: message"`` (an unreachable target, a degenerate grasp, any
exception), never a lost sweep. The same code serves the in-process runner,
the process pool and Ray tasks; per-process state lives in :data:`_STATE`.
"""

from __future__ import annotations

import importlib
import os
import time

from graspsim.parallel.work import Job, Task
from graspsim.store.database import worker_name
from graspsim.store.records import StepOutcome

#: Environment variables that cap BLAS / OpenMP thread pools; each worker gets 1.
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
               "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")

_STATE: dict = {"jobs": {}, "steps": {}, "cache": None}


def single_thread_env() -> dict[str, str]:
    """``THREAD_VARS`` -> "1": give this to a worker's environment before it imports numpy."""
    return {v: "1" for v in THREAD_VARS}


def init_worker(jobs: list[Job], cache_dir: str | None) -> None:
    """Set a worker process up: thread caps, OWS cache, the jobs (steps are built on first use)."""
    os.environ.update(single_thread_env())
    from graspsim import cache

    cache.use_cache(cache_dir if cache_dir is not None else False)
    for job in jobs:
        for mod in job.modules:
            try:
                importlib.import_module(mod)
            except ImportError:
                pass  # a kind defined in a script: make_step below says which kinds it knows
    _STATE["jobs"] = {j.hash: j for j in jobs}
    _STATE["steps"] = {}


def _step(scenario_hash: str):
    steps = _STATE["steps"]
    if scenario_hash not in steps:
        from graspsim.sweep.step import make_step

        job = _STATE["jobs"][scenario_hash]
        try:
            _, steps[scenario_hash] = make_step(job.scenario)
        except Exception as exc:  # noqa: BLE001 - reported on every step of this scenario
            steps[scenario_hash] = exc
    return steps[scenario_hash]


def run_task(task: Task) -> StepOutcome:
    """Run one step; its row, or its error text, with the step's wall time [ms]."""
    t0 = time.perf_counter()
    step = _step(task.scenario_hash)
    result, error = None, None
    try:
        if isinstance(step, Exception):
            raise step
        row = step(task.params)
        extra = set(row) - set(step.columns)
        if extra:
            raise ValueError(f"step returned columns it did not declare: {sorted(extra)}")
        result = dict(row)
    except Exception as exc:  # noqa: BLE001 - a failing step is a row with its error
        error = f"{type(exc).__name__}: {exc}"
    return StepOutcome(task.scenario_hash, task.step, dict(task.params), result, error,
                       1e3 * (time.perf_counter() - t0), worker_name())


def run_chunk(tasks: list[Task]) -> list[StepOutcome]:
    """Run consecutive steps in this worker."""
    return [run_task(t) for t in tasks]

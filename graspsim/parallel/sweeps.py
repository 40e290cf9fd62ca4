"""Run many scenarios' steps with an executor into a results store, resumably, with a progress bar.

``run_sweeps(scenarios, out)`` opens (or creates) the store in ``out``,
records each scenario, skips the steps already stored, sends the rest to the
executor and appends every outcome as it arrives. Killed at any point and
called again with the same scenarios, it carries on where the store stops.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from graspsim.parallel.work import chunk_size, make_jobs, pending_tasks
from graspsim.scenario.schema import Scenario
from graspsim.store.database import ResultStore


@dataclass(frozen=True)
class SweepSummary:
    """What one invocation did: steps run (``done``, of which ``failed``), ``skipped`` (already stored),
    ``total`` steps of all scenarios, wall time [s]."""

    out: Path
    total: int
    done: int
    failed: int
    skipped: int
    wall_s: float
    executor: str
    workers: int

    @property
    def rate(self) -> float:
        """Steps run per second of wall time [1/s]."""
        return self.done / self.wall_s if self.wall_s > 0 else float("nan")

    def format(self) -> str:
        return (f"{self.done} step(s) done ({self.failed} failed), {self.skipped} skipped (already stored), "
                f"{self.total} in all; {self.wall_s:.2f} s wall, {self.rate:.1f} steps/s "
                f"[{self.executor}, {self.workers} worker(s)] -> {self.out}")


def make_executor(kind: str = "local", workers: int = 1, address: str | None = None,
                  cache_dir: str | None = None):
    """The executor ``kind`` (``"local"`` or ``"ray"``) with ``workers`` workers."""
    from graspsim.errors import GraspsimError

    if kind == "local":
        from graspsim.parallel.local import LocalExecutor, SerialExecutor

        return SerialExecutor(cache_dir) if workers == 1 else LocalExecutor(workers, cache_dir)
    if kind == "ray":
        from graspsim.parallel.ray_executor import RayExecutor

        return RayExecutor(workers, address, cache_dir)
    raise GraspsimError(f"unknown executor {kind!r}; accepted: local, ray")


def run_sweeps(scenarios: Iterable[Scenario], out: str | Path, *, executor=None, progress: bool = True,
               command: str = "") -> SweepSummary:
    """Sweep every step of ``scenarios`` into the store in folder ``out`` (see module docstring).

    executor : from :func:`make_executor` (default: in-process). progress : tqdm bar on stderr
    with rate and ETA. command : recorded in the store's ``runs`` table.
    """
    from tqdm import tqdm

    executor = executor or make_executor()
    t0 = time.perf_counter()
    jobs = make_jobs(scenarios)  # validates every scenario before anything is written
    with ResultStore.open(out) as store:
        for job in jobs:
            store.add_scenario(job.info)
        finished = {job.hash: store.finished_steps(job.hash) for job in jobs}
        total = sum(job.info.steps_total for job in jobs)
        skipped = sum(len(s) for s in finished.values())
        run_id = store.start_run(executor.name, executor.workers, command)
        done = failed = 0
        status = "interrupted"
        bar = tqdm(total=total, initial=skipped, desc="sweep", unit="step", file=sys.stderr,
                   disable=not progress, smoothing=0.1, dynamic_ncols=True)
        try:
            tasks = pending_tasks(jobs, finished)
            for outcome in executor.run(jobs, tasks, chunk=chunk_size(total - skipped, executor.workers)):
                if store.add(outcome):
                    done += 1
                    failed += outcome.failed
                bar.update(1)
                if failed:
                    bar.set_postfix(failed=failed, refresh=False)
            status = "complete"
        except Exception as exc:
            status = f"failed: {exc}"
            raise
        finally:
            bar.close()
            wall = time.perf_counter() - t0
            store.end_run(run_id, status, done, failed, skipped, wall)
    return SweepSummary(Path(out), total, done, failed, skipped, wall, executor.name, executor.workers)

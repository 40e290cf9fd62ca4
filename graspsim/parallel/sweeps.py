"""Run many scenarios' steps with an executor into a results store, resumably, with a progress bar.

``run_sweeps(scenarios, out)`` opens (or creates) the store in ``out``,
records each scenario, skips the steps already stored, sends the rest to the
executor and appends every outcome as it arrives. Killed at any point and
called again with the same scenarios, it carries on where the store stops.

While it runs it holds the folder's lock (graspsim.store.lock): a second
sweep on the same folder is refused. Ctrl-C and SIGTERM stop the workers,
record the run as ``interrupted`` (the rows finished stay) and raise
:class:`SweepInterrupted`.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from graspsim.parallel.signals import held_interrupts, terminate_interrupts
from graspsim.parallel.work import chunk_size, make_jobs, pending_tasks
from graspsim.scenario.schema import Scenario
from graspsim.store.database import ResultStore
from graspsim.store.lock import SweepLock


@dataclass(frozen=True)
class SweepSummary:
    """What one invocation did: steps run (``done``, of which ``failed``), ``skipped`` (already stored),
    ``total`` steps of all scenarios, wall time [s]; ``discarded`` outcomes not stored because their step
    was already stored; ``status`` as recorded in the store's ``runs`` table."""

    out: Path
    total: int
    done: int
    failed: int
    skipped: int
    wall_s: float
    executor: str
    workers: int
    discarded: int = 0
    status: str = "complete"

    @property
    def rate(self) -> float:
        """Steps run per second of wall time [1/s]."""
        return self.done / self.wall_s if self.wall_s > 0 else float("nan")

    def format(self) -> str:
        extra = f", {self.discarded} discarded (already stored)" if self.discarded else ""
        state = "" if self.status == "complete" else f" [{self.status}]"
        return (f"{self.done} step(s) done ({self.failed} failed), {self.skipped} skipped (already stored)"
                f"{extra}, {self.total} in all; {self.wall_s:.2f} s wall, {self.rate:.1f} steps/s "
                f"[{self.executor}, {self.workers} worker(s)] -> {self.out}{state}")


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by Ctrl-C or SIGTERM; ``summary`` says what it stored (the run is ``interrupted``)."""

    def __init__(self, summary: SweepSummary, cause: BaseException) -> None:
        super().__init__(str(cause))
        self.summary = summary
        self.cause = cause


def make_executor(kind: str = "local", workers: int = 1, address: str | None = None,
                  cache_dir: str | None = None, cache_writable: bool | None = None):
    """The executor ``kind`` (``"local"`` or ``"ray"``) with ``workers`` workers.

    cache_dir : OWS cache folder of the workers (None: no cache); cache_writable False: they only read it.
    """
    from graspsim.errors import GraspsimError

    if kind == "local":
        from graspsim.parallel.local import LocalExecutor, SerialExecutor

        if workers == 1:
            return SerialExecutor(cache_dir, cache_writable)
        return LocalExecutor(workers, cache_dir, cache_writable)
    if kind == "ray":
        from graspsim.parallel.ray_executor import RayExecutor

        return RayExecutor(workers, address, cache_dir, cache_writable)
    raise GraspsimError(f"unknown executor {kind!r}; accepted: local, ray")


def run_sweeps(scenarios: Iterable[Scenario], out: str | Path, *, executor=None, progress: bool = True,
               command: str = "") -> SweepSummary:
    """Sweep every step of ``scenarios`` into the store in folder ``out`` (see module docstring).

    executor : from :func:`make_executor` (default: in-process). progress : tqdm bar on stderr
    with rate and ETA. command : recorded in the store's ``runs`` table and the folder's lock.

    Raises SweepLockedError when another live sweep holds ``out``; SweepInterrupted (a KeyboardInterrupt)
    after Ctrl-C or SIGTERM, once the run is recorded as ``interrupted``.
    """
    from tqdm import tqdm

    executor = executor or make_executor()
    t0 = time.perf_counter()
    jobs = make_jobs(scenarios)  # validates every scenario before anything is written
    folder = ResultStore.prepare_folder(out)
    with terminate_interrupts(), SweepLock(folder).acquire(command), ResultStore.open(folder) as store:
        store.mark_killed_runs()  # we hold the lock: a run still "running" was killed
        for job in jobs:
            store.add_scenario(job.info)
        finished = {job.hash: store.finished_steps(job.hash) for job in jobs}
        total = sum(job.info.steps_total for job in jobs)
        skipped = sum(len(s) for s in finished.values())
        run_id = store.start_run(executor.name, executor.workers, command)
        done = failed = discarded = 0
        status = "interrupted"
        bar = tqdm(total=total, initial=skipped, desc="sweep", unit="step", file=sys.stderr,
                   disable=not progress, smoothing=0.1, dynamic_ncols=True)
        interrupted: BaseException | None = None
        outcomes = executor.run(jobs, pending_tasks(jobs, finished), chunk=chunk_size(total - skipped,
                                                                                     executor.workers))
        try:
            for outcome in outcomes:
                with held_interrupts():  # a stored row and its count together
                    if store.add(outcome):
                        done += 1
                        failed += outcome.failed
                    else:
                        discarded += 1
                bar.update(1)
                if failed:
                    bar.set_postfix(failed=failed, refresh=False)
            status = "complete"
        except KeyboardInterrupt as exc:  # Ctrl-C, or SIGTERM (signals.Terminated)
            interrupted = exc
            status = "interrupted"
        except Exception as exc:
            status = f"failed: {exc}"
            raise
        finally:
            close = getattr(outcomes, "close", None)
            if close is not None:
                close()  # a generator left early (interrupted, failed): its workers stop now
            bar.close()
            wall = time.perf_counter() - t0
            try:
                store.end_run(run_id, status, done, failed, skipped, wall, discarded)
            except Exception:  # noqa: BLE001 - the store itself failed; the first error is the one to report
                if status == "complete":
                    raise
    summary = SweepSummary(Path(out), total, done, failed, skipped, wall, executor.name, executor.workers,
                           discarded, status)
    if interrupted is not None:
        raise SweepInterrupted(summary, interrupted) from interrupted
    return summary

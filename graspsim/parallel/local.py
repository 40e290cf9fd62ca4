"""Executors on this machine: in-process (one worker) and a process pool (several).

An executor's ``run(jobs, tasks)`` yields a StepOutcome per task as steps
finish, in any order. The pool uses the ``forkserver`` start method where
available (``spawn`` elsewhere): no state inherited from the parent's
threads, graspsim imported once by the server; with BLAS / OpenMP thread
pools capped at 1 in each worker, so N workers on N cores scale. It keeps at
most ``2 * workers`` chunks in flight, so memory stays flat on huge sweeps and
a kill loses at most those chunks' work (their steps rerun on resume).

Workers die with the main process whatever ends it: each holds the read end
of a pipe (the *lifeline*) whose write end only the main process has, and a
watchdog thread in the worker exits the process when it reads end of file:
after SIGKILL of the main process (the kernel closes its pipes), a crash, or
the main process closing it on Ctrl-C / SIGTERM / an error to stop the
workers without waiting for their chunks. On Linux each worker also has
``PR_SET_PDEATHSIG`` set to SIGKILL against its parent, the fork server (which
itself exits when the main process is gone). Workers ignore SIGINT: Ctrl-C is
handled once, by the main process.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from graspsim.errors import GraspsimError
from graspsim.parallel import worker
from graspsim.parallel.work import Job, Task, chunked
from graspsim.store.records import StepOutcome


#: Imported once by the fork server, so each worker starts with them loaded.
PRELOAD = ("graspsim", "graspsim.parallel.worker", "graspsim.sweep.step", "graspsim.sweep.measure_step")


def _context():
    """``forkserver`` where the OS has it (a clean single-threaded server that imported PRELOAD forks
    each worker: fast start, nothing inherited from the parent's threads), else ``spawn``."""
    if "forkserver" in multiprocessing.get_all_start_methods():
        ctx = multiprocessing.get_context("forkserver")
        ctx.set_forkserver_preload(list(PRELOAD))
        return ctx
    return multiprocessing.get_context("spawn")


class SerialExecutor:
    """Runs every step in this process, one after another (``--workers 1``)."""

    name = "local"
    workers = 1

    def __init__(self, cache_dir: str | None = None, cache_writable: bool | None = None) -> None:
        self.cache_dir = cache_dir
        self.cache_writable = cache_writable

    def run(self, jobs: list[Job], tasks: Iterable[Task], chunk: int = 1) -> Iterator[StepOutcome]:
        worker.init_worker(jobs, self.cache_dir, self.cache_writable)
        for t in tasks:
            yield from worker.run_task(t)


class LocalExecutor:
    """A pool of ``workers`` processes on this machine that die with this process (see module docstring)."""

    name = "local"

    def __init__(self, workers: int, cache_dir: str | None = None, cache_writable: bool | None = None) -> None:
        if workers < 1:
            raise GraspsimError(f"--workers must be at least 1, got {workers}")
        self.workers = workers
        self.cache_dir = cache_dir
        self.cache_writable = cache_writable

    def run(self, jobs: list[Job], tasks: Iterable[Task], chunk: int = 1) -> Iterator[StepOutcome]:
        saved = {k: os.environ.get(k) for k in worker.THREAD_VARS}
        os.environ.update(worker.single_thread_env())  # inherited by the spawned workers before numpy loads
        ctx = _context()
        lifeline, keep_alive = ctx.Pipe(duplex=False)  # workers read; only this process holds the write end
        pool = ProcessPoolExecutor(self.workers, mp_context=ctx, initializer=worker.init_pool_worker,
                                   initargs=(jobs, self.cache_dir, self.cache_writable, lifeline))
        clean = False
        try:
            batches = chunked(tasks, chunk)
            running = set()
            for batch in batches:
                running.add(pool.submit(worker.run_chunk, batch))
                if len(running) >= 2 * self.workers:
                    break
            while running:
                finished, running = wait(running, return_when=FIRST_COMPLETED)
                for fut in finished:
                    yield from fut.result()
                    nxt = next(batches, None)
                    if nxt is not None:
                        running.add(pool.submit(worker.run_chunk, nxt))
            clean = True
        except BrokenProcessPool as exc:
            raise GraspsimError(
                f"a worker process died ({exc}); the rows finished so far are stored: rerun the same "
                "command to resume"
            ) from exc
        finally:
            if not clean:
                keep_alive.close()  # interrupted or failed: the workers' lifeline ends, they exit at once
            pool.shutdown(wait=True, cancel_futures=True)
            keep_alive.close()
            lifeline.close()
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v

"""Executor on a Ray cluster (``--executor ray``): chunks of steps as Ray tasks, results streamed back.

Ray is an optional extra (``pip install graspsim[ray]``); it is imported on
first use only. ``address`` joins a running cluster (``"auto"``, or
``"ray://host:10001"``); without it a local Ray instance is started with
``workers`` CPUs. The jobs (scenarios) are put in the object store once; each
worker process builds a job's step on first use and keeps it. Mesh files are
read by the workers at the path the scenario names, so a multi-node cluster
needs them on a shared filesystem (or the same path on every node).

A local instance started here is shut down at the end, on Ctrl-C and on
SIGTERM; a :class:`~graspsim.parallel.reaper.Reaper` kills what is left of it
if this process is killed outright (SIGKILL).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

from graspsim.errors import GraspsimError
from graspsim.parallel import worker
from graspsim.parallel.work import Job, Task, chunked
from graspsim.store.records import StepOutcome


def import_ray():
    """The ``ray`` module, or a GraspsimError with the install hint."""
    try:
        import ray
    except ImportError as exc:
        raise GraspsimError(
            "--executor ray needs the optional dependency ray: pip install 'graspsim[ray]' "
            "(or use --executor local)"
        ) from exc
    return ray


def _run_chunk_remote(jobs_ref, cache_dir, tasks, cache_writable=None):
    """Body of the Ray task: set the worker up once per process (and per job list), run the chunk."""
    jobs = jobs_ref  # Ray resolves object refs passed as arguments
    key = tuple(j.hash for j in jobs)
    if worker._STATE.get("ray_key") != key:
        worker.init_worker(jobs, cache_dir, cache_writable)
        worker._STATE["ray_key"] = key
    return worker.run_chunk(tasks)


class RayExecutor:
    """Steps as Ray tasks of one CPU each, at most ``2 * workers`` chunks in flight."""

    name = "ray"

    def __init__(self, workers: int, address: str | None = None, cache_dir: str | None = None,
                 cache_writable: bool | None = None) -> None:
        if workers < 1:
            raise GraspsimError(f"--workers must be at least 1, got {workers}")
        self.workers = workers
        self.address = address
        self.cache_dir = cache_dir
        self.cache_writable = cache_writable

    def run(self, jobs: list[Job], tasks: Iterable[Task], chunk: int = 1) -> Iterator[StepOutcome]:
        ray = import_ray()
        started_here = False
        env = {"env_vars": worker.single_thread_env()}
        import signal
        import threading

        main_thread = threading.current_thread() is threading.main_thread()
        sigterm = signal.getsignal(signal.SIGTERM) if main_thread else None
        if not ray.is_initialized():
            if self.address:
                ray.init(address=self.address, runtime_env=env, log_to_driver=False)
            else:
                ray.init(num_cpus=self.workers, runtime_env=env, include_dashboard=False, log_to_driver=False)
            started_here = True
        reaper = None
        if started_here and not self.address:
            from graspsim.parallel.reaper import Reaper

            reaper = Reaper()  # a SIGKILL of this process must not leave the local Ray instance's agents behind
        if main_thread and sigterm is not None:
            signal.signal(signal.SIGTERM, sigterm)  # ray.init installs its own: keep the sweep's (interrupted run)
        remote = ray.remote(num_cpus=1, max_retries=0)(_run_chunk_remote)
        running = []
        try:
            jobs_ref = ray.put(jobs)
            batches = chunked(tasks, chunk)
            for batch in batches:
                running.append(remote.remote(jobs_ref, self.cache_dir, batch, self.cache_writable))
                if len(running) >= 2 * self.workers:
                    break
            while running:
                ready, running = ray.wait(running, num_returns=1)
                for ref in ready:
                    yield from ray.get(ref)
                    nxt = next(batches, None)
                    if nxt is not None:
                        running.append(remote.remote(jobs_ref, self.cache_dir, nxt, self.cache_writable))
        except BaseException:  # interrupted or failed: stop the chunks still running on the cluster
            for ref in running:
                try:
                    ray.cancel(ref, force=True)
                except Exception:  # noqa: BLE001 - best effort, the store keeps what finished
                    pass
            raise
        finally:
            if started_here:
                ray.shutdown()
            if reaper is not None:
                reaper.close()

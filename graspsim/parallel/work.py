"""Work splitting: scenarios -> jobs (one per scenario hash) -> tasks (warm-start chains not yet stored) -> chunks.

A scenario's hash is the SHA-256 of its file's bytes and, for a mesh object,
of the mesh file's bytes: editing either starts a fresh set of rows, while
rerunning the same files resumes. Steps are numbered in the order of the
scenario's SweepSpec (``step`` 0, 1, ...), the same order as ``graspsim run``.

The unit of work is a warm-start chain (graspsim.sweep.chains): L consecutive
steps run in order after ``start_chain()``; L is 1 for stateless steps. A task
names its steps by index only; the worker computes each step's parameter
values from its index (``SweepSpec.point(k)``), so nothing is allocated per
step up front whatever the sweep's length.
"""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass

from graspsim.scenario.schema import Scenario
from graspsim.store.records import ScenarioInfo
from graspsim.sweep.chains import chain_length


@dataclass(frozen=True)
class Job:
    """One scenario to sweep: the scenario, its hash, its step kind and the modules that register step kinds.

    modules : names of modules a fresh worker process imports so that ``make_step`` there finds the same
        kinds as here (step classes and factories of registered kinds).
    chain : steps per warm-start chain of its step (graspsim.sweep.chains; 1 for stateless steps).
    """

    scenario: Scenario
    info: ScenarioInfo
    modules: tuple[str, ...]
    chain: int = 1

    @property
    def hash(self) -> str:
        return self.info.hash


@dataclass(frozen=True)
class Task:
    """Steps ``start .. stop - 1`` of one warm-start chain of job ``scenario_hash``, run in order after
    ``start_chain()``; ``start`` is the chain's first step. Outcomes are returned for the steps in ``emit``
    (all of them when None): a chain resumed in its middle recomputes the steps already stored without
    storing them again."""

    scenario_hash: str
    start: int
    stop: int
    emit: tuple[int, ...] | None = None

    @property
    def steps(self) -> tuple[int, ...] | range:
        """The steps whose outcomes this task returns."""
        return range(self.start, self.stop) if self.emit is None else self.emit

    @property
    def size(self) -> int:
        """Steps computed."""
        return self.stop - self.start


def scenario_hash(scenario: Scenario) -> str:
    """Hex SHA-256 identifying a scenario's results: file bytes (+ mesh file bytes)."""
    h = hashlib.sha256(b"graspsim-scenario-v1|")
    h.update((scenario.sha256 or repr(scenario)).encode())
    mesh = scenario.object.mesh
    if scenario.object.kind == "mesh" and mesh is not None:
        h.update(b"|mesh|")
        h.update(hashlib.sha256(mesh.read_bytes()).digest())
    return h.hexdigest()


def _registry_modules(step: object) -> tuple[str, ...]:
    from graspsim.sweep import step as step_mod

    mods = [type(step).__module__]
    mods += [getattr(f, "__module__", None) for _, f in step_mod._FACTORIES]  # read-only look at the registry
    return tuple(dict.fromkeys(m for m in mods if m and m in sys.modules and m != "__main__"))


def make_jobs(scenarios: Iterable[Scenario]) -> list[Job]:
    """A Job per distinct scenario (duplicates by hash dropped), its step built once here to validate it.

    Raises ScenarioError (from ``make_step``) before anything runs when a scenario has no step kind
    or its step refuses it.
    """
    from graspsim.sweep.step import make_step

    jobs: dict[str, Job] = {}
    for sc in scenarios:
        h = scenario_hash(sc)
        if h in jobs:
            continue
        kind, step = make_step(sc)
        info = ScenarioInfo(hash=h, name=sc.name, source=str(sc.source) if sc.source else None, step_kind=kind,
                            steps_total=len(sc.sweep), parameters=sc.sweep.names, columns=tuple(step.columns),
                            units=dict(step.units))
        jobs[h] = Job(sc, info, _registry_modules(step), chain_length(step))
    return list(jobs.values())


def pending_tasks(jobs: Iterable[Job], finished: Mapping[str, set[int]]) -> Iterator[Task]:
    """A task per warm-start chain with a step not in ``finished[hash]``, job by job, in sweep order.

    Lazy: steps are visited by index, nothing is allocated per step.
    """
    for job in jobs:
        done = finished.get(job.hash, set())
        n, length = len(job.scenario.sweep), job.chain
        if length == 1:
            for k in range(n):
                if k not in done:
                    yield Task(job.hash, k, k + 1)
            continue
        for start in range(0, n, length):
            stop = min(start + length, n)
            todo = [k for k in range(start, stop) if k not in done]
            if not todo:
                continue
            if len(todo) == stop - start:
                yield Task(job.hash, start, stop)
            else:  # resumed mid-chain: recompute from the chain's first step, store only what is missing
                yield Task(job.hash, start, todo[-1] + 1, tuple(todo))


def chunk_size(n_steps: int, workers: int, largest: int = 16) -> int:
    """Steps per chunk: about 8 chunks per worker, 1 to ``largest`` steps each.

    Small chunks keep rows streaming and a kill loses little work; a few steps per chunk
    amortise the per-message cost on sweeps of many fast steps. A chunk holds whole chains,
    at least one.
    """
    return max(1, min(largest, n_steps // (8 * max(workers, 1))))


def chunked(tasks: Iterable[Task], size: int) -> Iterator[list[Task]]:
    """``tasks`` in consecutive lists computing about ``size`` steps each (at least one task; the last may
    be smaller)."""
    batch: list[Task] = []
    steps = 0
    for t in tasks:
        batch.append(t)
        steps += getattr(t, "size", 1)
        if steps >= size:
            yield batch
            batch, steps = [], 0
    if batch:
        yield batch

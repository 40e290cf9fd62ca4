"""Work splitting: scenarios -> jobs (one per scenario hash) -> tasks (one per step not yet stored) -> chunks.

A scenario's hash is the SHA-256 of its file's bytes and, for a mesh object,
of the mesh file's bytes: editing either starts a fresh set of rows, while
rerunning the same files resumes. Steps are numbered in the order of the
scenario's SweepSpec (``step`` 0, 1, ...), the same order as ``graspsim run``.
"""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass

from graspsim.scenario.schema import Scenario
from graspsim.store.records import ScenarioInfo


@dataclass(frozen=True)
class Job:
    """One scenario to sweep: the scenario, its hash, its step kind and the modules that register step kinds.

    modules : names of modules a fresh worker process imports so that ``make_step`` there finds the same
        kinds as here (step classes and factories of registered kinds).
    """

    scenario: Scenario
    info: ScenarioInfo
    modules: tuple[str, ...]

    @property
    def hash(self) -> str:
        return self.info.hash


@dataclass(frozen=True)
class Task:
    """One step to run: which job (its hash), the step index, and the parameter values."""

    scenario_hash: str
    step: int
    params: Mapping[str, float]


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
        jobs[h] = Job(sc, info, _registry_modules(step))
    return list(jobs.values())


def pending_tasks(jobs: Iterable[Job], finished: Mapping[str, set[int]]) -> Iterator[Task]:
    """Tasks of every step not in ``finished[hash]``, job by job, in sweep order."""
    for job in jobs:
        done = finished.get(job.hash, set())
        for i, params in enumerate(job.scenario.sweep.points()):
            if i not in done:
                yield Task(job.hash, i, params)


def chunk_size(n_tasks: int, workers: int, largest: int = 16) -> int:
    """Steps per chunk: about 8 chunks per worker, 1 to ``largest`` steps each.

    Small chunks keep rows streaming and a kill loses little work; a few steps per chunk
    amortise the per-message cost on sweeps of many fast steps.
    """
    return max(1, min(largest, n_tasks // (8 * max(workers, 1))))


def chunked(tasks: Iterable[Task], size: int) -> Iterator[list[Task]]:
    """``tasks`` in consecutive lists of ``size`` (the last may be shorter)."""
    batch: list[Task] = []
    for t in tasks:
        batch.append(t)
        if len(batch) == size:
            yield batch
            batch = []
    if batch:
        yield batch

"""The paper replay: a registry of experiments, each running scenarios and combining them into figures.

An experiment is a function of an :class:`ExperimentContext` returning an
:class:`ExperimentResult` (its figures and the numbers that back the paper's
claim). Modules add experiments with :func:`register_experiment` at import
and list themselves in :data:`EXPERIMENT_MODULES` (or call
:func:`add_experiment_module`), so ``graspsim paper`` finds them.
Scenario runs land in ``OUT/runs/<scenario name>/`` (each a normal
``graspsim run`` folder, with its ``run.rrd`` and ``map.png`` when recording);
figures in ``OUT/``; a summary in ``OUT/paper.json``, whose ``status`` is
``running``, then ``complete``, or ``failed`` (with ``error``) / ``interrupted``.
A folder holding a failed, interrupted or dead replay is replaced without ``--force``.
"""

from __future__ import annotations

import importlib
import json
import os
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from graspsim.errors import InvalidInputError
from graspsim.resources import scenarios_dir as builtin_scenarios_dir
from graspsim.scenario import load_scenario
from graspsim.sweep.output import package_versions, prepare_out_dir, write_json
from graspsim.sweep.runner import SweepResult, run_sweep

#: Modules whose import registers experiments, in replay order.
EXPERIMENT_MODULES: list[str] = ["graspsim.paper.planar", "graspsim.paper.paper3d"]
#: paper.json statuses of a replay that ended without finishing: a new replay replaces it without --force
UNFINISHED = ("failed", "interrupted")


@dataclass
class ExperimentContext:
    """What an experiment gets: the output folder, the scenario folder, the progress and recording flags.

    scenarios_dir : where scenario files are read; default the built-in ones (graspsim.resources).
    record : each scenario run also writes ``run.rrd`` and ``map.png`` (graspsim.record.Recorder).
    make_recorder : ``make_recorder(run_folder) -> recorder`` for each scenario run, instead of the
        default recorder (``graspsim replay`` passes its own); implies recording.
    """

    out: Path
    scenarios_dir: Path = field(default_factory=builtin_scenarios_dir)
    progress: bool = True
    record: bool = False
    make_recorder: Callable[[Path], object] | None = None
    _runs: dict[str, SweepResult] = field(default_factory=dict)

    def run_scenario(self, file: str) -> SweepResult:
        """Run scenario ``file`` (relative to scenarios_dir) into ``out/runs/<name>``; once per replay."""
        if file not in self._runs:
            scenario = load_scenario(self.scenarios_dir / file)
            folder = self.out / "runs" / scenario.name
            recorder = None
            if self.make_recorder is not None:
                recorder = self.make_recorder(folder)
            elif self.record:
                from graspsim.record import Recorder

                recorder = Recorder(folder / "run.rrd", png=folder / "map.png")
            self._runs[file] = run_sweep(scenario, folder, force=True, progress=self.progress, recorder=recorder)
        return self._runs[file]


@dataclass(frozen=True)
class ExperimentResult:
    """Figures written [paths] and the numbers checked against the paper's claim (JSON-ready)."""

    figures: tuple[Path, ...]
    findings: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Experiment:
    """One replayed experiment: a short name (``fig8``), a title, and its function."""

    name: str
    title: str
    run: Callable[[ExperimentContext], ExperimentResult]


EXPERIMENTS: dict[str, Experiment] = {}


def register_experiment(name: str, title: str) -> Callable:
    """Decorator registering ``func(ctx) -> ExperimentResult`` as experiment ``name``."""

    def deco(func: Callable[[ExperimentContext], ExperimentResult]):
        EXPERIMENTS[name] = Experiment(name, title, func)
        return func

    return deco


def add_experiment_module(module: str) -> None:
    """Have ``graspsim paper`` import ``module`` (which registers experiments) after the current ones."""
    if module not in EXPERIMENT_MODULES:
        EXPERIMENT_MODULES.append(module)


def load_experiments() -> dict[str, Experiment]:
    """Import every experiment module and return the registry (in registration order)."""
    for module in EXPERIMENT_MODULES:
        importlib.import_module(module)
    return EXPERIMENTS


def unfinished_replay(out: Path) -> str | None:
    """Why the replay in ``out`` is safe to replace without ``--force``, or None.

    It is when its paper.json says ``failed`` or ``interrupted``, or ``running`` by a process of
    this machine that no longer exists (killed).
    """
    try:
        summary = json.loads((out / "paper.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    status = summary.get("status")
    if status in UNFINISHED:
        return f"its paper.json says {status!r}"
    pid = summary.get("pid")
    if status == "running" and summary.get("host") == socket.gethostname() and isinstance(pid, int):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return f"the replay that wrote it (process {pid}) is gone"
        except OSError:
            return None
    return None


def replay(out: str | Path, names: list[str] | None = None, *, force: bool = False, progress: bool = True,
           record: bool = False, scenarios_dir: Path | None = None, log: Callable[[str], None] = print) -> dict:
    """Run the experiments ``names`` (default all) into ``out``; returns the paper.json summary.

    record : also write each scenario run's ``run.rrd`` and ``map.png``. A failure marks
    paper.json ``failed`` with the error (``interrupted`` on Ctrl-C) before it propagates.
    """
    experiments = load_experiments()
    names = list(experiments) if not names else names
    unknown = [n for n in names if n not in experiments]
    if unknown:
        raise InvalidInputError(f"unknown experiment(s) {', '.join(unknown)}; known: {', '.join(experiments)}")
    out = Path(out)
    if not force and out.is_dir():
        why = unfinished_replay(out)
        if why is not None:
            log(f"replacing the unfinished paper replay in {out} ({why})")
            force = True
    out = prepare_out_dir(out, force, marker="paper.json")
    ctx = ExperimentContext(out=out, scenarios_dir=scenarios_dir or builtin_scenarios_dir(), progress=progress,
                            record=record)
    summary: dict = {"started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                     "versions": package_versions(), "status": "running", "pid": os.getpid(),
                     "host": socket.gethostname(), "recordings": record, "experiments": {}}
    write_json(out / "paper.json", summary)
    t0 = time.perf_counter()
    try:
        for name in names:
            exp = experiments[name]
            t1 = time.perf_counter()
            result = exp.run(ctx)
            summary["experiments"][name] = {
                "title": exp.title,
                "figures": [str(p.relative_to(out)) for p in result.figures],
                "findings": result.findings,
                "wall_time_s": time.perf_counter() - t1,
            }
            write_json(out / "paper.json", summary)
            for p in result.figures:
                log(f"{name}: {exp.title}: {p}")
    except BaseException as exc:
        status = "interrupted" if isinstance(exc, KeyboardInterrupt) else "failed"
        summary.update(status=status, error=f"{type(exc).__name__}: {exc}", wall_time_s=time.perf_counter() - t0,
                       runs=_runs(ctx, out))
        write_json(out / "paper.json", summary)
        raise
    summary.update(status="complete", wall_time_s=time.perf_counter() - t0, runs=_runs(ctx, out))
    write_json(out / "paper.json", summary)
    return summary


def _runs(ctx: ExperimentContext, out: Path) -> dict[str, str]:
    return {k: str(v.out.relative_to(out)) for k, v in ctx._runs.items()}

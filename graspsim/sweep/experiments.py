"""The paper replay: a registry of experiments, each running scenarios and combining them into figures.

An experiment is a function of an :class:`ExperimentContext` returning an
:class:`ExperimentResult` (its figures and the numbers that back the paper's
claim). Modules add experiments with :func:`register_experiment` at import
and list themselves in :data:`EXPERIMENT_MODULES` (or call
:func:`add_experiment_module`), so ``graspsim paper`` finds them.
Scenario runs land in ``OUT/runs/<scenario name>/`` (each a normal
``graspsim run`` folder); figures in ``OUT/``; a summary in ``OUT/paper.json``.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from graspsim.errors import InvalidInputError
from graspsim.scenario import load_scenario
from graspsim.sweep.output import package_versions, prepare_out_dir, write_json
from graspsim.sweep.runner import SweepResult, run_sweep

#: Where the scenario files of the repository live (scenarios/ at the repo root).
SCENARIOS_DIR = Path(__file__).resolve().parents[2] / "scenarios"

#: Modules whose import registers experiments, in replay order.
EXPERIMENT_MODULES: list[str] = ["graspsim.sweep.planar_paper", "graspsim.sweep.paper3d"]


@dataclass
class ExperimentContext:
    """What an experiment gets: the output folder, the scenario folder, the progress flag."""

    out: Path
    scenarios_dir: Path = SCENARIOS_DIR
    progress: bool = True
    _runs: dict[str, SweepResult] = field(default_factory=dict)

    def run_scenario(self, file: str) -> SweepResult:
        """Run scenario ``file`` (relative to scenarios_dir) into ``out/runs/<name>``; once per replay."""
        if file not in self._runs:
            scenario = load_scenario(self.scenarios_dir / file)
            self._runs[file] = run_sweep(scenario, self.out / "runs" / scenario.name, force=True,
                                         progress=self.progress)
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


def replay(out: str | Path, names: list[str] | None = None, *, force: bool = False, progress: bool = True,
           scenarios_dir: Path | None = None, log: Callable[[str], None] = print) -> dict:
    """Run the experiments ``names`` (default all) into ``out``; returns the paper.json summary."""
    experiments = load_experiments()
    names = list(experiments) if not names else names
    unknown = [n for n in names if n not in experiments]
    if unknown:
        raise InvalidInputError(f"unknown experiment(s) {', '.join(unknown)}; known: {', '.join(experiments)}")
    out = prepare_out_dir(out, force, marker="paper.json")
    ctx = ExperimentContext(out=out, scenarios_dir=scenarios_dir or SCENARIOS_DIR, progress=progress)
    summary: dict = {"started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
                     "versions": package_versions(), "status": "running", "experiments": {}}
    write_json(out / "paper.json", summary)
    t0 = time.perf_counter()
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
    summary.update(status="complete", wall_time_s=time.perf_counter() - t0,
                   runs={k: str(v.out.relative_to(out)) for k, v in ctx._runs.items()})
    write_json(out / "paper.json", summary)
    return summary

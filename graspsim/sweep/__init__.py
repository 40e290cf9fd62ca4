"""Sweeps: run a scenario's steps into a folder (results.csv, meta.json, plots).

Pipeline: scenario -> :func:`make_step` (a :class:`Step` per scenario kind) ->
:func:`run_sweep` (rows flushed to ``results.csv`` as each step finishes) ->
:func:`plot_sweep`. The built-in step kinds register themselves on import here:
``measure`` (:mod:`graspsim.sweep.measure_step`) and ``robot``
(:mod:`graspsim.sweep.robot_step`). The paper's experiments, which combine several
runs into figures, are in :mod:`graspsim.paper`.
"""

from graspsim.sweep.output import prepare_out_dir
from graspsim.sweep.plots import plot_sweep, read_csv
from graspsim.sweep.runner import SweepResult, run_sweep
from graspsim.sweep.step import Step, make_step, register_step, registered_steps
from graspsim.sweep import measure_step as _measure_step  # noqa: F401  registers the "measure" step kind
from graspsim.sweep import robot_step as _robot_step  # noqa: F401  registers the "robot" step kind

__all__ = [
    "Step",
    "SweepResult",
    "make_step",
    "plot_sweep",
    "prepare_out_dir",
    "read_csv",
    "register_step",
    "registered_steps",
    "run_sweep",
]

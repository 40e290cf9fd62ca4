"""The paper replay (``graspsim paper``, ``graspsim replay fig8``): the experiments of Kim et al. 2011, section 4.

:mod:`graspsim.paper.experiments` holds the registry (:func:`register_experiment`,
:func:`load_experiments`, :func:`replay`); :mod:`graspsim.paper.planar` the planar
experiments (Figs. 7-10) with their drawing :mod:`graspsim.paper.planar_figure`;
:mod:`graspsim.paper.paper3d` the 3D ones (Figs. 12-13, 15). Every experiment runs
built-in scenarios through the generic sweep runner (:mod:`graspsim.sweep`).
"""

from graspsim.paper.experiments import (
    EXPERIMENT_MODULES,
    EXPERIMENTS,
    Experiment,
    ExperimentContext,
    ExperimentResult,
    add_experiment_module,
    load_experiments,
    register_experiment,
    replay,
)

__all__ = [
    "EXPERIMENTS",
    "EXPERIMENT_MODULES",
    "Experiment",
    "ExperimentContext",
    "ExperimentResult",
    "add_experiment_module",
    "load_experiments",
    "register_experiment",
    "replay",
]

"""One object at one resolution: model -> marching cubes -> decimation -> metres."""

from __future__ import annotations

import numpy as np

from .mesher import mesh_sdf
from .models import MODELS
from .qem import decimate

RESOLUTIONS = ("coarse", "fine")
#: face budget of each resolution (a closed mesh of genus 0 has an even face count)
BUDGETS = {"coarse": 1000, "fine": 10000}


def build_object(name: str, resolution: str) -> tuple[np.ndarray, np.ndarray]:
    """Mesh the built-in object ``name`` at ``resolution`` ("coarse" or "fine").

    Returns ``vertices (n, 3) float64 [m]`` and ``faces (m, 3) int64``, closed and
    outward oriented, with ``m == BUDGETS[resolution]``.
    """
    if name not in MODELS:
        raise KeyError(f"unknown object {name!r}; known: {sorted(MODELS)}")
    if resolution not in BUDGETS:
        raise KeyError(f"unknown resolution {resolution!r}; known: {list(RESOLUTIONS)}")
    model = MODELS[name]
    step = model.step_fine if resolution == "fine" else model.step_coarse
    v, f = mesh_sdf(model.sdf, np.array(model.lower), np.array(model.upper), step)
    v, f = decimate(v, f, BUDGETS[resolution])
    if len(f) != BUDGETS[resolution]:
        raise RuntimeError(f"{name} {resolution}: decimation stopped at {len(f)} faces")
    return v * model.scale, f

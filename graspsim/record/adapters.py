"""A step state for steps without ``last_state()``: rebuilt from the step's attributes and its CSV row.

Used for steps that expose ``ows`` (and, for the robot step, ``scene`` with the posed
MuJoCo ``model`` / ``data`` and ``object_pose``) but do not hand over what they
computed. The contacts come from the row's ``c{i}_x, c{i}_y[, c{i}_z]`` [m], their
max forces from ``F_{i}`` [N] (else the scenario's), normals from the surface; the
quality is left for the recorder to compute. A step defining ``last_state()`` wins.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

AXES = "xyz"


def state_from_row(step, row: Mapping, scenario=None) -> dict | None:
    """A ``last_state()``-style dict for ``step`` after it returned ``row``; None without ``step.ows``."""
    ows = getattr(step, "ows", None)
    if ows is None:
        return None
    from graspsim import Contact

    ax = AXES[: ows.dim]
    measure = getattr(scenario, "measure", None)
    friction = float(getattr(measure, "friction", 0.3))
    default_force = float(getattr(measure, "max_force", 1.0))
    specs = tuple(getattr(scenario, "contacts", ()) or ())
    contacts, forces = [], []
    columns = tuple(getattr(step, "columns", ()))
    i = 1
    while all(row.get(f"c{i}_{a}") is not None for a in ax):
        coords = [row[f"c{i}_{a}"] for a in ax]
        if f"F_{i}" in columns:  # the step computes each finger's force: missing = no force (unreached)
            force = row.get(f"F_{i}")
        else:
            force = specs[i - 1].max_force if i <= len(specs) else default_force
        mu = specs[i - 1].friction if i <= len(specs) else friction
        if force is not None and float(force) > 0:  # a singular finger (F = 0) is no contact
            p = np.array(coords, float)
            _, _, normal, _ = ows.closest(p)
            contacts.append(Contact(p, normal, float(mu), float(force)))
            forces.append(float(force))
        i += 1
    state: dict = {"ows": ows, "contacts": tuple(contacts), "forces": np.array(forces)}
    res = [row.get(f"residual_{k}") for k in (1, 2, 3)]
    if all(r is not None for r in res):
        state["residuals"] = np.array(res, float)
    scene = getattr(step, "scene", None)
    if scene is not None and getattr(scene, "model", None) is not None:
        state["model"], state["data"] = scene.model, scene.data
    pose = getattr(step, "object_pose", None)
    if pose is not None:
        state["object_pose"] = pose
    return state

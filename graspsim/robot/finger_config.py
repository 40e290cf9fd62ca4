"""Fig. 15: the same contact points, the palm moved toward the object step by step.

A box (trimesh) sits at ``DEFAULT_OBJECT_POSITION``, axes as the world's. The palm
approaches along world +x, thumb (palm +x) up along world +z. Finger 1 presses on the
top face, fingers 2 and 3 on the bottom face, all at the same depth along the
approach axis; ``distance`` is the gap from the palm surface to the box's near face.
Smaller gaps make the fingers bend more.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspsim.robot.model import DEFAULT_OBJECT_POSITION
from graspsim.robot.pipeline import Robot

#: Palm rotation: columns are palm x, y, z in world (thumb up, approach +x).
PALM_ROTATION = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])


@dataclass(frozen=True)
class FingerConfigPoint:
    """One palm distance of the sweep.

    distance : [m] palm surface to the box's near face. forces : (3,) float [N] F_i.
    measure : M [N] or None. residuals : (3,) [m]. converged : IK converged.
    bend : (3,) float [rad], prox + dist flexion of each finger. q : (nq,) [rad].
    """

    distance: float
    forces: np.ndarray
    measure: float | None
    residuals: np.ndarray
    converged: bool
    bend: np.ndarray
    q: np.ndarray


def box_targets(size=(0.06, 0.08, 0.06), depth: float = 0.5, spacing: float = 0.025):
    """Contact targets (object frame, box centred at 0) for the sweep.

    size : (3,) box extents [m] along world x (approach), y, z (squeeze). depth : where
    the contacts sit along the approach extent, 0 = near face, 1 = far face.
    spacing : half-distance [m] between fingers 2 and 3 along y.
    """
    a, _, w = size
    x = -a / 2 + depth * a
    return [
        (np.array([x, 0.0, w / 2]), np.array([0.0, 0.0, 1.0])),
        (np.array([x, -spacing, -w / 2]), np.array([0.0, 0.0, -1.0])),  # finger 2 at palm +y = world -y
        (np.array([x, spacing, -w / 2]), np.array([0.0, 0.0, -1.0])),
    ]


def finger_configuration_sweep(
    distances,
    robot: Robot | None = None,
    size=(0.06, 0.08, 0.06),
    depth: float = 0.5,
    friction: float = 0.3,
    edges: int = 8,
    measure: bool = True,
) -> list[FingerConfigPoint]:
    """F_i (and M when ``measure``) for each palm ``distance`` [m], in the given order,
    each IK warm-started from the previous one."""
    import trimesh

    base = robot if robot is not None else Robot.load()
    scene = base.with_object(trimesh.creation.box(extents=size), (DEFAULT_OBJECT_POSITION, np.eye(3)))
    targets = box_targets(size, depth)
    near_face = DEFAULT_OBJECT_POSITION[0] - size[0] / 2
    q = None
    out = []
    for dist in distances:
        palm = (np.array([near_face - dist, 0.0, DEFAULT_OBJECT_POSITION[2]]), PALM_ROTATION)
        res = scene.step(targets, palm, q, friction=friction, edges=edges, measure=measure)
        q = res.q
        bend = np.array([res.q[f.qpos[1]] + res.q[f.qpos[2]] for f in scene.fingers])
        out.append(FingerConfigPoint(float(dist), res.forces, res.measure, res.residuals, res.converged, bend, res.q))
    return out

"""Penetration of the hand into the object, from MuJoCo's collision detection.

After ``mj_kinematics`` + ``mj_collision`` every active contact between an object
geom and a robot geom carries a signed distance ``dist`` (negative = overlap).
MuJoCo collides a mesh as its CONVEX HULL: depths are exact for convex objects and,
for a non-convex object, measured against its hull (a fingertip resting in a
concavity reads as penetrating the hull). See docs/robot.md.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from graspsim.robot.model import Finger


@dataclass(frozen=True)
class Penetration:
    """Worst overlap between robot and object.

    depth : float [m] >= 0, the deepest overlap over all robot geoms (0 = none).
    per_finger : (3,) float [m] >= 0, the deepest overlap of each finger's geoms.
    palm_arm : float [m] >= 0, the deepest overlap of any other robot geom (palm, arm).
    geom : name of the deepest-penetrating robot geom, "" when none.
    """

    depth: float
    per_finger: np.ndarray
    palm_arm: float
    geom: str


def penetration(
    model: mujoco.MjModel, data: mujoco.MjData, fingers: tuple[Finger, ...], object_geom: int
) -> Penetration:
    """Run MuJoCo collision detection at ``data.qpos`` and measure overlaps with
    ``object_geom`` (geom id). Overwrites kinematics and contacts in ``data``."""
    mujoco.mj_kinematics(model, data)
    mujoco.mj_collision(model, data)
    owner = {g: k for k, f in enumerate(fingers) for g in f.geoms}
    per_finger = np.zeros(len(fingers))
    other = 0.0
    worst, worst_geom = 0.0, -1
    for c in data.contact[: data.ncon]:
        if object_geom not in (c.geom1, c.geom2):
            continue
        robot_geom = c.geom2 if c.geom1 == object_geom else c.geom1
        depth = max(0.0, -float(c.dist))
        k = owner.get(robot_geom)
        if k is None:
            other = max(other, depth)
        else:
            per_finger[k] = max(per_finger[k], depth)
        if depth > worst:
            worst, worst_geom = depth, robot_geom
    name = (model.geom(worst_geom).name or f"geom {worst_geom}") if worst_geom >= 0 else ""
    return Penetration(depth=worst, per_finger=per_finger, palm_arm=other, geom=name)

"""Penetration of the hand into the object.

Fingertips: exact, from the sphere-mesh distance of each tip
(:mod:`graspsim.robot.touch`, passed in as ``tip_gaps``). Every other robot geom
(finger links, palm, arm): MuJoCo's collision detection (``mj_kinematics`` +
``mj_collision``; each active contact's signed ``dist``, negative = overlap)
against the object's collision geoms. MuJoCo collides each mesh geom as its convex
hull, so a non-convex object is given as its convex decomposition
(graspsim.robot.model.add_object, graspsim.physics.decomposition): depths are exact
for convex objects and within the decomposition's deviation from the surface (about
a millimetre, docs/collision.md) otherwise. Without ``tip_gaps`` the tips are measured
by MuJoCo like the other geoms.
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
    per_finger : (n,) float [m] >= 0, the deepest overlap of each finger's geoms.
    palm_arm : float [m] >= 0, the deepest overlap of any other robot geom (palm, arm).
    geom : name of the deepest-penetrating robot geom, "" when none.
    """

    depth: float
    per_finger: np.ndarray
    palm_arm: float
    geom: str


def penetration(
    model: mujoco.MjModel, data: mujoco.MjData, fingers: tuple[Finger, ...], object_geom, tip_gaps=None
) -> Penetration:
    """Run MuJoCo collision detection at ``data.qpos`` and measure overlaps with the
    object's geoms ``object_geom`` (one geom id or a collection of ids). ``tip_gaps``:
    optional (n_fingers,) exact sphere-mesh gaps [m] of the fingertips (negative =
    overlap); the tips' MuJoCo contacts are then ignored. Overwrites kinematics and
    contacts in ``data``."""
    objects = {int(object_geom)} if np.ndim(object_geom) == 0 else {int(g) for g in object_geom}
    mujoco.mj_kinematics(model, data)
    mujoco.mj_collision(model, data)
    owner = {g: k for k, f in enumerate(fingers) for g in f.geoms}
    per_finger = np.zeros(len(fingers))
    other = 0.0
    worst, worst_geom = 0.0, -1
    tips: dict[int, int] = {}
    if tip_gaps is not None:
        for k, (f, gap) in enumerate(zip(fingers, tip_gaps)):
            tip = f.tip_geom if f.tip_geom >= 0 else mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM,
                                                                       f"tip{f.number}_geom")
            tips[tip] = k
            depth = max(0.0, -float(gap))
            per_finger[k] = max(per_finger[k], depth)
            if depth > worst:
                worst, worst_geom = depth, tip
    for c in data.contact[: data.ncon]:
        if c.geom1 in objects:
            robot_geom = c.geom2
        elif c.geom2 in objects:
            robot_geom = c.geom1
        else:
            continue
        if robot_geom in tips or robot_geom in objects:
            continue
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

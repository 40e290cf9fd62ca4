"""How true is MuJoCo's contact at the fingertips? Depth and normal against the exact mesh.

For a simulation scene (graspsim.physics.scene) at its initial state (the IK pose),
each fingertip sphere's contact as MuJoCo computes it with the scene's collision
geometry (``mj_collision`` with a temporary margin, so touching and nearly
touching pairs are reported) is compared with the exact sphere-mesh distance and
normal (graspsim.robot.touch): the depth error is ``|dist_MuJoCo - gap_exact|``
[m], the normal error the angle between MuJoCo's contact normal and the exact
one [rad]. ``benchmarks/bench_collision.py`` prints the table over the paper's
sweeps (docs/collision.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from graspsim.robot.touch import index, touch_at

#: margin [m] added to the tips while probing (pairs up to this far apart are reported)
PROBE_MARGIN = 0.002


@dataclass(frozen=True)
class TipCheck:
    """One fingertip: finger number, exact gap [m] (distance - radius, < 0 overlap),
    MuJoCo's distance [m] (nan when MuJoCo reports no contact within the margin),
    depth_error [m], normal_error [rad] (nan without a contact), contacts: how many
    MuJoCo contacts the tip has with the object."""

    finger: int
    gap: float
    mujoco_dist: float
    depth_error: float
    normal_error: float
    contacts: int


def tip_contacts(sim) -> list[TipCheck]:
    """Compare MuJoCo's fingertip contacts of ``sim`` (a SimScene, at its current state)
    with the exact sphere-mesh geometry."""
    return compare_tips(sim.model, sim.data, sim.mesh, sim.object_body, sim.tip_geoms, sim.object_geoms,
                        sim.finger_geoms)


def compare_tips(m, d, mesh, object_body: int, tip_geoms, object_geoms, finger_of=None) -> list[TipCheck]:
    """As :func:`tip_contacts` for any compiled model: ``tip_geoms`` sphere geom ids,
    ``object_geoms`` the object's collision geoms on body ``object_body``, ``mesh`` the
    object's trimesh (body frame). finger_of : geom id -> finger number (default: 1, 2, ...
    in the order of ``tip_geoms``). ``d`` must hold the state to check."""
    ix = index(mesh)
    obj = {int(g) for g in object_geoms}
    tip_geoms = [int(g) for g in tip_geoms]
    finger_of = finger_of or {g: k for k, g in enumerate(tip_geoms, start=1)}
    saved = m.geom_margin.copy()
    try:
        for g in tip_geoms:
            m.geom_margin[g] = PROBE_MARGIN
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        found: dict[int, list[tuple[float, np.ndarray]]] = {g: [] for g in tip_geoms}
        for c in d.contact[: d.ncon]:
            if c.geom1 in obj and c.geom2 in found:
                tip, sign = c.geom2, 1.0
            elif c.geom2 in obj and c.geom1 in found:
                tip, sign = c.geom1, -1.0
            else:
                continue
            found[tip].append((float(c.dist), sign * np.asarray(c.frame[:3], float)))
    finally:
        m.geom_margin[:] = saved
        mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
    R = d.xmat[object_body].reshape(3, 3)
    t = d.xpos[object_body]
    out = []
    for g in tip_geoms:
        centre = (d.geom_xpos[g] - t) @ R
        r = float(m.geom_size[g, 0])
        exact = touch_at(ix, centre, r, centre, np.array([0.0, 0.0, 1.0]))
        normals = [(centre - p) / np.linalg.norm(centre - p) for p in exact.points]
        finger = finger_of.get(g, 0)
        if not found[g]:
            out.append(TipCheck(finger, exact.gap, float("nan"), float("nan"), float("nan"), 0))
            continue
        dist, normal_world = min(found[g], key=lambda x: x[0])
        n_obj = normal_world @ R  # object frame
        err_n = min(float(np.arccos(np.clip(n_obj @ n, -1.0, 1.0))) for n in normals)
        out.append(TipCheck(finger, exact.gap, dist, abs(dist - exact.gap), err_n, len(found[g])))
    return out

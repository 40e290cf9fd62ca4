"""Settle a grasp, then push the object at one spot and see whether it holds.

The push is an applied force on the object body (``xfrc_applied``): a force ``f``
at a point fixed in the object (it moves with the body), along a direction fixed
in the object, converted to the wrench ``[f ; (p - c) x f]`` about the body's
centre of mass ``c``. Its magnitude rises linearly from 0 over ``ramp_s`` (no
impact overshoot) and then stays for ``hold_s``. Displacements are the object's
centre of mass and orientation relative to the palm frame (the world for the
point-finger scene), measured from the settled state.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from graspsim.physics.scene import SimScene
from graspsim.physics.settings import SimSettings


@dataclass(frozen=True)
class PushOutcome:
    """What one push did.

    force : [N] push magnitude. held : the object stayed (see SimSettings.slip_*).
    displacement : [m] and rotation : [rad], end of push vs settled (relative to the palm).
    drift, drift_rotation : [m], [rad], the motion during the hold phase only.
    penetration : [m] deepest contact overlap seen during the push.
    link_contact : a robot geom other than a fingertip touched the object.
    contact_forces : (n_fingers,) float [N], total contact force of each finger at the end.
    """

    force: float
    held: bool
    displacement: float
    rotation: float
    drift: float
    drift_rotation: float
    penetration: float
    link_contact: bool
    contact_forces: np.ndarray


@dataclass(frozen=True)
class Settled:
    """State after settling: a copy of the MjData and diagnostics.

    speed : [m/s] object speed at the end. penetration : [m]. contact_forces : (n,) [N]
    per finger. link_contact : as in PushOutcome. moved : [m] how far the object moved.
    """

    data: mujoco.MjData
    speed: float
    penetration: float
    contact_forces: np.ndarray
    link_contact: bool
    moved: float


def _pose(scene: SimScene) -> tuple[np.ndarray, np.ndarray]:
    """Object centre of mass and rotation in the palm frame."""
    d, b = scene.data, scene.object_body
    c, R = d.xipos[b].copy(), d.xmat[b].reshape(3, 3).copy()
    if scene.palm_site < 0:
        return c, R
    Rp = d.site_xmat[scene.palm_site].reshape(3, 3)
    tp = d.site_xpos[scene.palm_site]
    return Rp.T @ (c - tp), Rp.T @ R


def _angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    cos = (np.trace(Ra.T @ Rb) - 1.0) / 2.0
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))


def contact_state(scene: SimScene) -> tuple[float, np.ndarray, bool]:
    """(deepest overlap [m], per-finger contact force (n,) [N], link contact) now."""
    m, d = scene.model, scene.data
    objg = set(scene.object_geoms)
    nf = max(scene.finger_geoms.values(), default=0)
    forces = np.zeros(nf)
    depth, link = 0.0, False
    f6 = np.zeros(6)
    for k in range(d.ncon):
        c = d.contact[k]
        if c.geom1 in objg:
            other = c.geom2
        elif c.geom2 in objg:
            other = c.geom1
        else:
            continue
        depth = max(depth, -float(c.dist))
        mujoco.mj_contactForce(m, d, k, f6)
        num = scene.finger_geoms.get(int(other), 0)
        if other not in scene.tip_geoms:
            link = True
        if num > 0:
            forces[num - 1] += float(np.linalg.norm(f6[:3]))
    return depth, forces, link


def settle(scene: SimScene, settings: SimSettings) -> Settled:
    """Reset the scene and let the fingers close on the object for ``settle_s``."""
    scene.reset()
    m, d = scene.model, scene.data
    c0, _ = _pose(scene)
    for _ in range(int(round(settings.settle_s / m.opt.timestep))):
        mujoco.mj_step(m, d)
    c1, _ = _pose(scene)
    depth, forces, link = contact_state(scene)
    speed = float(np.linalg.norm(d.qvel[m.jnt_dofadr[m.body_jntadr[scene.object_body]]:][:3]))
    snap = mujoco.MjData(m)
    mujoco.mj_copyData(snap, m, d)
    return Settled(snap, speed, depth, forces, link, float(np.linalg.norm(c1 - c0)))


def push(scene: SimScene, settled: Settled, point: np.ndarray, direction: np.ndarray, force: float,
         settings: SimSettings) -> PushOutcome:
    """From ``settled``, push with ``force`` [N] at ``point`` (3,) along ``direction`` (3,),
    both in the object frame [m]; see the module docstring."""
    m, d = scene.model, scene.data
    mujoco.mj_copyData(d, m, settled.data)
    b = scene.object_body
    point = np.asarray(point, float)
    u = np.asarray(direction, float) / np.linalg.norm(direction)
    dt = m.opt.timestep
    n_ramp = int(round(settings.ramp_s / dt))
    n_hold = int(round(settings.hold_s / dt))
    c0, R0 = _pose(scene)
    c1, R1 = c0, R0
    depth = 0.0
    link = False
    xfrc = d.xfrc_applied
    for k in range(n_ramp + n_hold):
        scale = force * min(1.0, (k + 1) / max(n_ramp, 1))
        Rb = d.xmat[b].reshape(3, 3)
        pw = Rb @ point + d.xpos[b]
        f = scale * (Rb @ u)
        xfrc[b, :3] = f
        xfrc[b, 3:] = np.cross(pw - d.xipos[b], f)
        mujoco.mj_step(m, d)
        if k == n_ramp - 1:
            c1, R1 = _pose(scene)
        if k % 20 == 0:
            dep, _, lk = contact_state(scene)
            depth, link = max(depth, dep), link or lk
    xfrc[b] = 0.0
    c2, R2 = _pose(scene)
    dep, forces, lk = contact_state(scene)
    depth, link = max(depth, dep), link or lk
    disp, rot = float(np.linalg.norm(c2 - c0)), _angle(R0, R2)
    drift, drot = float(np.linalg.norm(c2 - c1)), _angle(R1, R2)
    held = (drift <= settings.slip_distance and drot <= settings.slip_angle
            and disp <= 10 * settings.slip_distance and rot <= 10 * settings.slip_angle)
    return PushOutcome(float(force), bool(held), disp, rot, drift, drot, depth, link, forces)

"""Settle a grasp, then push the object at one spot and see whether it holds.

The push is an applied force on the object body (``xfrc_applied``): a force ``f``
at a point fixed in the object (it moves with the body), along a direction fixed
in the object, converted to the wrench ``[f ; (p - c) x f]`` about the body's
centre of mass ``c``. Its magnitude rises linearly from 0 over ``ramp_s`` (no
impact overshoot) and then stays for ``hold_s``. Displacements are the object's
centre of mass and orientation relative to the palm frame (the world for the
point-finger scene), measured from the settled state.

With a force-controlled scene (``scene.controller == "force"``) the controller
(:mod:`graspsim.physics.controller`) runs before every physics step and is told the
push (the push is known to the controller). The motion is sampled every
``trace_every`` steps through ramp and hold: the strict hold test (default) needs
every sample under the thresholds; the trace's maxima are reported.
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

    force : [N] push magnitude. held : the object stayed, by the settings' hold test.
    displacement : [m] and rotation : [rad], end of push vs settled (relative to the palm).
    drift, drift_rotation : [m], [rad], the motion during the hold phase only.
    max_displacement, max_rotation : [m], [rad], the largest motion from the settled
    state over the whole sampled trace (ramp and hold).
    held_strict, held_lenient : the strict test (every sample under the thresholds) and
    the old one (hold-phase motion under them, end motion under 10 x them).
    unbalanced : control steps where the force controller could not meet the equilibrium.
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
    max_displacement: float = 0.0
    max_rotation: float = 0.0
    held_strict: bool = True
    held_lenient: bool = True
    unbalanced: int = 0


@dataclass(frozen=True)
class Settled:
    """State after settling: a copy of the MjData and diagnostics.

    speed : [m/s] object speed at the end. penetration : [m]. contact_forces : (n,) [N]
    per finger. link_contact : as in PushOutcome. moved : [m] how far the object moved.
    status : "ok" or why the grasp did not settle (see :func:`settle_status`).
    """

    data: mujoco.MjData
    speed: float
    penetration: float
    contact_forces: np.ndarray
    link_contact: bool
    moved: float
    status: str = "ok"

    @property
    def ok(self) -> bool:
        return self.status == "ok"


#: settle verdict thresholds: object speed [m/s], motion during the settle [m],
#: smallest contact force that counts as touching [N]
SETTLE_SPEED = 0.001
SETTLE_MOVE = 0.005
TOUCH_FORCE = 1e-3


def settle_status(speed: float, moved: float, forces: np.ndarray) -> str:
    """"ok", or the reasons (joined by "; ") why a settled grasp is not one."""
    why = [f"finger {i} not touching" for i, f in enumerate(forces, start=1) if f < TOUCH_FORCE]
    if moved > SETTLE_MOVE:
        why.append(f"object moved {1e3 * moved:.1f} mm while settling")
    if speed > SETTLE_SPEED:
        why.append(f"object still moving ({1e3 * speed:.1f} mm/s)")
    return "; ".join(why) or "ok"


def _controller(scene: SimScene, settings: SimSettings):
    from graspsim.physics.controller import make_controller

    ctl = scene.info.get("_controller")
    if ctl is None or ctl[0] is not settings:
        ctl = (settings, make_controller(scene, settings))
        scene.info["_controller"] = ctl
    return ctl[1]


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
    ctl = _controller(scene, settings)
    if ctl is not None:
        ctl.reset()
        ctl.damping = tuple(float(v) for v in settings.object_damping)
    c0, _ = _pose(scene)
    for _ in range(int(round(settings.settle_s / m.opt.timestep))):
        if ctl is not None:
            ctl.control(None)
        mujoco.mj_step(m, d)
    c1, _ = _pose(scene)
    depth, forces, link = contact_state(scene)
    speed = float(np.linalg.norm(d.qvel[m.jnt_dofadr[m.body_jntadr[scene.object_body]]:][:3]))
    snap = mujoco.MjData(m)
    mujoco.mj_copyData(snap, m, d)
    moved = float(np.linalg.norm(c1 - c0))
    return Settled(snap, speed, depth, forces, link, moved, settle_status(speed, moved, forces))


def push(scene: SimScene, settled: Settled, point: np.ndarray, direction: np.ndarray, force: float,
         settings: SimSettings, stop_early: bool = False) -> PushOutcome:
    """From ``settled``, push with ``force`` [N] at ``point`` (3,) along ``direction`` (3,),
    both in the object frame [m]; see the module docstring. ``stop_early`` (strict hold test
    only): stop at the first sample over the thresholds (the verdict ``held`` is the same;
    the motion figures are then those up to that sample)."""
    m, d = scene.model, scene.data
    mujoco.mj_copyData(d, m, settled.data)
    b = scene.object_body
    point = np.asarray(point, float)
    u = np.asarray(direction, float) / np.linalg.norm(direction)
    dt = m.opt.timestep
    n_ramp = int(round(settings.ramp_s / dt))
    n_hold = int(round(settings.hold_s / dt))
    ctl = _controller(scene, settings)
    if ctl is not None:
        ctl.reset()
        ctl.unbalanced = 0
        ctl.damping = settings.during_push()
    c0, R0 = _pose(scene)
    c1, R1 = c0, R0
    depth = 0.0
    link = False
    max_d, max_r = 0.0, 0.0
    xfrc = d.xfrc_applied
    every = settings.trace_every
    for k in range(n_ramp + n_hold):
        scale = force * min(1.0, (k + 1) / max(n_ramp, 1))
        Rb = d.xmat[b].reshape(3, 3)
        pw = Rb @ point + d.xpos[b]
        f = scale * (Rb @ u)
        xfrc[b, :3] = f
        r = pw - d.xipos[b]
        xfrc[b, 3:] = (r[1] * f[2] - r[2] * f[1], r[2] * f[0] - r[0] * f[2], r[0] * f[1] - r[1] * f[0])
        if ctl is not None:
            ctl.control(xfrc[b])
        mujoco.mj_step(m, d)
        if k == n_ramp - 1:
            c1, R1 = _pose(scene)
        if k % every == 0 or k == n_ramp + n_hold - 1:
            ck, Rk = _pose(scene)
            max_d = max(max_d, float(np.linalg.norm(ck - c0)))
            max_r = max(max_r, _angle(R0, Rk))
            if stop_early and settings.hold_test == "strict" and (
                    max_d > settings.slip_distance or max_r > settings.slip_angle):
                break
        if k % 20 == 0:
            dep, _, lk = contact_state(scene)
            depth, link = max(depth, dep), link or lk
    xfrc[b] = 0.0
    c2, R2 = _pose(scene)
    dep, forces, lk = contact_state(scene)
    depth, link = max(depth, dep), link or lk
    disp, rot = float(np.linalg.norm(c2 - c0)), _angle(R0, R2)
    drift, drot = float(np.linalg.norm(c2 - c1)), _angle(R1, R2)
    lenient = (drift <= settings.slip_distance and drot <= settings.slip_angle
               and disp <= 10 * settings.slip_distance and rot <= 10 * settings.slip_angle)
    strict = max_d <= settings.slip_distance and max_r <= settings.slip_angle
    held = strict if settings.hold_test == "strict" else lenient
    return PushOutcome(float(force), bool(held), disp, rot, drift, drot, depth, link, forces, max_d, max_r,
                       bool(strict), bool(lenient), 0 if ctl is None else ctl.unbalanced)

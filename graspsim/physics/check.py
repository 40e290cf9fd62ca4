"""Physical check of one robot grasp: M (fine pyramid) vs the breaking push in MuJoCo.

:func:`check_grasp` takes a robot scene and one pipeline ``StepResult``, recomputes M
with ``edges`` (32 by default, close to the elliptic cone MuJoCo simulates), builds
the simulation (:func:`graspsim.physics.scene.hand_scene`), settles it, searches
the breaking push at the fatal spot along the fatal direction
(:func:`graspsim.physics.search.breaking_push`) and, to tell the causes of a
disagreement apart, solves the fatal push's LP with the joint-torque bounds
(:mod:`graspsim.physics.torque_bound`).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from graspsim.physics.harness import Settled, settle
from graspsim.physics.scene import hand_scene
from graspsim.physics.search import BreakingPush, breaking_push
from graspsim.physics.settings import SimSettings
from graspsim.physics.torque_bound import resist

#: a fatal spot whose face normal differs by more than this from a neighbour's at
#: that vertex is reported as a corner/edge [rad]
CORNER_ANGLE = np.radians(30.0)


@dataclass(frozen=True)
class GraspCheck:
    """One grasp checked.

    measure : [N] M with ``edges``. force_closure. search : BreakingPush or None (not
    force closure). settled : Settled or None. rho_torque : [N] the fatal push's LP
    with normal AND joint-torque bounds (torque-limited fingers); rho_normal : [N] the
    same LP with the normal bounds only (equals M). corner : the fatal spot lies on a
    sharp edge or corner. mass : [kg]. collision : "hull" or "patches".
    """

    measure: float
    force_closure: bool
    search: BreakingPush | None
    settled: Settled | None
    rho_torque: float
    rho_normal: float
    corner: bool
    mass: float
    collision: str

    @property
    def ratio(self) -> float:
        """breaking push / M (nan without a search)."""
        return float("nan") if self.search is None else self.search.ratio


def fatal_is_corner(mesh, point: np.ndarray, face: int) -> bool:
    """Whether ``point`` (a vertex of face ``face``) sits on a sharp edge or corner."""
    verts = np.asarray(mesh.vertices)
    v = int(np.argmin(np.linalg.norm(verts - point, axis=1)))
    faces = np.flatnonzero((np.asarray(mesh.faces) == v).any(axis=1))
    n0 = mesh.face_normals[face]
    cos = np.clip(mesh.face_normals[faces] @ n0, -1.0, 1.0)
    return bool(np.arccos(cos).max() > CORNER_ANGLE)


def check_grasp(robot, result, friction: float, settings: SimSettings | None = None, *,
                edges: int = 32, tol: float = 0.02) -> GraspCheck:
    """Check ``result`` (graspsim.robot.StepResult of ``robot``, a Robot with an object)."""
    from graspsim import grasp_quality

    s = settings or SimSettings()
    contacts = list(result.contacts)
    q = grasp_quality(robot.ows, contacts, edges=edges, surface_tol=float("inf"))
    if not q.force_closure or q.fatal is None or len(contacts) < 3:
        return GraspCheck(float(q.value), False, None, None, float("nan"), float("nan"), False, float("nan"), "")
    M = float(q.value)
    u = np.asarray(q.fatal.force, float) / M
    point = np.asarray(q.fatal.point, float)
    robot.data.qpos[:] = result.q
    mujoco.mj_kinematics(robot.model, robot.data)
    mujoco.mj_comPos(robot.model, robot.data)
    from graspsim.robot import finger_jacobian

    jac = [finger_jacobian(robot.model, robot.data, f) for f in robot.fingers]
    R, _ = robot.object_pose
    lo = [f.torque_low for f in robot.fingers]
    hi = [f.torque_high for f in robot.fingers]
    rho_n = resist(contacts, point, u, edges=edges)
    rho_t = resist(contacts, point, u, edges=edges, jacobians=jac, torque_low=lo, torque_high=hi, rotation=R)
    sim = hand_scene(robot, result.q, result.finger_forces, np.array([c.point for c in contacts]), friction, s)
    st = settle(sim, s)
    search = breaking_push(sim, st, point, u, M, s, tol=tol)
    return GraspCheck(M, True, search, st, rho_t, rho_n, fatal_is_corner(robot.mesh, point, int(q.fatal.face)),
                      float(sim.info["mass"]), sim.collision)

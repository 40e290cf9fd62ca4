"""Physical check of one robot grasp: M (fine pyramid) vs the breaking push in MuJoCo.

:func:`check_grasp` takes a robot scene and one pipeline ``StepResult``, recomputes M
with ``edges`` (32 by default, close to the elliptic cone MuJoCo simulates), builds
the simulation (:func:`graspsim.physics.scene.hand_scene`) once per finger
controller (``"force"``, the default, and/or ``"servo"``), settles it and searches
the breaking push at the fatal spot along the fatal direction
(:func:`graspsim.physics.search.breaking_push`).

The reference the breaking push is compared with: the fatal push's LP with the
normal AND joint-torque bounds (:mod:`graspsim.physics.torque_bound`) gives
``rho_torque``; where it lies below ``(1 - bound_tol) M`` the joint torques bind
the tangential forces and no hand within its torque limits can resist M, so the
reference is ``rho_torque`` (``bound = "torque"``), else M (``bound = "M"``).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from graspsim.errors import InvalidInputError
from graspsim.physics.harness import Settled, settle
from graspsim.physics.scene import hand_scene
from graspsim.physics.search import BreakingPush, breaking_push
from graspsim.physics.settings import SimSettings
from graspsim.physics.torque_bound import resist

#: a fatal spot whose face normal differs by more than this from a neighbour's at
#: that vertex is reported as a corner/edge [rad]
CORNER_ANGLE = np.radians(30.0)


@dataclass(frozen=True)
class ControllerRun:
    """One controller's simulation of a grasp: controller name, the settled state, the
    breaking-push search (in units of the check's reference). rho_settled : [N] the fatal
    push's LP (normal bounds F_i) for the contacts as they are after the settle (where the
    tips really touch, object frame), nan when a tip does not touch: how far the simulated
    contacts differ from the measured ones."""

    controller: str
    settled: Settled
    search: BreakingPush
    rho_settled: float = float("nan")


@dataclass(frozen=True)
class GraspCheck:
    """One grasp checked.

    measure : [N] M with ``edges``. force_closure. rho_torque : [N] the fatal push's LP
    with normal AND joint-torque bounds (torque-limited fingers); rho_normal : [N] the
    same LP with the normal bounds only (equals M). rho_gravity : [N] with gravity on, the
    normal-bound LP that also holds the object's weight (nan when off; rho_torque then
    holds it too). bound : "M", "torque", "gravity" or "torque+gravity", which one is the
    reference; reference : [N] its value. runs : one ControllerRun per controller
    (empty when not force closure). corner : the fatal spot lies on a sharp edge or
    corner. mass : [kg]. collision : "hull" or "patches".
    """

    measure: float
    force_closure: bool
    rho_torque: float
    rho_normal: float
    corner: bool
    mass: float
    collision: str
    bound: str = ""
    reference: float = float("nan")
    runs: tuple[ControllerRun, ...] = ()
    rho_gravity: float = float("nan")
    #: [N] with gravity on: M under the weight as a load (grasp_quality(..., load=)), nan when off
    measure_gravity: float = float("nan")

    @property
    def search(self) -> BreakingPush | None:
        """The first controller's search (None when not force closure)."""
        return self.runs[0].search if self.runs else None

    @property
    def settled(self) -> Settled | None:
        """The first controller's settled state."""
        return self.runs[0].settled if self.runs else None

    @property
    def ratio(self) -> float:
        """breaking push / reference of the first controller (nan without a search)."""
        return float("nan") if self.search is None else self.search.ratio


def holds(check: GraspCheck, share: float = 0.9) -> bool:
    """Whether the first controller's breaking push is at least ``share`` x M (False when not
    force closure), compared in the search's units (k x reference) as ``decide`` settles it."""
    if check.search is None:
        return False
    k = share if check.bound == "M" else share * check.measure / check.reference
    return bool(check.search.ratio >= k)


def fatal_is_corner(mesh, point: np.ndarray, face: int) -> bool:
    """Whether ``point`` (a vertex of face ``face``) sits on a sharp edge or corner."""
    verts = np.asarray(mesh.vertices)
    v = int(np.argmin(np.linalg.norm(verts - point, axis=1)))
    faces = np.flatnonzero((np.asarray(mesh.faces) == v).any(axis=1))
    n0 = mesh.face_normals[face]
    cos = np.clip(mesh.face_normals[faces] @ n0, -1.0, 1.0)
    return bool(np.arccos(cos).max() > CORNER_ANGLE)


def applicable_reference(measure: float, rho_torque: float, tol: float,
                         rho_gravity: float | None = None) -> tuple[str, float]:
    """("torque", rho_torque) where the joint-torque bound binds (``rho_torque < (1 - tol) M``),
    else ("M", M): the push a hand within its torque limits can at best resist. With gravity
    (``rho_gravity``: the normal-bound LP that also holds the weight) the base is that LP and
    the names are "gravity" / "torque+gravity" (``rho_torque`` then includes the weight too)."""
    name, base = ("M", float(measure)) if rho_gravity is None else ("gravity", float(rho_gravity))
    if np.isfinite(rho_torque) and rho_torque < (1.0 - tol) * base:
        return ("torque" if rho_gravity is None else "torque+gravity"), float(rho_torque)
    return name, base


def gravity_wrench(mesh, density: float, rotation) -> np.ndarray:
    """(6,) the object's weight as a wrench in the object frame about its origin
    (world gravity -9.81 m/s^2 along z; mass and centre of mass of ``mesh`` at ``density``)."""
    g = np.asarray(rotation, float).T @ np.array([0.0, 0.0, -9.81])
    f = density * float(mesh.volume) * g
    return np.concatenate([f, np.cross(np.asarray(mesh.center_mass, float), f)])


def _settled_rho(sim, contacts, point, u, edges: int) -> float:
    """The fatal push's LP for the contacts where the tips touch after the settle (each tip's
    deepest MuJoCo contact)."""
    from graspsim import Contact
    from graspsim.physics.controller import touch_points

    P, N, touching = touch_points(sim, combine=False)
    if not touching.all():
        return float("nan")
    d, b = sim.data, sim.object_body
    R, x = d.xmat[b].reshape(3, 3), d.xpos[b]
    now = [Contact(R.T @ (P[i] - x), R.T @ N[i], c.friction, c.max_force) for i, c in enumerate(contacts)]
    return resist(now, point, u, edges=edges)


def check_grasp(robot, result, friction: float, settings: SimSettings | None = None, *,
                edges: int = 32, tol: float = 0.02, controllers=None, decide: float | None = None) -> GraspCheck:
    """Check ``result`` (graspsim.robot.StepResult of ``robot``, a Robot with an object).

    controllers : names (see graspsim.physics.settings.CONTROLLERS), default
    ``(settings.controller,)``; each gets its own scene, settle and search.
    decide : only answer whether the breaking push is at least ``decide`` x M (the search's
    ``decide``, graspsim.physics.search.breaking_push): :func:`holds` of the result is then
    exactly the full check's answer, at a fraction of its cost.
    """
    from graspsim import grasp_quality
    from graspsim.physics.settings import CONTROLLERS

    s = settings or SimSettings()
    names = tuple(controllers) if controllers is not None else (s.controller,)
    bad = [c for c in names if c not in CONTROLLERS]
    if bad or not names:
        raise InvalidInputError(f"controllers must be a non-empty list of {CONTROLLERS}, got {names!r}")
    contacts = list(result.contacts)
    q = grasp_quality(robot.ows, contacts, edges=edges, surface_tol=float("inf"))
    if not q.force_closure or q.fatal is None or len(contacts) < 3:
        return GraspCheck(float(q.value), False, float("nan"), float("nan"), False, float("nan"), "")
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
    w_g = gravity_wrench(robot.mesh, s.density, R) if s.gravity else None
    rho_g = resist(contacts, point, u, edges=edges, offset=w_g) if s.gravity else None
    if s.gravity:  # M under the weight: the load about the OWS origin (w_g is about the frame origin)
        from graspsim.measure.loads import load_about

        m_g = grasp_quality(robot.ows, contacts, edges=edges, surface_tol=float("inf"),
                            load=load_about(w_g, np.zeros(3), robot.ows.origin)).value
    rho_t = resist(contacts, point, u, edges=edges, jacobians=jac, torque_low=lo, torque_high=hi, rotation=R,
                   offset=w_g)
    bound, ref = applicable_reference(M, rho_t, s.bound_tol, rho_g)
    runs, sim = [], None
    for name in names:
        sc = s.with_(controller=name)
        sim = hand_scene(robot, result.q, result.finger_forces, contacts, friction, sc)
        st = settle(sim, sc)
        rho_s = _settled_rho(sim, contacts, point, u, edges)
        if ref > 0:
            k = None if decide is None else (float(decide) if bound == "M" else float(decide) * M / ref)
            search = breaking_push(sim, st, point, u, ref, sc, tol=tol, decide=k)
        else:  # the torque limits leave no resistance at all: nothing to probe
            search = BreakingPush(0.0, 0.0, float("inf"), 0.0, float("nan"), False, True, True, ())
        runs.append(ControllerRun(name, st, search, rho_s))
    return GraspCheck(M, True, rho_t, rho_n, fatal_is_corner(robot.mesh, point, int(q.fatal.face)),
                      float(sim.info["mass"]), sim.collision, bound, float(ref), tuple(runs),
                      float("nan") if rho_g is None else float(rho_g),
                      measure_gravity=float(m_g) if s.gravity else float("nan"))

"""The arm + hand simulation scene (graspsim.physics.scene.hand_scene) on the Fig. 15 box grasp."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh

from graspsim import grasp_quality
from graspsim.physics import SimSettings, check_grasp, hand_scene, push, settle
from graspsim.robot import Robot
from graspsim.robot.finger_config import PALM_ROTATION, box_targets
from graspsim.robot.model import DEFAULT_OBJECT_POSITION

SIZE = (0.06, 0.08, 0.06)


@pytest.fixture(scope="module")
def grasp():
    scene = Robot.load().with_object(trimesh.creation.box(extents=SIZE), (DEFAULT_OBJECT_POSITION, np.eye(3)))
    palm = (np.array([DEFAULT_OBJECT_POSITION[0] - SIZE[0] / 2 - 0.08, 0.0, DEFAULT_OBJECT_POSITION[2]]),
            PALM_ROTATION)
    res = scene.step(box_targets(SIZE, 0.5), palm, friction=0.3, measure=False)
    assert res.converged
    return scene, res


def test_arm_is_held_and_servos_keep_torque_limits(grasp):
    scene, res = grasp
    s = SimSettings(controller="servo")
    sim = hand_scene(scene, res.q, res.finger_forces, np.array([c.point for c in res.contacts]), 0.3, s)
    m = sim.model
    names = {m.joint(j).name for j in range(m.njnt)}
    assert not any(n in names for n in ("a1", "a4", "a7"))  # arm joints folded away
    # the palm sits where IK put it
    scene.data.qpos[:] = res.q
    mujoco.mj_kinematics(scene.model, scene.data)
    np.testing.assert_allclose(sim.data.site_xpos[sim.palm_site], scene.data.site_xpos[scene.model.site("palm").id],
                               atol=1e-9)
    for a in range(m.nu):
        assert m.actuator_forcelimited[a]
        np.testing.assert_allclose(m.actuator_forcerange[a], [-1.0, 1.0])
    st = settle(sim, s)
    assert st.penetration < 1e-3
    # finger 1 presses with (nearly) its eq. 10 maximum, the other two balance it
    assert st.contact_forces[0] == pytest.approx(res.forces[0], rel=0.05)
    assert st.contact_forces[1] + st.contact_forces[2] == pytest.approx(st.contact_forces[0], rel=0.1)


def test_check_grasp_reports_a_search(grasp):
    scene, res = grasp
    c = check_grasp(scene, res, 0.3, edges=16, tol=0.1)
    assert c.force_closure and c.measure > 0
    assert c.search is not None and 0 < c.search.k_hold < c.search.k_slip
    assert c.rho_normal == pytest.approx(c.measure, rel=1e-6)
    assert c.rho_torque <= c.rho_normal * (1 + 1e-9)
    assert c.bound == "M" and c.reference == c.measure  # the torque bound does not bind on this box
    assert [r.controller for r in c.runs] == ["force"] and c.settled.ok


def test_force_hand_resists_09_M_and_breaks_at_11_M(grasp):
    # the hand's three fingers on the Fig. 15 box: torque motors driven by the QP forces
    scene, res = grasp
    s = SimSettings()
    sim = hand_scene(scene, res.q, res.finger_forces, res.contacts, 0.3, s)
    m = sim.model
    assert sim.controller == "force" and len(sim.fingers) == 3
    for a in range(m.nu):  # motors, not servos: ctrl is the torque, limited to +-1 N m
        assert m.actuator_biastype[a] == mujoco.mjtBias.mjBIAS_NONE
        np.testing.assert_allclose(m.actuator_ctrlrange[a], [-1.0, 1.0])
    st = settle(sim, s)
    assert st.ok, st.status
    ctl = sim.info["_controller"][1]
    sol = ctl.last
    assert sol.balanced and sol.margin > 0 and sol.touching.all()
    for f, tau in zip(sim.fingers, sol.torques):  # within the joint-torque limits
        assert np.all(tau >= f.torque_low - 1e-9) and np.all(tau <= f.torque_high + 1e-9)
    for f, fi, n in zip(sim.fingers, sol.forces, sol.normals):  # normal force within F_i
        assert -1e-9 <= -n @ fi <= f.max_force + 1e-6
    # the simulated contact forces are the commanded ones
    np.testing.assert_allclose(st.contact_forces, np.linalg.norm(sol.forces, axis=1), rtol=0.02)
    q = grasp_quality(scene.ows, list(res.contacts), edges=32, surface_tol=float("inf"))
    u = q.fatal.force / q.value
    held = push(sim, st, q.fatal.point, u, 0.9 * q.value, s)
    broke = push(sim, st, q.fatal.point, u, 1.1 * q.value, s)
    assert held.held and held.max_displacement < s.slip_distance
    assert not broke.held and broke.max_displacement > s.slip_distance

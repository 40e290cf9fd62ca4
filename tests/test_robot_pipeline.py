"""One pipeline step: IK -> Jacobians -> F_i -> Contacts -> measure."""

import mujoco
import numpy as np
import pytest
import trimesh

import graspsim
from graspsim.errors import InvalidInputError, RobotError
from graspsim.robot import Robot, finger_jacobian, max_contact_force
from graspsim.robot.pose import quat_to_matrix

BOX = (0.06, 0.08, 0.06)
QUAT = np.array([np.cos(0.15), 0.0, 0.0, np.sin(0.15)])  # 0.3 rad about z
POS = np.array([0.76, 0.01, 0.55])


@pytest.fixture(scope="module")
def scene():
    return Robot.load().with_object(trimesh.creation.box(extents=BOX), (POS, QUAT))


def targets():
    w = BOX[2] / 2
    return [
        (np.array([0.0, 0.0, w]), np.array([0.0, 0.0, 1.0])),
        (np.array([0.0, -0.025, -w]), np.array([0.0, 0.0, -1.0])),
        (np.array([0.0, 0.025, -w]), np.array([0.0, 0.0, -1.0])),
    ]


def test_step_returns_contacts_with_eq10_forces(scene):
    res = scene.step(targets())
    assert res.converged and res.singular == ()
    assert np.all(np.isfinite(res.forces)) and np.all(res.forces > 0)
    assert len(res.contacts) == 3
    R = quat_to_matrix(QUAT)
    d = mujoco.MjData(scene.model)
    d.qpos[:] = res.q
    mujoco.mj_kinematics(scene.model, d)
    mujoco.mj_comPos(scene.model, d)
    for f, c, (p, n) in zip(scene.fingers, res.contacts, targets()):
        assert isinstance(c, graspsim.Contact)
        assert np.allclose(c.point, p) and np.allclose(c.normal, n)  # object frame
        assert c.friction == 0.3
        # independent recomputation of F_i with the world normal
        ref = max_contact_force(finger_jacobian(scene.model, d, f), R @ n, f.torque_low, f.torque_high)
        assert c.max_force == pytest.approx(ref.force, rel=1e-12)
        # the tip site sits at R p + t + r R n
        want = R @ p + POS + f.tip_radius * (R @ n)
        assert np.linalg.norm(d.site_xpos[f.site] - want) < 1e-4
    assert res.penetration.depth < 1e-4
    assert set(res.timings) == {"touch", "ik", "forces", "collision", "measure"}


def test_step_measure_matches_the_core(scene):
    res = scene.step(targets())
    assert res.quality is not None
    direct = graspsim.grasp_quality(scene.ows, list(res.contacts), 8)
    assert res.measure == pytest.approx(direct.value, rel=1e-9)


def test_warm_start_and_targets_as_contacts(scene):
    first = scene.step(targets(), measure=False)
    contacts = [graspsim.Contact(p, n, 0.5, 1.0) for p, n in targets()]
    again = scene.step(contacts, q0=first.q, friction=0.5, measure=False)
    assert again.iterations <= 1 and again.quality is None
    assert np.allclose(again.forces, first.forces, rtol=1e-3)
    assert all(c.friction == 0.5 for c in again.contacts)


def test_bad_targets_raise(scene):
    with pytest.raises(InvalidInputError, match="exactly 3"):
        scene.step(targets()[:2])
    with pytest.raises(InvalidInputError):
        scene.step([(np.zeros(3), np.zeros(3))] * 3)


def test_no_object_has_no_ows():
    robot = Robot.load()
    res = robot.step(targets(), measure=True)
    assert res.quality is None and len(res.contacts) == 3
    with pytest.raises(RobotError, match="with_object"):
        robot.ows

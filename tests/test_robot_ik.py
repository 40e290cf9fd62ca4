"""mink IK: tips tangent to their contact points, limits kept, out-of-reach reported."""

import mujoco
import numpy as np
import pytest
import trimesh

from graspsim.errors import UnreachableError
from graspsim.robot import Robot
from graspsim.robot.finger_config import PALM_ROTATION
from graspsim.robot.model import DEFAULT_OBJECT_POSITION

BOX = (0.06, 0.08, 0.06)


@pytest.fixture(scope="module")
def scene():
    return Robot.load().with_object(trimesh.creation.box(extents=BOX), (DEFAULT_OBJECT_POSITION, np.eye(3)))


def box_targets(x=0.0, inset=0.0):
    w = BOX[2] / 2 - inset
    return [
        (np.array([x, 0.0, w]), np.array([0.0, 0.0, 1.0])),
        (np.array([x, -0.025, -w]), np.array([0.0, 0.0, -1.0])),
        (np.array([x, 0.025, -w]), np.array([0.0, 0.0, -1.0])),
    ]


def tip_targets(scene, targets):
    out = []
    for f, (p, n) in zip(scene.fingers, targets):
        out.append(DEFAULT_OBJECT_POSITION + p + f.tip_radius * n)
    return np.array(out)


def test_cold_solve_reaches_tangent_contact(scene):
    targets = box_targets()
    res = scene.ik.solve(tip_targets(scene, targets))
    assert res.converged and res.unreachable == ()
    assert np.all(res.residuals < 1e-4)
    m = scene.model
    assert np.all(res.q >= m.jnt_range[:, 0]) and np.all(res.q <= m.jnt_range[:, 1])
    d = mujoco.MjData(m)
    d.qpos[:] = res.q
    mujoco.mj_kinematics(m, d)
    for f, (p, n) in zip(scene.fingers, targets):
        centre = d.site_xpos[f.site]
        # the tip sphere touches p from outside: centre at distance r along +n
        gap = (centre - (DEFAULT_OBJECT_POSITION + p)) @ n
        assert gap == pytest.approx(f.tip_radius, abs=1e-4)
    # tangent: no penetration beyond the IK tolerance
    scene.data.qpos[:] = res.q
    assert scene._penetration().depth < 1e-4


def test_warm_start_needs_fewer_iterations(scene):
    targets = tip_targets(scene, box_targets())
    cold = scene.ik.solve(targets)
    moved = targets + np.array([0.0, 0.002, 0.0])
    warm = scene.ik.solve(moved, q0=cold.q)
    again = scene.ik.solve(moved)
    assert warm.converged and again.converged
    assert warm.iterations < again.iterations


def test_palm_pose_is_followed(scene):
    near_face = DEFAULT_OBJECT_POSITION[0] - BOX[0] / 2
    palm = (PALM_ROTATION, np.array([near_face - 0.07, 0.0, DEFAULT_OBJECT_POSITION[2]]))
    res = scene.ik.solve(tip_targets(scene, box_targets()), palm)
    assert res.converged
    assert res.palm_error[0] < 1e-4 and res.palm_error[1] < 1e-3


def test_out_of_reach_is_reported_per_finger(scene):
    targets = tip_targets(scene, box_targets())
    targets[1] += np.array([0.0, 0.0, -0.5])  # finger 2 asked to reach 0.5 m lower
    near_face = DEFAULT_OBJECT_POSITION[0] - BOX[0] / 2
    palm = (PALM_ROTATION, np.array([near_face - 0.07, 0.0, DEFAULT_OBJECT_POSITION[2]]))
    res = scene.ik.solve(targets, palm)
    assert not res.converged
    assert 2 in res.unreachable and res.residuals[1] > 0.1
    with pytest.raises(UnreachableError, match="finger 2"):
        scene.ik.solve(targets, palm, strict=True)


def test_penetration_is_measured(scene):
    inset = 0.004  # put every tip 4 mm into the box
    targets = box_targets(inset=inset)
    ik = scene.ik.solve(tip_targets(scene, targets))
    assert ik.converged
    scene.data.qpos[:] = ik.q
    pen = scene._penetration()
    assert pen.depth == pytest.approx(inset, abs=2e-4)
    assert np.all(pen.per_finger > inset - 2e-4)
    assert pen.geom.startswith("tip")

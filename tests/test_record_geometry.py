"""graspsim.record.geometry and robot_geoms: the arrays a recording draws, checked against plain geometry."""

import numpy as np
import pytest

from graspsim.record import geometry as geo
from graspsim.record.robot_geoms import (
    GEOM_BOX, GEOM_CAPSULE, GEOM_CYLINDER, GEOM_ELLIPSOID, GEOM_MESH, GEOM_PLANE, GEOM_SPHERE, primitive_mesh,
)


@pytest.mark.parametrize("mu", [0.0, 0.3, 1.0])
def test_cone_edges_make_the_friction_angle(mu):
    rng = np.random.default_rng(3)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    p = rng.normal(size=3)
    strips = geo.friction_cone_strips(p, n, mu, height=0.02, edges=8)
    assert len(strips) == 9  # 8 edges and the rim
    for s in strips[:8]:
        assert np.allclose(s[0], p)
        e = s[1] - p
        assert np.isclose(e @ n, 0.02)  # height along the outward normal: drawn outside the object
        assert np.isclose(np.linalg.norm(e - (e @ n) * n) / (e @ n), mu)
    rim = strips[8]
    assert np.allclose(rim[0], rim[-1]) and len(rim) == 9


def test_planar_cone_has_two_edges_in_the_plane():
    (s,) = geo.friction_cone_strips([0.0, 1.0], [0.0, 1.0], 0.5, height=1.0, dim=2)
    assert np.allclose(s[:, 2], 0.0)
    assert np.allclose(s[1], [0.0, 1.0, 0.0])
    assert np.allclose(sorted(s[[0, 2], 0]), [-0.5, 0.5]) and np.allclose(s[[0, 2], 1], 2.0)


def test_push_arrow_heads_end_at_the_points():
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]])
    f = np.array([[0.0, 0.0, -2.0], [1.0, 0.0, 0.0]])
    o, v = geo.push_arrows(pts, f, scale=0.5)
    assert np.allclose(o + v, pts)
    assert np.allclose(v, 0.5 * f)
    o2, v2 = geo.push_arrows([[1.0, 1.0]], [[0.0, 1.0]], scale=1.0)  # planar
    assert np.allclose(o2, [[1.0, 0.0, 0.0]]) and np.allclose(v2, [[0.0, 1.0, 0.0]])


def test_colour_bar_runs_red_to_blue_upward_with_newton_labels():
    c, h, col, lab = geo.colour_bar(0.5, 2.5, [0, 0, 0], [0.1, 0.1, 0.2], n=8)
    assert np.all(np.diff(c[:, 2]) > 0)
    assert tuple(col[0]) == (255, 0, 0, 255) and tuple(col[-1]) == (0, 0, 255, 255)
    assert lab[0] == "0.5 N" and lab[-1] == "2.5 N"
    assert np.all(c[:, 0] > 0.1)  # beside the object, not inside it


def test_arrow_scale_and_legend():
    assert np.isclose(geo.arrow_scale(0.1, 2.0), 0.02)
    assert geo.arrow_scale(0.1, 0.0) == 1.0
    text = geo.legend_markdown(3, 0.25, 4.0, 0.25, True, 0.01, {"offset": 0.002})
    assert "0.25 N" in text and "4 N" in text and "offset = 0.002" in text and "10 mm" in text


def test_geom_type_values_match_mujoco():
    mujoco = pytest.importorskip("mujoco")
    g = mujoco.mjtGeom
    assert (GEOM_PLANE, GEOM_SPHERE, GEOM_CAPSULE, GEOM_ELLIPSOID, GEOM_CYLINDER, GEOM_BOX, GEOM_MESH) == (
        g.mjGEOM_PLANE, g.mjGEOM_SPHERE, g.mjGEOM_CAPSULE, g.mjGEOM_ELLIPSOID, g.mjGEOM_CYLINDER, g.mjGEOM_BOX,
        g.mjGEOM_MESH)


def test_primitive_sizes_follow_mujoco_conventions():
    box = primitive_mesh(GEOM_BOX, np.array([0.1, 0.2, 0.3]))
    assert np.allclose(box.extents, [0.2, 0.4, 0.6])
    cap = primitive_mesh(GEOM_CAPSULE, np.array([0.01, 0.05, 0.0]))  # radius, half length along z
    assert np.allclose(cap.extents, [0.02, 0.02, 0.12], atol=1e-3)
    cyl = primitive_mesh(GEOM_CYLINDER, np.array([0.02, 0.03, 0.0]))
    assert np.allclose(cyl.extents, [0.04, 0.04, 0.06], atol=1e-3)
    sph = primitive_mesh(GEOM_SPHERE, np.array([0.009, 0, 0]))
    assert np.allclose(np.linalg.norm(sph.vertices, axis=1), 0.009)
    ell = primitive_mesh(GEOM_ELLIPSOID, np.array([0.1, 0.2, 0.3]))
    assert np.allclose(ell.extents, [0.2, 0.4, 0.6], atol=1e-3)


def test_robot_geoms_are_posed_from_mujoco_data():
    pytest.importorskip("mujoco")
    from graspsim.record.robot_geoms import geom_poses, robot_geoms
    from graspsim.robot import Robot

    robot = Robot.load()
    import mujoco

    mujoco.mj_kinematics(robot.model, robot.data)
    geoms = robot_geoms(robot.model)
    names = {g.name for g in geoms}
    assert {"palm_geom", "tip1_geom", "tip2_geom", "tip3_geom"} <= names and "floor" not in names
    assert len(geoms) == robot.model.ngeom - 1  # every geom but the floor plane
    t, R = geom_poses(robot.data, geoms)
    k = [g.name for g in geoms].index("tip1_geom")
    site = robot.data.site_xpos[mujoco.mj_name2id(robot.model, mujoco.mjtObj.mjOBJ_SITE, "tip1")]
    assert np.allclose(t[k], site)  # the tip site sits at the tip sphere's centre (docs/robot.md)
    assert np.allclose(R @ R.transpose(0, 2, 1), np.eye(3), atol=1e-9)
    tip = geoms[k]
    assert np.allclose(np.linalg.norm(tip.vertices, axis=1), robot.fingers[0].tip_radius, atol=1e-6)

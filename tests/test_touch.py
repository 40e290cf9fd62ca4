"""Touch-point fit: where a spherical fingertip really touches a mesh (graspsim.robot.touch)."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from graspsim.physics.decomposition import Decomposition, mesh_key, save
from graspsim.robot import Robot
from graspsim.robot.touch import TOUCH_ANGLE, TOUCH_DISTANCE, closest, fit_touch, index, touch_at

# a 6 x 8 x 6 cm box (x, y, z) with a slot along y on its top face: 8 mm wide, 6 mm deep
W, L, H = 0.06, 0.08, 0.06
SLOT, DEPTH = 0.008, 0.006
R_TIP = 0.009


def slotted_box() -> trimesh.Trimesh:
    """The U profile in the x-z plane extruded along y, triangulated by hand (no shapely)."""
    w, h, s, d = W / 2, H / 2, SLOT / 2, DEPTH
    prof = np.array([(-w, -h), (w, -h), (w, h), (s, h), (s, h - d), (-s, h - d), (-s, h), (-w, h)])
    cap = [(1, 2, 3), (1, 3, 4), (0, 1, 4), (0, 4, 5), (0, 5, 7), (5, 6, 7)]
    n = len(prof)
    v = np.vstack([np.c_[prof[:, 0], np.full(n, -L / 2), prof[:, 1]],
                   np.c_[prof[:, 0], np.full(n, L / 2), prof[:, 1]]])
    faces = [(a, b, c) for a, b, c in cap] + [(a + n, c + n, b + n) for a, b, c in cap]
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j + n, j), (i, i + n, j + n)]
    mesh = trimesh.Trimesh(v, np.array(faces), process=False)
    mesh.fix_normals()
    assert mesh.is_volume and not mesh.is_convex
    return mesh


def slot_decomposition(mesh) -> Decomposition:
    """The exact convex decomposition of the slotted box: three boxes."""
    w, h, s, d = W / 2, H / 2, SLOT / 2, DEPTH

    def box(x0, x1, z0, z1):
        return np.array([(x, y, z) for x in (x0, x1) for y in (-L / 2, L / 2) for z in (z0, z1)], float)

    pieces = (box(-w, w, -h, h - d), box(-w, -s, h - d, h), box(s, w, h - d, h))
    return Decomposition(mesh_key(mesh), pieces, 0.0, 0.0)


def test_closest_matches_all_faces_on_a_nonconvex_mesh():
    from trimesh.triangles import closest_point

    mesh = trimesh.creation.torus(0.05, 0.02, major_sections=24, minor_sections=12)
    rng = np.random.default_rng(3)
    queries = rng.uniform(-0.08, 0.08, (40, 3))
    tri = np.asarray(mesh.triangles)
    for q in queries:  # the reference: every face, no pruning
        rd = np.linalg.norm(closest_point(tri, np.broadcast_to(q, (len(tri), 3))) - q, axis=1).min()
        d, p, face, pts = closest(mesh, q)
        assert d == pytest.approx(rd, abs=1e-12)
        assert np.linalg.norm(p - q) == pytest.approx(rd, abs=1e-12)
        assert len(pts) >= 1


def test_a_flat_target_is_touched_where_asked():
    mesh = slotted_box()
    p, n = np.array([0.02, 0.01, H / 2]), np.array([0.0, 0.0, 1.0])
    t = fit_touch(mesh, p, n, R_TIP)
    assert t.ok and t.converged and t.iterations == 1
    assert np.allclose(t.centre, p + R_TIP * n, atol=1e-12)
    assert np.allclose(t.point, p, atol=1e-12) and np.allclose(t.normal, n, atol=1e-12)
    assert t.error < 1e-12 and t.angle < 1e-9 and abs(t.gap) < 1e-12


def test_the_slot_bottom_cannot_be_touched_the_tip_rests_on_both_rims():
    mesh = slotted_box()
    target, n = np.array([0.0, 0.0, H / 2 - DEPTH]), np.array([0.0, 0.0, 1.0])
    t = fit_touch(mesh, target, n, R_TIP)
    rise = np.sqrt(R_TIP ** 2 - (SLOT / 2) ** 2)  # the 9 mm sphere resting on rims 8 mm apart
    assert t.converged and not t.ok
    assert np.allclose(t.centre, [0.0, 0.0, H / 2 + rise], atol=1e-6)
    assert abs(t.gap) < 1e-6
    assert len(t.points) == 2
    rims = sorted(t.points.tolist())
    assert np.allclose(rims, [[-SLOT / 2, 0.0, H / 2], [SLOT / 2, 0.0, H / 2]], atol=1e-6)
    assert t.error == pytest.approx(np.hypot(SLOT / 2, DEPTH), abs=1e-6)
    assert t.angle == pytest.approx(np.arcsin(SLOT / 2 / R_TIP), abs=1e-5)
    assert t.error > TOUCH_DISTANCE and t.angle > TOUCH_ANGLE
    # the sphere at the fitted centre overlaps nothing; at p + r n it overlapped the rims
    assert closest(mesh, t.centre)[0] >= R_TIP - 1e-6
    assert closest(mesh, target + R_TIP * n)[0] < R_TIP - 1e-3


def test_a_target_on_a_convex_edge_keeps_the_sphere_normal():
    mesh = trimesh.creation.box((0.04, 0.04, 0.04))
    c = np.array([0.02, 0.0, 0.02]) + R_TIP * np.array([1.0, 0.0, 1.0]) / np.sqrt(2)
    t = touch_at(index(mesh), c, R_TIP, np.array([0.02, 0.0, 0.02]), np.array([0.0, 0.0, 1.0]))
    assert abs(t.gap) < 1e-12 and np.allclose(t.point, [0.02, 0.0, 0.02], atol=1e-12)
    assert np.allclose(t.normal, np.array([1.0, 0.0, 1.0]) / np.sqrt(2), atol=1e-12)
    assert t.angle == pytest.approx(np.pi / 4) and not t.ok


@pytest.fixture()
def slot_robot(tmp_path, monkeypatch):
    monkeypatch.setenv("GRASPSIM_CACHE", str(tmp_path))
    mesh = slotted_box()
    save(slot_decomposition(mesh), tmp_path / "decomposition" / f"{mesh_key(mesh)[:32]}.npz")
    quat = np.array([np.cos(0.15), 0.0, 0.0, np.sin(0.15)])
    return Robot.load().with_object(mesh, (np.array([0.76, 0.01, 0.55]), quat))


def test_pipeline_measures_the_real_touch_and_flags_it(slot_robot):
    targets = [
        (np.array([0.0, 0.0, H / 2 - DEPTH]), np.array([0.0, 0.0, 1.0])),  # the slot bottom
        (np.array([0.0, -0.025, -H / 2]), np.array([0.0, 0.0, -1.0])),
        (np.array([0.0, 0.025, -H / 2]), np.array([0.0, 0.0, -1.0])),
    ]
    res = slot_robot.step(targets, measure=False)
    assert res.converged and res.untouchable == (1,) and not res.touch_ok
    first = res.fitted[0]
    c = res.contacts[0]
    assert np.allclose(c.point, first.point) and np.allclose(c.normal, first.normal)
    assert abs(abs(c.point[0]) - SLOT / 2) < 1e-6 and c.point[2] == pytest.approx(H / 2, abs=1e-6)
    for (p, n), ci in zip(targets[1:], res.contacts[1:]):
        assert np.allclose(ci.point, p) and np.allclose(ci.normal, n)
    # the tip sits where it rests (within the IK tolerance), not at p + r n
    assert np.linalg.norm(res.touches[0].centre - first.centre) < 1e-4
    # exact tip penetration: the resting tip does not overlap the real surface ...
    assert res.penetration.depth < 1e-4
    # ... while against the hull it would read as ~0.9 mm deep
    hull = Robot.load().with_object(slotted_box().convex_hull, slot_robot.object_pose[::-1])
    hull.data.qpos[:] = res.q
    from graspsim.robot.collision import penetration

    pen = penetration(hull.model, hull.data, hull.fingers, hull.object_geoms)
    assert pen.per_finger[0] == pytest.approx(R_TIP - np.sqrt(R_TIP ** 2 - (SLOT / 2) ** 2), abs=2e-4)


def test_touch_false_keeps_the_targets(slot_robot):
    targets = [
        (np.array([0.0, 0.0, H / 2 - DEPTH]), np.array([0.0, 0.0, 1.0])),
        (np.array([0.0, -0.025, -H / 2]), np.array([0.0, 0.0, -1.0])),
        (np.array([0.0, 0.025, -H / 2]), np.array([0.0, 0.0, -1.0])),
    ]
    res = slot_robot.step(targets, measure=False, touch=False)
    assert res.fitted == () and res.touch_ok
    assert np.allclose(res.contacts[0].point, targets[0][0])
    # the tip at p + r n overlaps the rims: the exact check (MuJoCo on the decomposition) sees it
    assert res.penetration.per_finger[0] > 1e-3

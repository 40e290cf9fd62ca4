"""Grasp-type contact sampling against analytic contacts on a sphere and a box."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from graspsim.errors import InvalidInputError, RayMissError
from graspsim.taxonomy import (
    ContactSample,
    FingerRay,
    cast_ray,
    grasp_types,
    register_grasp_type,
    sample_contacts,
    to_contacts,
)

R = 0.04  # sphere radius [m]


def _rot(approach, up) -> np.ndarray:
    z = np.asarray(approach, float) / np.linalg.norm(approach)
    x = np.asarray(up, float) - np.dot(up, z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def test_registry_has_the_builtin_types():
    assert {"pinch", "spherical"} <= set(grasp_types())


def test_pinch_on_box_hits_the_side_faces():
    box = trimesh.creation.box(extents=(0.06, 0.04, 0.08))
    rot = _rot((0, 0, -1), (1, 0, 0))  # palm above the box, looking down, x along world x
    pos = np.array([0.0, 0.0, 0.10])
    s = sample_contacts(box, pos, rot, "pinch", depth=0.08, offsets=(0.0, 0.01, -0.015))
    assert [c.finger for c in s] == [1, 2, 3]
    # palm y = z x x = (0,0,-1) x (1,0,0) = (0,-1,0); contacts at world z = 0.10 - 0.08
    np.testing.assert_allclose(s[0].point, [0.03, 0.0, 0.02], atol=1e-12)
    np.testing.assert_allclose(s[1].point, [-0.03, -0.01, 0.02], atol=1e-12)
    np.testing.assert_allclose(s[2].point, [-0.03, 0.015, 0.02], atol=1e-12)
    np.testing.assert_allclose(s[0].normal, [1, 0, 0], atol=1e-12)
    np.testing.assert_allclose(s[1].normal, [-1, 0, 0], atol=1e-12)
    for c in s:
        assert box.faces[c.face].shape == (3,)
        np.testing.assert_allclose(box.face_normals[c.face], c.normal)


def test_pinch_on_sphere_matches_analytic_points():
    sph = trimesh.creation.icosphere(subdivisions=5, radius=R)
    rot = _rot((1, 0, 0), (0, 1, 0))  # palm on the -x side, approach +x, palm x = world y
    pos = np.array([-0.06, 0.0, 0.0])
    y = (0.0, 0.01, -0.02)
    s = sample_contacts(sph, pos, rot, "pinch", depth=0.06, offsets=y)
    palm_y = rot[:, 1]
    for c, yk, side in zip(s, y, (1, -1, -1)):
        # analytic: the circle of the sphere at height yk, hit on the +-palm-x side
        expected = side * np.sqrt(R**2 - yk**2) * rot[:, 0] + yk * palm_y
        np.testing.assert_allclose(c.point, expected, atol=2e-4)  # facet chord error
        assert np.linalg.norm(c.point) <= R + 1e-12
        cos = c.normal @ (expected / R)
        assert cos > np.cos(np.radians(3.0))


def test_spherical_on_sphere_converges_symmetrically():
    sph = trimesh.creation.icosphere(subdivisions=5, radius=R)
    rot = _rot((0, 0, -1), (1, 0, 0))
    pos = np.array([0.0, 0.0, 0.07])
    s = sample_contacts(sph, pos, rot, "spherical", depth=0.07)  # axis point = sphere centre
    for k, c in enumerate(s):
        a = 2 * np.pi * k / 3
        expected = R * (np.cos(a) * rot[:, 0] + np.sin(a) * rot[:, 1])
        np.testing.assert_allclose(c.point, expected, atol=2e-4)
        assert c.normal @ (expected / R) > np.cos(np.radians(3.0))


def test_spherical_tilt_and_angle_on_box():
    box = trimesh.creation.box(extents=(0.06, 0.04, 0.08))
    rot = np.eye(3)  # palm at the origin's -z side approaching +z
    pos = np.array([0.0, 0.0, -0.1])
    tilt = np.radians(20.0)
    s = sample_contacts(box, pos, rot, "spherical", depth=0.1, angles=(0.0, np.pi / 2, np.pi), tilt=tilt)
    # finger 1 from +x aimed at the centre, rising toward +z: meets x = 0.03 at z = -0.03 tan(tilt)
    np.testing.assert_allclose(s[0].point, [0.03, 0.0, -0.03 * np.tan(tilt)], atol=1e-12)
    np.testing.assert_allclose(s[1].point, [0.0, 0.02, -0.02 * np.tan(tilt)], atol=1e-12)
    np.testing.assert_allclose(s[2].point, [-0.03, 0.0, -0.03 * np.tan(tilt)], atol=1e-12)
    np.testing.assert_allclose(s[1].normal, [0, 1, 0], atol=1e-12)


def test_first_hit_is_the_near_side():
    box = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    hit = cast_ray(box, np.array([-1.0, 0.001, 0.002]), np.array([1.0, 0.0, 0.0]))
    assert hit is not None
    face, t = hit
    assert t == pytest.approx(0.99)
    np.testing.assert_allclose(box.face_normals[face], [-1, 0, 0])


def test_ray_through_an_edge_picks_a_facing_face():
    box = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    # every box side is split along a diagonal: aim exactly at the centre of the -x side
    face, t = cast_ray(box, np.array([-1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))
    assert t == pytest.approx(0.99)
    np.testing.assert_allclose(box.face_normals[face], [-1, 0, 0])


def test_miss_names_the_finger_and_ray():
    box = trimesh.creation.box(extents=(0.06, 0.04, 0.08))
    with pytest.raises(RayMissError, match=r"finger 3.*origin.*direction"):
        sample_contacts(box, [0, 0, 0.1], _rot((0, 0, -1), (1, 0, 0)), "pinch", depth=0.08, offsets=(0, 0, 0.05))


def test_bad_inputs_are_rejected():
    box = trimesh.creation.box(extents=(0.06, 0.04, 0.08))
    with pytest.raises(InvalidInputError, match="unknown grasp type"):
        sample_contacts(box, [0, 0, 0.1], np.eye(3), "power")
    with pytest.raises(InvalidInputError, match="rotation"):
        sample_contacts(box, [0, 0, 0.1], 2 * np.eye(3), "pinch")
    with pytest.raises(InvalidInputError, match="offsets"):
        sample_contacts(box, [0, 0, -0.1], np.eye(3), "pinch", depth=0.1, offsets=(0, 1))


def test_register_a_new_grasp_type(monkeypatch):
    import graspsim.taxonomy as taxonomy

    monkeypatch.setattr(taxonomy, "_REGISTRY", dict(taxonomy._REGISTRY))  # no leak into other tests

    def poke(radius, *, height=0.0):
        return [FingerRay(1, np.array([0.0, height, -radius - 0.01]), np.array([0.0, 0.0, 1.0]))]

    register_grasp_type("test_poke", poke, replace=True)
    with pytest.raises(InvalidInputError, match="already registered"):
        register_grasp_type("test_poke", poke)
    box = trimesh.creation.box(extents=(0.06, 0.04, 0.08))
    (c,) = sample_contacts(box, [0, 0, 0], np.eye(3), "test_poke", height=0.005)
    np.testing.assert_allclose(c.point, [0.0, 0.005, -0.04], atol=1e-12)
    assert isinstance(c, ContactSample)


def test_to_contacts_carries_friction_and_force():
    box = trimesh.creation.box(extents=(0.06, 0.04, 0.08))
    s = sample_contacts(box, [0, 0, 0.1], _rot((0, 0, -1), (1, 0, 0)), "pinch", depth=0.1)
    contacts = to_contacts(s, friction=0.3, max_force=(1.0, 2.0, 3.0))
    assert [c.max_force for c in contacts] == [1.0, 2.0, 3.0]
    assert all(c.friction == 0.3 for c in contacts)
    for c, smp in zip(contacts, s):
        np.testing.assert_allclose(c.point, smp.point)
        np.testing.assert_allclose(c.normal, smp.normal)
    with pytest.raises(InvalidInputError):
        to_contacts(s, max_force=(1.0, 2.0))

"""Loading user meshes (units, merging, orientation repair, open-mesh warning) and the built-ins."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import trimesh

from graspsim.errors import InvalidInputError, InvalidMeshError, OpenMeshWarning
from graspsim.objects import BUILTIN_OBJECTS, RESOLUTIONS, builtin_object, builtin_object_path, load_object


def _box_mm() -> trimesh.Trimesh:
    return trimesh.creation.box(extents=(60.0, 40.0, 20.0))  # millimetres


def test_stl_in_millimetres_is_scaled_and_merged(tmp_path):
    path = tmp_path / "box.stl"
    _box_mm().export(path)  # STL stores a triangle soup: 36 corners
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mesh = load_object(path, unit="mm")
    assert len(mesh.vertices) == 8
    assert mesh.is_watertight
    np.testing.assert_allclose(mesh.extents, [0.06, 0.04, 0.02])
    assert mesh.volume == pytest.approx(0.06 * 0.04 * 0.02)


@pytest.mark.parametrize("unit, scale, factor", [("cm", None, 1e-2), ("m", 0.5, 0.5), ("mm", 2.0, 2e-3), (None, None, 1.0)])
def test_units_and_scale_multiply(unit, scale, factor):
    mesh = load_object(_box_mm(), unit=unit, scale=scale)
    np.testing.assert_allclose(mesh.extents, np.array([60.0, 40.0, 20.0]) * factor)


def test_given_mesh_is_not_modified():
    src = _box_mm()
    before = src.vertices.copy()
    load_object(src, unit="mm")
    np.testing.assert_array_equal(src.vertices, before)


@pytest.mark.parametrize("suffix", ["obj", "ply"])
def test_other_formats(tmp_path, suffix):
    path = tmp_path / f"sphere.{suffix}"
    trimesh.creation.icosphere(subdivisions=2, radius=3.0).export(path)
    mesh = load_object(path, unit="cm")
    assert mesh.is_watertight
    assert mesh.bounding_sphere.primitive.radius == pytest.approx(0.03, rel=1e-6)


def test_inverted_and_inconsistent_winding_is_repaired():
    box = trimesh.creation.box(extents=(0.03, 0.02, 0.01))
    faces = box.faces[:, ::-1].copy()  # all inside out
    faces[0] = faces[0, ::-1]  # and one face inconsistent with the rest
    bad = trimesh.Trimesh(box.vertices, faces, process=False)
    assert not bad.is_winding_consistent
    mesh = load_object(bad)
    assert mesh.is_winding_consistent
    assert mesh.volume == pytest.approx(0.03 * 0.02 * 0.01)
    # every face normal points away from the centre
    centres = mesh.triangles_center
    assert np.all(np.einsum("ij,ij->i", mesh.face_normals, centres) > 0)


def test_open_mesh_warns():
    box = trimesh.creation.box(extents=(0.03, 0.02, 0.01))
    open_box = trimesh.Trimesh(box.vertices, box.faces[2:], process=False)
    with pytest.warns(OpenMeshWarning, match="not watertight"):
        mesh = load_object(open_box)
    assert len(mesh.faces) == 10


def test_degenerate_and_duplicate_faces_are_dropped():
    box = trimesh.creation.box(extents=(0.03, 0.02, 0.01))
    faces = np.vstack([box.faces, [[0, 0, 1]], box.faces[:1]])
    mesh = load_object(trimesh.Trimesh(box.vertices, faces, process=False))
    assert len(mesh.faces) == 12 and mesh.is_watertight


def test_unreadable_and_empty_files(tmp_path):
    with pytest.raises(InvalidMeshError, match="does not exist"):
        load_object(tmp_path / "missing.stl")
    empty = tmp_path / "empty.stl"
    empty.write_bytes(b"")
    with pytest.raises(InvalidMeshError, match="empty"):
        load_object(empty)
    junk = tmp_path / "junk.ply"
    junk.write_bytes(b"this is not a mesh\n" * 10)
    with pytest.raises(InvalidMeshError, match="cannot read|no triangle|no faces"):
        load_object(junk)
    with pytest.raises(InvalidMeshError, match="no faces"):
        load_object(trimesh.Trimesh(np.zeros((3, 3)), np.zeros((0, 3), int), process=False))


def test_bad_unit_and_scale():
    with pytest.raises(InvalidInputError, match="accepted"):
        load_object(_box_mm(), unit="inch")
    with pytest.raises(InvalidInputError, match="scale"):
        load_object(_box_mm(), scale=-1.0)
    with pytest.raises(InvalidInputError):
        load_object(42)


@pytest.mark.parametrize("name", BUILTIN_OBJECTS)
@pytest.mark.parametrize("resolution", RESOLUTIONS)
def test_builtin_objects_load_closed(name, resolution):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        mesh = builtin_object(name, resolution)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
    assert builtin_object_path(name, resolution).suffix == ".stl"


def test_builtin_names_are_checked():
    with pytest.raises(InvalidInputError, match="dolphin"):
        builtin_object("unicorn")
    with pytest.raises(InvalidInputError, match="coarse"):
        builtin_object("rook", "medium")

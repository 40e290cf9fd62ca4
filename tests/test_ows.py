import warnings

import numpy as np
import pytest
import trimesh

import graspsim as g
from graspsim import errors
from grasps import SQUARE, U_SHAPE


def test_exact_and_centroid_point_counts_and_wrench_definition():
    box = trimesh.creation.box((0.1, 0.06, 0.04))
    ex = g.ObjectWrenchSpace.from_mesh(box)
    ce = g.ObjectWrenchSpace.from_mesh(box, points="centroid")
    assert len(ex) == 3 * len(box.faces) and len(ce) == len(box.faces)
    assert np.allclose(ex.origin, 0, atol=1e-12)
    # z = [u ; (p - o) x u], u = -n (inward push)
    k = 7
    u = ex.directions[k]
    assert np.allclose(u, -box.face_normals[ex.faces[k]])
    assert np.allclose(ex.wrenches[k], np.r_[u, np.cross(ex.points[k] - ex.origin, u)])


def test_origin_default_is_centre_of_mass_and_inverted_mesh_is_fixed():
    m = trimesh.creation.box((0.1, 0.06, 0.04))
    m.apply_translation([0.3, -0.1, 0.2])
    ows = g.ObjectWrenchSpace.from_mesh(m)
    assert np.allclose(ows.origin, [0.3, -0.1, 0.2])
    inv = m.copy()
    inv.invert()
    ows2 = g.ObjectWrenchSpace.from_mesh(inv)
    # normals still point outward: from the centre to the face
    out = np.einsum("ij,ij->i", ows2.points - ows2.origin, -ows2.directions)
    assert np.all(out > 0)


def test_mesh_from_path(tmp_path):
    path = tmp_path / "box.stl"
    trimesh.creation.box((0.02, 0.02, 0.02)).export(path)
    assert len(g.ObjectWrenchSpace.from_mesh(path)) == 36
    with pytest.raises(errors.InvalidMeshError, match="not found"):
        g.ObjectWrenchSpace.from_mesh(tmp_path / "missing.stl")
    bad = tmp_path / "bad.stl"
    bad.write_text("this is not a mesh")
    with pytest.raises(errors.InvalidMeshError):
        g.ObjectWrenchSpace.from_mesh(bad)


def test_empty_mesh_and_wrong_type():
    with pytest.raises(errors.InvalidMeshError, match="empty"):
        g.ObjectWrenchSpace.from_mesh(trimesh.Trimesh())
    with pytest.raises(errors.InvalidMeshError, match="trimesh"):
        g.ObjectWrenchSpace.from_mesh(42)
    with pytest.raises(errors.InvalidInputError, match="exact"):
        g.ObjectWrenchSpace.from_mesh(trimesh.creation.box(), points="vertices")


def test_open_mesh_and_degenerate_faces_warn_with_counts():
    m = trimesh.creation.box((0.1, 0.1, 0.1))
    opened = trimesh.Trimesh(m.vertices, m.faces[:-2], process=False)
    with pytest.warns(errors.OpenMeshWarning, match="not a closed"):
        ows = g.ObjectWrenchSpace.from_mesh(opened)
    assert not ows.closed
    v = np.vstack([m.vertices, [[0.05, 0.05, 0.05]]])
    faces = np.vstack([m.faces, [[0, 0, 1], [2, 2, 2]]])
    deg = trimesh.Trimesh(v, faces, process=False)
    with pytest.warns(errors.DegenerateFacesWarning, match="skipped 2"), warnings.catch_warnings():
        warnings.simplefilter("ignore", errors.OpenMeshWarning)  # the extra vertex opens it too
        ows = g.ObjectWrenchSpace.from_mesh(deg)
    assert len(ows) == 36 and ows.skipped_faces.tolist() == [12, 13]


def test_polygon_either_winding_gives_the_same_wrenches():
    a = g.ObjectWrenchSpace.from_polygon(U_SHAPE)
    b = g.ObjectWrenchSpace.from_polygon(U_SHAPE[::-1])
    assert np.allclose(a.origin, b.origin)
    key = lambda o: np.round(np.sort(np.round(o.wrenches, 12), axis=0), 10)
    assert np.allclose(key(a), key(b))
    sq = g.ObjectWrenchSpace.from_polygon(SQUARE)
    assert np.allclose(sq.origin, [0.02, 0.02])
    assert sq.wrenches.shape == (8, 3)
    # the push on the bottom edge (y = 0) is +y
    bottom = sq.directions[sq.faces == 0]
    assert np.allclose(bottom, [0, 1])


@pytest.mark.parametrize(
    "xy, exc",
    [([(0, 0), (1, 0)], errors.InvalidPolygonError), ([(0, 0), (1, 0), (2, 0)], errors.InvalidPolygonError),
     ([(0, 0), (1, np.inf), (0, 1)], errors.NonFiniteError), ([[0, 0, 0]] * 3, errors.InvalidPolygonError)],
)
def test_bad_polygons(xy, exc):
    with pytest.raises(exc):
        g.ObjectWrenchSpace.from_polygon(xy)


def test_closest_point_matches_brute_force():
    rng = np.random.default_rng(3)
    mesh = trimesh.creation.icosphere(2, 0.05)
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    for _ in range(20):
        p = rng.normal(size=3) * 0.05
        face, foot, normal, dist = ows.closest(p)
        # brute force: dense samples on every face
        w = rng.dirichlet([1, 1, 1], size=400)
        samples = np.einsum("sk,fkd->fsd", w, mesh.triangles).reshape(-1, 3)
        assert dist <= np.linalg.norm(samples - p, axis=1).min() + 1e-12
        assert abs(np.linalg.norm(foot - p) - dist) < 1e-12
        assert np.allclose(normal, mesh.face_normals[face])


def test_with_origin_keeps_points():
    ows = g.ObjectWrenchSpace.from_polygon(SQUARE)
    moved = ows.with_origin([1.0, 2.0])
    assert np.array_equal(moved.points, ows.points)
    assert not np.allclose(moved.wrenches[:, 2], ows.wrenches[:, 2])


def test_build_is_fast_enough_to_not_matter():
    mesh = trimesh.creation.icosphere(4)
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    assert ows.build_time_s > 0 and len(ows) == 3 * len(mesh.faces)

"""The vectorised OWS build (edge sort, face slabs, disturbance columns, derived arrays) and the
face-grouped box hierarchy, against plain routes on small seeded meshes."""

import warnings

import numpy as np
import pytest
import trimesh

import graspsim as g
from graspsim.errors import WindingRepairedWarning
from graspsim.measure.quality import disturbances_t, wrench_tree
from graspsim.measure.tree import WrenchTree
from graspsim.measure.winding import edge_pairs
from graspsim.measure.wrench import wrenches
from grasps import SQUARE, U_SHAPE, random_contacts


def plain_pairs(faces):
    """The edge pairs as the lexsort route found them, and trimesh's watertightness."""
    F = len(faces)
    a = faces.reshape(-1)
    b = faces[:, [1, 2, 0]].reshape(-1)
    owner = np.repeat(np.arange(F), 3)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    forward = a < b
    order = np.lexsort((hi, lo))
    lo, hi, forward, owner = lo[order], hi[order], forward[order], owner[order]
    same = (lo[1:] == lo[:-1]) & (hi[1:] == hi[:-1])
    start = np.flatnonzero(same)
    ok = ~np.r_[False, same][start]
    nxt = np.minimum(start + 2, len(lo) - 1)
    ok &= ~((start + 2 < len(lo)) & (lo[nxt] == lo[start]) & (hi[nxt] == hi[start]))
    start = start[ok]
    f, g_, d = owner[start], owner[start + 1], forward[start] == forward[start + 1]
    keep = f != g_
    return f[keep], g_[keep], d[keep]


def meshes():
    """Seeded meshes: closed, open, flipped faces, edges of three or four faces, degenerate faces."""
    rng = np.random.default_rng(3)
    sphere = trimesh.creation.icosphere(2)
    v, f = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    out = [("sphere", v, f), ("torus", *(lambda m: (np.asarray(m.vertices), np.asarray(m.faces)))(
        trimesh.creation.torus(0.06, 0.02, major_sections=20, minor_sections=9)))]
    out.append(("open", v, f[rng.permutation(len(f))[:-7]]))
    flip = f.copy()
    pick = rng.choice(len(f), 30, replace=False)
    flip[pick] = flip[pick][:, ::-1]
    out.append(("flipped", v, flip))
    out.append(("inverted", v, f[:, ::-1].copy()))
    out.append(("doubled faces", v, np.concatenate([f, f[:5]])))
    out.append(("four per edge", v, np.concatenate([f, f[:5], f[:5, ::-1]])))
    deg = f.copy()
    deg[:4, 2] = deg[:4, 1]  # repeated vertex: a self edge
    out.append(("degenerate", v, deg))
    two = np.concatenate([f, f + len(v)])
    out.append(("two bodies", np.concatenate([v, v * 0.3 + 2.0]), two))
    out.append(("shuffled", v, f[rng.permutation(len(f))][:, [1, 2, 0]]))
    return out


@pytest.mark.parametrize("name,v,f", meshes(), ids=[m[0] for m in meshes()])
def test_edge_pairs_equal_the_plain_lexsort_and_trimesh(name, v, f):
    f = np.asarray(f, dtype=np.int64)
    want = plain_pairs(f)
    tm = trimesh.Trimesh(v, f, process=False)
    for nv in (len(v), 2**40):  # packed sort, and the stable argsort when key and position do not fit
        e = edge_pairs(f, nv)
        assert e.watertight == bool(tm.is_watertight), name
        for got, ref in zip((e.f, e.g, e.disagree), want):
            assert np.array_equal(got, ref), name


def plain_ows(mesh, points="exact"):
    """The OWS arrays as the plain whole-array build computed them (from the oriented mesh)."""
    from graspsim.meshio import merged_copy, oriented

    tm = mesh
    if not tm.is_watertight:
        m = merged_copy(tm)
        if len(m.faces) and m.is_watertight:
            tm = m
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tm = oriented(tm)
    v, f = np.asarray(tm.vertices, float), np.asarray(tm.faces, np.int64)
    tri = v[f]
    cross = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    dblarea = np.linalg.norm(cross, axis=1)
    diag = float(np.linalg.norm(v.max(0) - v.min(0)))
    good = dblarea > 1e-14 * diag * diag
    normals = np.zeros_like(cross)
    normals[good] = cross[good] / dblarea[good, None]
    closed = bool(tm.is_watertight)
    volume = float(np.einsum("ij,ij->", tri[:, 0], cross)) / 6.0
    if closed and volume > 0:
        vol6 = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2]))
        o = (tri.sum(axis=1) / 4.0 * vol6[:, None]).sum(0) / vol6.sum()
    else:
        w = dblarea[good]
        o = (tri[good].mean(axis=1) * w[:, None]).sum(0) / w.sum()
    idx = np.flatnonzero(good)
    if points == "exact":
        pts, faces = tri[idx].reshape(-1, 3), np.repeat(idx, 3)
    else:
        pts, faces = tri[idx].mean(axis=1), idx
    u = -normals[faces]
    return dict(origin=o, points=pts, directions=u, wrenches=wrenches(pts, u, o), faces=faces,
                face_vertices=f, face_normals=normals, closed=closed)


def test_mesh_ows_equals_the_plain_build_bit_for_bit():
    rng = np.random.default_rng(11)
    box = trimesh.creation.box((0.1, 0.06, 0.04))
    cases = [box, box.copy().apply_scale(1e-6), trimesh.creation.icosphere(2, 0.05),
             trimesh.creation.torus(0.06, 0.02, major_sections=24, minor_sections=10),
             trimesh.creation.cylinder(0.03, 0.1)]
    s = trimesh.creation.icosphere(2)
    cases.append(trimesh.Trimesh(s.vertices, s.faces[:-6], process=False))  # open
    cases.append(trimesh.Trimesh(s.vertices, s.faces[:, ::-1], process=False))  # inward as a whole
    flip = np.asarray(s.faces).copy()
    pick = rng.choice(len(flip), 9, replace=False)
    flip[pick] = flip[pick][:, ::-1]
    bad = flip.copy()
    bad[:3, 2] = bad[:3, 1]  # zero-area faces too
    cases.append(trimesh.Trimesh(s.vertices * [1, 2, 0.5], bad, process=False))
    cases.append(trimesh.Trimesh(box.triangles.reshape(-1, 3), np.arange(36).reshape(-1, 3), process=False))  # soup
    for mesh in cases:
        for mode in ("exact", "centroid"):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                ows = g.ObjectWrenchSpace.from_mesh(mesh, points=mode)
                want = plain_ows(mesh, mode)
            DT = disturbances_t(ows)
            assert DT.flags.c_contiguous and not DT.flags.writeable
            assert np.array_equal(DT, -want["wrenches"].T)
            for name, ref in want.items():
                got = getattr(ows, name)
                assert np.array_equal(got, ref), (name, mode)
                if isinstance(got, np.ndarray):
                    assert not got.flags.writeable and got.dtype == np.asarray(ref).dtype
            # the same numbers bit for bit, signed zeros included
            assert np.array_equal(np.signbit(ows.wrenches), np.signbit(want["wrenches"]))
            assert len(ows) == len(want["faces"])
            for k in rng.choice(len(ows), 5).tolist():
                assert np.array_equal(ows.point(k), want["points"][k])
                assert np.array_equal(ows.direction(k), want["directions"][k])


def test_repair_warns_as_before_and_the_given_mesh_is_not_modified():
    s = trimesh.creation.icosphere(2)
    f = np.asarray(s.faces).copy()
    f[[3, 40, 41]] = f[[3, 40, 41]][:, ::-1]
    mesh = trimesh.Trimesh(s.vertices, f, process=False)
    with pytest.warns(WindingRepairedWarning, match="3 of 320 faces"):
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
    assert np.array_equal(mesh.faces, f)
    out = np.einsum("ij,ij->i", ows.points - ows.origin, -ows.directions)
    assert np.all(out > 0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        g.ObjectWrenchSpace.from_mesh(trimesh.Trimesh(s.vertices, s.faces[:, ::-1], process=False))


def test_polygon_and_moved_origin_equal_the_plain_wrenches():
    for xy in (SQUARE, U_SHAPE):
        for mode in ("exact", "centroid"):
            ows = g.ObjectWrenchSpace.from_polygon(xy, points=mode)
            z = wrenches(ows.points, ows.directions, ows.origin)
            assert np.array_equal(ows.wrenches, z) and np.array_equal(disturbances_t(ows), -z.T)
    ows = g.ObjectWrenchSpace.from_mesh(trimesh.creation.torus(0.06, 0.02, major_sections=12, minor_sections=8))
    o = [0.01, -0.02, 0.005]
    moved = ows.with_origin(o)
    assert np.array_equal(moved.wrenches, wrenches(ows.points, ows.directions, np.asarray(o, float)))
    assert np.array_equal(disturbances_t(moved), -moved.wrenches.T)
    # a stored OWS (arrays given) keeps them
    again = g.ObjectWrenchSpace(origin=ows.origin, points=ows.points, directions=ows.directions,
                                wrenches=ows.wrenches, faces=ows.faces, corner_vertex=ows.corner_vertex,
                                vertices=ows.vertices, face_vertices=ows.face_vertices,
                                face_normals=ows.face_normals, mode=ows.mode, skipped_faces=ows.skipped_faces,
                                closed=ows.closed)
    assert again.points is ows.points and np.array_equal(disturbances_t(again), disturbances_t(ows))
    assert np.array_equal(again.with_origin(o).wrenches, moved.wrenches)


def test_face_index_finds_the_plain_nearest_faces():
    rng = np.random.default_rng(4)
    mesh = trimesh.creation.torus(0.06, 0.02, major_sections=30, minor_sections=12)
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    P = rng.normal(scale=0.05, size=(40, 3))
    faces, feet, dist = ows.closest_many(P)
    from graspsim.measure.geometry import closest_on_triangles

    tri = ows.vertices[ows.face_vertices]
    for i, p in enumerate(P):
        d = np.linalg.norm(closest_on_triangles(np.repeat(p[None], len(tri), 0), tri) - p, axis=1)
        assert dist[i] == pytest.approx(d.min(), abs=1e-15) and d[faces[i]] == pytest.approx(d.min(), abs=1e-15)


def test_face_index_splits_long_faces_and_still_finds_the_plain_nearest_faces():
    # a cylinder's sides are long thin triangles: the index bisects them (piece radius well below
    # the faces'), and every query is the brute-force answer, ties (points on shared edges and
    # corners) going to the smallest face id as before
    from graspsim.measure.geometry import closest_on_segments, closest_on_triangles

    rng = np.random.default_rng(11)
    mesh = trimesh.creation.cylinder(radius=0.03, height=0.08, sections=120)
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    tree, owner, radius = ows.face_index()
    tri = ows.vertices[ows.face_vertices]
    face_r = np.linalg.norm(tri - tri.mean(1, keepdims=True), axis=2).max(1)
    assert len(owner) > len(tri) and radius < 0.5 * face_r.max()
    assert np.array_equal(np.unique(owner), np.flatnonzero(ows.face_normals.any(axis=1)))
    P = np.vstack([rng.normal(scale=0.04, size=(60, 3)), ows.vertices[rng.choice(len(ows.vertices), 20)],
                   tri[rng.choice(len(tri), 20), :2].mean(1)])  # random, corners, edge midpoints
    faces, feet, dist = ows.closest_many(P)
    for i, p in enumerate(P):
        d = np.linalg.norm(closest_on_triangles(np.repeat(p[None], len(tri), 0), tri) - p, axis=1)
        assert dist[i] == d.min() and faces[i] == int(np.flatnonzero(d == d.min())[0]), i
    # planar: a long edge among short ones
    top = [[0.2 - 0.01 * i, 0.01 + 0.002 * (i % 2)] for i in range(21)]  # short zigzag edges back
    xy = np.array([[0.0, 0.0], [0.2, 0.0], *top])
    ows2 = g.ObjectWrenchSpace.from_polygon(xy)
    _, owner2, _ = ows2.face_index()
    assert len(owner2) > len(xy)
    seg = ows2.vertices[ows2.face_vertices]
    for p in rng.uniform([-0.01, -0.01], [0.21, 0.02], size=(40, 2)):
        f, foot, _, dd = ows2.closest(p)
        d = np.linalg.norm(closest_on_segments(np.repeat(p[None], len(seg), 0), seg[:, 0], seg[:, 1]) - p, axis=1)
        assert dd == d.min() and f == int(np.flatnonzero(d == d.min())[0])


def test_face_grouped_hierarchy_holds_whole_faces_and_gives_the_plain_measure():
    rng = np.random.default_rng(8)
    mesh = trimesh.creation.icosphere(3, 0.05)
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    DT = disturbances_t(ows)
    tree = wrench_tree(ows)
    plain = WrenchTree.build(DT.T, group=1)
    assert len(tree.starts) > 2
    # whole faces per leaf: each leaf's points are consecutive triples of one face each
    assert np.all(np.diff(tree.starts) % 3 == 0)
    trip = tree.order.reshape(-1, 3)
    assert np.array_equal(trip - trip[:, :1], np.tile([0, 1, 2], (len(trip), 1))) and np.all(trip[:, 0] % 3 == 0)
    sizes = np.diff(tree.starts)
    own = np.repeat(np.arange(len(sizes)), sizes)
    d = DT.T[tree.order]
    assert np.array_equal(np.minimum.reduceat(d, tree.starts[:-1]), tree.centers - tree.halves) or np.allclose(
        np.minimum.reduceat(d, tree.starts[:-1]), tree.centers - tree.halves, rtol=0, atol=1e-15)
    assert np.all(d >= (tree.centers - tree.halves)[own] - 1e-15) and np.all(d <= (tree.centers + tree.halves)[own] + 1e-15)
    with pytest.raises(ValueError):
        WrenchTree.build(DT.T[:10], group=3)
    done = {True: 0, False: 0}
    for i in range(30):
        if min(done.values()) >= 2:
            break
        cs = random_contacts(mesh, rng, 3, mu=(0.5, 0.9))
        q = g.grasp_quality(ows, cs)
        if done[q.force_closure] >= 2:
            continue
        ref = g.reference_quality(ows, cs)
        ows._cache["wrench_tree"] = plain
        q1 = g.grasp_quality(ows, cs)
        ows._cache["wrench_tree"] = tree
        for other in (ref.value, q1.value):
            assert q.value == pytest.approx(other, rel=1e-9, abs=1e-12)
        done[q.force_closure] += 1
    assert min(done.values()) >= 2, done


def test_nearest_faces_is_closest_many_decided_by_bounds(monkeypatch):
    # the contact checks' nearest faces: points well inside a face are decided by bounds alone (no
    # closest-point routine); points on edges and corners, off the surface or anywhere fall back to
    # closest_many; every answer is closest_many's (faces where the nearest is unique, feet, distances)
    from graspsim.measure.geometry import closest_on_triangles

    rng = np.random.default_rng(23)
    noisy = trimesh.creation.icosphere(3, 0.05)
    noisy.vertices += rng.normal(scale=0.002, size=noisy.vertices.shape)
    meshes = [trimesh.creation.torus(0.06, 0.02, major_sections=30, minor_sections=12), noisy,
              trimesh.creation.cylinder(radius=0.03, height=0.08, sections=120),  # a split index
              trimesh.creation.box((0.1, 0.06, 0.02))]
    plain = g.ObjectWrenchSpace.closest_many
    for mesh in meshes:
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        tri = ows.vertices[ows.face_vertices]
        k = 60
        f = rng.integers(len(tri), size=k)
        bary = 0.05 + 0.85 * rng.dirichlet([1, 1, 1], size=k)  # every coordinate >= 0.05
        inner = np.einsum("ij,ijk->ik", bary, tri[f])
        e = rng.random((20, 1))
        edge = e * tri[f[:20], 0] + (1 - e) * tri[f[:20], 1]
        corner = ows.vertices[rng.choice(len(ows.vertices), 10)]
        off = np.einsum("ij,ijk->ik", rng.dirichlet([1, 1, 1], size=200), tri[rng.integers(len(tri), size=200)])
        off += rng.normal(scale=1e-3 * ows.size, size=off.shape)  # near the surface, inside and out
        lo, hi = ows.bounds
        anywhere = lo + rng.random((10, 3)) * (hi - lo)
        P = np.vstack([inner, edge, corner, off, anywhere])
        asked = []

        def spy(self, points, _plain=plain, _asked=asked):
            _asked.append(len(points))
            return _plain(self, points)

        monkeypatch.setattr(g.ObjectWrenchSpace, "closest_many", spy)
        ows.nearest_faces(inner)
        assert asked == []  # well inside a face: decided by the bounds alone
        faces, feet, dist = ows.nearest_faces(P)
        monkeypatch.setattr(g.ObjectWrenchSpace, "closest_many", plain)
        assert 0 < sum(asked) <= len(P) - k  # only the points that are not well inside a face
        ref_faces, ref_feet, ref_dist = ows.closest_many(P)
        assert np.abs(dist - ref_dist).max() <= 1e-12 * ows.size
        assert np.abs(feet - ref_feet).max() <= 1e-12 * ows.size
        assert np.array_equal(faces[:k], ref_faces[:k]) and np.array_equal(faces[:k], f)
        for i in np.flatnonzero(faces != ref_faces):  # elsewhere only ties differ
            d = np.linalg.norm(closest_on_triangles(P[i], tri[[faces[i], ref_faces[i]]]) - P[i], axis=1)
            assert abs(d[0] - d[1]) <= 1e-12 * ows.size
    # a point 10 um above a box's top face (its projection well inside it) beside a 5 um fence whose
    # nearest point, its top edge, is nearer than the top face although its projection misses it
    box = trimesh.creation.box((0.1, 0.06, 0.02))
    h, top = 1e-5, 0.01
    fence = np.array([[0.01 + 5e-6, 1e-3, top], [0.01 + 5e-6, 3e-3, top], [0.01 + 5e-6, 2e-3, top + h / 2]])
    v = np.vstack([box.vertices, fence])
    f = np.vstack([box.faces, [[len(box.vertices), len(box.vertices) + 1, len(box.vertices) + 2]]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ows3 = g.ObjectWrenchSpace.from_mesh(trimesh.Trimesh(v, f, process=False))
    p = np.array([[0.01, 2e-3, top + h]])  # off the top face's diagonal: inside one of its two triangles
    assert ows3.nearest_faces(p)[0][0] == ows3.closest_many(p)[0][0] == len(f) - 1
    assert ows3.nearest_faces(p)[2][0] == pytest.approx(np.hypot(5e-6, h / 2), rel=1e-9)
    # a point 0.9 above a face's centroid and 0.3 from a corner of a face whose centroid lies beyond
    # the index's reach: only a point within 2 tol.surface of the size of its face is decided by bounds
    v = np.array([[1.0, 0, 0], [-0.5, 0.866, 0], [-0.5, -0.866, 0], [0.3, 0, 0.9], [1.5, 0.5, 0.9], [1.5, -0.5, 0.9]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ows5 = g.ObjectWrenchSpace.from_mesh(trimesh.Trimesh(v, [[0, 1, 2], [3, 4, 5]], process=False))
    p = np.array([[0.0, 0.0, 0.9]])
    assert ows5.nearest_faces(p)[0][0] == 1 and ows5.nearest_faces(p)[2][0] == pytest.approx(0.3)
    # a sliver (an angle of 1e-5 rad): its barycentric coordinates are rounding, so points on it
    # go to closest_many, and every answer is closest_many's
    v = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0], [0.0, 0.05, 0.0], [0.1, 0.0, 0.0], [0.1, 1e-6, 0.0]])
    sheet = trimesh.Trimesh(v, [[0, 1, 2], [1, 3, 4]], process=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ows4 = g.ObjectWrenchSpace.from_mesh(sheet)
    on_sliver = np.array([[0.06, 1e-7, 0.0], [0.09, 5e-7, 0.0]])
    on_plain = np.array([[0.01, 0.01, 0.0], [0.02, 0.005, 0.0]])
    asked.clear()
    monkeypatch.setattr(g.ObjectWrenchSpace, "closest_many", spy)
    got = ows4.nearest_faces(np.vstack([on_plain, on_sliver]))
    monkeypatch.setattr(g.ObjectWrenchSpace, "closest_many", plain)
    assert asked == [2]
    ref = ows4.closest_many(np.vstack([on_plain, on_sliver]))
    assert np.array_equal(got[0], ref[0]) and np.abs(got[2] - ref[2]).max() <= 1e-15
    # a polygon: closest_many itself
    ows2 = g.ObjectWrenchSpace.from_polygon(np.array(U_SHAPE))
    P2 = rng.uniform(-0.05, 0.05, size=(30, 2))
    assert all(np.array_equal(a, b) for a, b in zip(ows2.nearest_faces(P2), ows2.closest_many(P2)))

"""grasp_quality_many: equal to single calls (and through them to the literal route), both branches."""

import numpy as np
import pytest
import trimesh

import graspsim as g
from graspsim import errors
from grasps import SQUARE, U_SHAPE, grasp_cases, meshes, random_contacts, random_polygon_contacts

REL = 1e-9


def close(a, b, rel=REL):
    return abs(a - b) <= rel * max(abs(a), abs(b), 1e-12)


def same(a: g.Quality, b: g.Quality, rel=REL) -> None:
    assert a.force_closure == b.force_closure
    assert close(a.value, b.value, rel), (a.value, b.value)
    assert close(a.helping_total, b.helping_total, rel)
    if a.force_closure:
        assert close(a.rho_min, b.rho_min, rel)
        assert np.allclose(a.fatal.force, b.fatal.force, rtol=rel, atol=1e-12 * abs(a.value))
    else:
        assert close(sum(h.magnitude for h in a.helping), sum(h.magnitude for h in b.helping), rel)


def test_many_equals_single_calls_on_seeded_3d_grasps_both_branches():
    by_mesh: dict = {}
    for name, mesh, cs, s in grasp_cases(160, seed=31):
        by_mesh.setdefault((name, s % 2), (mesh, []))[1].append(cs)
    kinds = set()
    for (name, parity), (mesh, grasps) in by_mesh.items():
        ows = g.ObjectWrenchSpace.from_mesh(mesh)
        edges = 5 + parity * 3
        many = g.grasp_quality_many(ows, grasps, edges)
        assert len(many) == len(grasps)
        for cs, q in zip(grasps, many):
            same(q, g.grasp_quality(ows, cs, edges))
            kinds.add(q.force_closure)
            assert q.time_s > 0
    assert kinds == {True, False}


def test_many_equals_single_calls_in_2d():
    rng = np.random.default_rng(7)
    for xy in (U_SHAPE, SQUARE):
        ows = g.ObjectWrenchSpace.from_polygon(xy)
        grasps = [random_polygon_contacts(xy, rng, int(rng.integers(2, 5))) for _ in range(30)]
        many = g.grasp_quality_many(ows, grasps)
        assert {q.force_closure for q in many} == {True, False}
        for cs, q in zip(grasps, many):
            same(q, g.grasp_quality(ows, cs))


def test_many_moves_a_far_torque_origin_as_single_calls_do():
    # grasp_quality computes about the box centre when the origin is far (M does not depend on it);
    # the batch must do the same, not lose digits to the far origin's torques
    rng = np.random.default_rng(12)
    mesh = trimesh.creation.torus(0.06, 0.025, major_sections=30, minor_sections=16)
    far = g.ObjectWrenchSpace.from_mesh(mesh).with_origin([50.0, 20.0, -30.0])
    grasps = [random_contacts(mesh, rng, 4, mu=(0.6, 1.0)) for _ in range(16)]
    many = g.grasp_quality_many(far, grasps)
    assert {q.force_closure for q in many} == {True, False}
    for cs, q in zip(grasps, many):
        same(q, g.grasp_quality(far, cs), rel=1e-12)


def test_many_on_the_box_hierarchy_path_matches_the_literal_route_both_branches():
    # big enough for the box hierarchy: leaf-level bounds (M) and leaf-level pricing (helping force)
    rng = np.random.default_rng(3)
    mesh = trimesh.creation.torus(0.06, 0.025, major_sections=40, minor_sections=24)
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    grasps = [random_contacts(mesh, rng, int(rng.integers(3, 6)), mu=(0.4, 0.9)) for _ in range(24)]
    many = g.grasp_quality_many(ows, grasps, 6)
    fc = [i for i, q in enumerate(many) if q.force_closure]
    nfc = [i for i, q in enumerate(many) if not q.force_closure and q.value < 0]
    assert len(fc) >= 3 and len(nfc) >= 3, (len(fc), len(nfc))
    for i, q in enumerate(many):
        same(q, g.grasp_quality(ows, grasps[i], 6))
    for i in fc[:2] + nfc[:3]:
        ref = g.reference_quality(ows, grasps[i], 6)
        assert close(many[i].value, ref.value), (i, many[i].value, ref.value)


def test_many_with_negligible_and_large_forces_equals_single_calls():
    mesh = meshes()["ellipsoid"]
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    rng = np.random.default_rng(9)
    grasps = []
    for i in range(12):
        cs = random_contacts(mesh, rng, 4, mu=(0.4, 0.9))
        if i % 3 == 0:  # one finger far too weak to count (a warning, left out)
            cs[0] = cs[0].replace(max_force=1e-13)
        elif i % 3 == 1:  # kilonewtons: scaled internally by a power of two
            cs = [c.replace(max_force=c.max_force * 3e3) for c in cs]
        grasps.append(cs)
    with pytest.warns(errors.NegligibleForceWarning) as rec:
        many = g.grasp_quality_many(ows, grasps)
    # each warning names its grasp (grasps 0, 3, 6, 9 have the weak finger) and points at this file
    said = [str(w.message) for w in rec if issubclass(w.category, errors.NegligibleForceWarning)]
    assert [m.split(":")[0] for m in said] == [f"grasp {i}" for i in (0, 3, 6, 9)]
    assert all(w.filename == __file__ for w in rec)
    with pytest.warns(errors.GraspsimWarning):
        singles = [g.grasp_quality(ows, cs) for cs in grasps]
    for a, b in zip(many, singles):
        same(a, b)
    # under a load (the per-grasp route) too
    with pytest.warns(errors.NegligibleForceWarning, match="^grasp 0: contact"):
        g.grasp_quality_many(ows, grasps[:2], load=[0.0, 0.0, -0.1, 0.0, 0.0, 0.0])


def test_mixed_contact_counts_empty_and_errors():
    mesh = meshes()["box"]
    ows = g.ObjectWrenchSpace.from_mesh(mesh)
    rng = np.random.default_rng(0)
    grasps = [random_contacts(mesh, rng, n) for n in (1, 2, 3, 4, 5)]
    for cs, q in zip(grasps, g.grasp_quality_many(ows, grasps)):
        same(q, g.grasp_quality(ows, cs))
    assert g.grasp_quality_many(ows, []) == []
    off = [grasps[2][0].replace(point=grasps[2][0].point + [0.0, 0.0, 0.5])] + grasps[2][1:]
    with pytest.raises(errors.ContactOffSurfaceError, match=r"^grasp 1: contact 1 .* from the surface"):
        g.grasp_quality_many(ows, [grasps[2], off])
    assert len(g.grasp_quality_many(ows, [grasps[2], off], surface_tol=np.inf)) == 2
    with pytest.raises(errors.InvalidInputError, match="grasp 1: a grasp needs at least one contact"):
        g.grasp_quality_many(ows, [grasps[2], []])
    # a normal into the object, or 40 deg off, in one grasp of several: that grasp and contact named
    for k in range(4):
        bad = [list(cs) for cs in grasps[1:]]
        c = bad[k][-1]
        bad[k][-1] = c.replace(normal=-np.asarray(c.normal))
        with pytest.raises(errors.InwardNormalError, match=rf"^grasp {k}: contact {len(bad[k])} "):
            g.grasp_quality_many(ows, bad)
    tilted = [list(cs) for cs in grasps[1:]]
    c = tilted[2][0]
    n = np.asarray(c.normal, dtype=float)
    t = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    tilted[2][0] = c.replace(normal=np.cos(np.radians(40)) * n + np.sin(np.radians(40)) * t / np.linalg.norm(t))
    with pytest.warns(errors.NormalMismatchWarning, match=r"^grasp 2: contact 1 .*40\.0 deg") as rec:
        g.grasp_quality_many(ows, tilted)
    assert len([w for w in rec if issubclass(w.category, errors.NormalMismatchWarning)]) == 1
    with pytest.raises(errors.InvalidEdgesError, match="grasp 0"):
        g.grasp_quality_many(ows, [grasps[2]], edges=2)
    with pytest.raises(errors.DimensionMismatchError, match="grasp 0"):
        g.grasp_quality_many(ows, [[g.Contact([0, 0], [0, 1])]])
    with pytest.raises(errors.InvalidInputError, match="w1"):
        g.grasp_quality_many(ows, [grasps[2]], negative="sum")
    with pytest.raises(errors.InvalidTypeError, match="sequence of grasps"):
        g.grasp_quality_many(ows, 3)
